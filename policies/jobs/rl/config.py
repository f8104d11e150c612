"""Train configs: ``configs/train/<algo>.yaml`` validated into a ``TrainConfig``.

A file holds the hyperparameters in rl_zoo3's format under the key ``SafeShield/DrawLetter-v0``
(a ``SafeShield/DrawLetterShielded-v0`` section, if present, is used for shielded runs), whatever
env it trains on, and three sections of safeshield's own: ``env`` (``gym.make`` keyword
arguments; ``env_id`` the registered id: ``SafeShield/DrawLetter-v1`` in the shipped configs,
v0 where it is not given), ``shield``
(``ShieldSettings``) and ``train`` (``RunSettings``). Errors name the file and the field.

A file may start from another one: ``base: td3_M_shield`` (a name under ``configs/train`` or a
YAML path, relative to the file) takes that config and merges this file's sections into it key by
key, so a variant states only what it changes (rl_zoo3 does not know ``base:``; it reads the
files without one).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from policies.jobs.rl.hyperparams import ALGOS, OFF_POLICY, algo_kwargs, as_int, normalize_kwargs
from safeshield_env import ENV_ID, SHIELDED_ENV_ID
from safeshield_env.config import config_path, from_mapping, load_yaml, merge, require
from safeshield_env.errors import ConfigError

_TOP_KEYS = (ENV_ID, SHIELDED_ENV_ID, "algo", "env", "shield", "train")


@dataclass(frozen=True)
class ShieldSettings:
    """The ``shield:`` section of a train config.

    Attributes
    ----------
    enabled : bool
        Train inside the shield (``--shield`` / ``--no-shield`` override it).
    config : str
        Shield config name under ``configs/shield`` or a YAML path (``default``: the whole
        body, everything the contact monitor sees; ``paper``: the tracked arm only).
    model : str or None
        Robot model the shield verifies (``ShieldWrapper``'s ``model``; None: its default).
    intervention_penalty : float
        Reward penalty per second of steps on which the shield substituted the action
        (``dt * intervention_penalty`` per such step, ``ShieldWrapper``'s).
    store_executed_action : bool
        Off-policy only: store the executed instead of the proposed action in the replay buffer.
    """

    enabled: bool = True
    config: str = "default"
    model: str | None = None
    intervention_penalty: float = 0.0
    store_executed_action: bool = False

    def __post_init__(self) -> None:
        require(
            self.intervention_penalty >= 0,
            "intervention_penalty",
            f"must be >= 0, got {self.intervention_penalty}",
        )

    def wrapper_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``ShieldWrapper``."""
        kw: dict[str, Any] = {
            "config": self.config,
            "intervention_penalty": self.intervention_penalty,
        }
        if self.model is not None:
            kw["model"] = self.model
        return kw

    def shield_arg(self) -> dict[str, Any] | None:
        """The ``shield`` argument of [`safeshield_env.envs.make.make_env`][]: the
        wrapper's keyword arguments, or None when training without the shield."""
        return self.wrapper_kwargs() if self.enabled else None


@dataclass(frozen=True)
class RunSettings:
    """The ``train:`` section: seeding, evaluation, checkpoints, processes.

    Attributes
    ----------
    seed : int
        Seed of the algorithm, the envs (env ``i`` resets with ``seed + i``) and torch.
    eval_freq : int
        Evaluate every this many env steps (all envs together); 0 disables.
    eval_episodes : int
        Episodes per evaluation (deterministic actions, same seeds every time).
    eval_seed : int
        Base reset seed of the evaluation episodes (1,000,000: apart from ``safeshield
        evaluate``'s 0, 1, ..., so choosing the best model does not see the test episodes).
    best_by : {"return", "success"}
        What makes ``best_model.zip`` the best: the evaluation's mean return (SB3's
        EvalCallback) or its success rate, ties broken by the return (for agents whose
        return hardly differs between drawing M and stopping just short of its end).
    checkpoint_freq : int
        Checkpoint every this many env steps; 0: only on Ctrl-C and at the end.
    keep_checkpoints : int
        Checkpoints kept (older ones are deleted; replay buffers are large).
    num_threads : int
        Torch threads (small networks on a shared machine: 1 is fastest).
    vec_env : {"auto", "subproc", "dummy"}
        ``auto``: SubprocVecEnv for n_envs > 1, else DummyVecEnv.
    log_interval : int
        SB3's ``log_interval`` (iterations for PPO, episodes for SAC/TD3).
    """

    seed: int = 0
    eval_freq: int = 10_000
    eval_episodes: int = 3
    eval_seed: int = 1_000_000
    best_by: str = "return"
    checkpoint_freq: int = 20_000
    keep_checkpoints: int = 3
    num_threads: int = 1
    vec_env: str = "auto"
    log_interval: int = 4

    def __post_init__(self) -> None:
        for name in ("eval_freq", "checkpoint_freq"):
            value = getattr(self, name)
            require(value >= 0, name, f"must be >= 0, got {value}")
        for name in ("eval_episodes", "keep_checkpoints", "num_threads", "log_interval"):
            value = getattr(self, name)
            require(value >= 1, name, f"must be >= 1, got {value}")
        require(
            self.vec_env in ("auto", "subproc", "dummy"),
            "vec_env",
            f"must be one of auto, subproc, dummy; got {self.vec_env!r}",
        )
        require(
            self.best_by in ("return", "success"),
            "best_by",
            f"must be return or success; got {self.best_by!r}",
        )


@dataclass(frozen=True)
class TrainConfig:
    """A validated train config (see ``load_train_config``).

    Attributes
    ----------
    algo : str
        ``"ppo"``, ``"sac"`` or ``"td3"``.
    hyperparams : dict
        rl_zoo3-style hyperparameters as written (after command-line overrides).
    env : dict
        ``gym.make`` keyword arguments of the env.
    shield : ShieldSettings
    train : RunSettings
    source : str
        Where it came from (for error messages).
    """

    algo: str
    hyperparams: dict[str, Any]
    env: dict[str, Any] = field(default_factory=dict)
    shield: ShieldSettings = field(default_factory=ShieldSettings)
    train: RunSettings = field(default_factory=RunSettings)
    source: str = "<config>"

    @property
    def n_timesteps(self) -> int:
        """Total env steps."""
        return as_int(self.hyperparams["n_timesteps"], f"{self.source}: n_timesteps", 1)

    @property
    def n_envs(self) -> int:
        """Parallel envs."""
        return as_int(self.hyperparams.get("n_envs", 1), f"{self.source}: n_envs", 1)

    @property
    def normalize_kwargs(self) -> dict[str, Any] | None:
        """VecNormalize keyword arguments, or None without normalisation."""
        return normalize_kwargs(self.hyperparams, f"{self.source}: {ENV_ID}")

    def algo_kwargs(self, n_envs: int | None = None) -> dict[str, Any]:
        """Keyword arguments of the SB3 algorithm (policy included, env/seed excluded)."""
        return algo_kwargs(
            self.algo,
            self.hyperparams,
            f"{self.source}: {ENV_ID}",
            self.n_envs if n_envs is None else n_envs,
        )

    def to_dict(self) -> dict[str, Any]:
        """The config as a YAML-serialisable mapping (``parse_train_config`` reads it)."""
        return {
            "algo": self.algo,
            ENV_ID: dict(self.hyperparams),
            "env": dict(self.env),
            "shield": asdict(self.shield),
            "train": asdict(self.train),
        }


def parse_train_config(
    algo: str,
    data: Mapping[str, Any],
    source: str = "<config>",
    *,
    shield: bool | str | None = None,
    timesteps: int | None = None,
    seed: int | None = None,
    n_envs: int | None = None,
    env_overrides: Mapping[str, Any] | None = None,
) -> TrainConfig:
    """Validate a train-config mapping; keyword arguments override it (as the CLI flags do).

    Raises ``ConfigError`` naming ``source`` and the field on unknown keys, wrong types
    and inconsistent options.
    """
    algo = str(algo).lower()
    require(algo in ALGOS, "--algo", f"{algo!r} is not one of {sorted(ALGOS)}")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping, got {type(data).__name__}")
    unknown = [k for k in data if k not in _TOP_KEYS]
    if unknown:
        raise ConfigError(
            f"{source}: unknown top-level key {unknown[0]!r}; expected {list(_TOP_KEYS)}"
        )
    if "algo" in data and str(data["algo"]).lower() != algo:
        raise ConfigError(f"{source}: algo: the file is for {data['algo']!r}, not {algo!r}")

    def section(cls, name):
        value = data.get(name) or {}
        try:
            return from_mapping(cls, value, name)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    sh: ShieldSettings = section(ShieldSettings, "shield")
    if isinstance(shield, str):  # --shield PRESET: on, with that preset
        sh = replace(sh, enabled=True, config=shield)
    elif shield is not None:
        sh = replace(sh, enabled=bool(shield))
    if sh.store_executed_action and algo not in OFF_POLICY:
        raise ConfigError(
            f"{source}: shield.store_executed_action is for off-policy algorithms (sac, td3): "
            f"{algo} must learn from the action it sampled"
        )
    run: RunSettings = section(RunSettings, "train")
    if seed is not None:
        run = replace(run, seed=int(seed))

    key = SHIELDED_ENV_ID if sh.enabled and SHIELDED_ENV_ID in data else ENV_ID
    hyper = data.get(key)
    if not isinstance(hyper, Mapping):
        raise ConfigError(
            f"{source}: needs the hyperparameters as a mapping under {ENV_ID!r} "
            f"(rl_zoo3's format), got {type(hyper).__name__}"
        )
    hyper = dict(hyper)
    if timesteps is not None:
        hyper["n_timesteps"] = int(timesteps)
    if n_envs is not None:
        hyper["n_envs"] = int(n_envs)
    if "n_timesteps" not in hyper:
        raise ConfigError(f"{source}: {key}.n_timesteps is required")

    env = data.get("env") or {}
    if not isinstance(env, Mapping):
        raise ConfigError(f"{source}: env: expected a mapping of env kwargs, got {env!r}")
    env = {**env, **(env_overrides or {})}
    _check_env_kwargs(env, source)

    cfg = TrainConfig(algo, hyper, env, sh, run, source)
    # Validate everything now, not minutes into a run.
    _ = cfg.n_timesteps, cfg.n_envs, cfg.normalize_kwargs
    cfg.algo_kwargs()
    return cfg


def env_config(env: Mapping[str, Any], source: str = "<config>") -> Any:
    """The ``safeshield_env.envs.config.EnvConfig`` a train config's ``env`` section
    builds: its ``gym.make`` keyword arguments, with ``env_id`` (default
    ``SafeShield/DrawLetter-v0``) standing for what that id sets (``version`` 1 for the v1 ids,
    ``task: reach`` for Reach). Raises ``ConfigError`` naming ``source`` and the field."""
    kw = dict(env)
    env_id = kw.pop("env_id", None)
    if env_id is not None:
        from safeshield_env import SHIELDED_IDS

        if env_id not in SHIELDED_IDS:
            known = list(SHIELDED_IDS)
            raise ConfigError(f"{source}: env.env_id: {env_id!r} is not one of {known}")
        if env_id != ENV_ID:
            kw.setdefault("version", 1)
        if "Reach" in env_id:
            kw.setdefault("task", "reach")
    if "render_mode" in kw:
        raise ConfigError(f"{source}: env.render_mode: training envs do not render")
    from safeshield_env.envs.config import make_config  # imports the task; only when needed

    try:
        return make_config(kw.pop("config", None), **kw)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def _check_env_kwargs(env: Mapping[str, Any], source: str) -> None:
    env_config(env, source)


def load_train_config(algo: str, config: str | Path | None = None, **overrides: Any) -> TrainConfig:
    """Read ``configs/train/<algo>.yaml`` (or ``config``: a name there or a path) and validate it.

    ``overrides`` are those of ``parse_train_config`` (``shield``, ``timesteps``, ``seed``,
    ``n_envs``, ``env_overrides``).
    """
    path = config_path("train", str(config) if config is not None else str(algo).lower())
    return parse_train_config(algo, read_train_yaml(path), str(path), **overrides)


def read_train_yaml(path: str | Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """Read a train config file with its ``base:`` chain resolved (see the module docstring).

    Raises ``ConfigError`` naming the file when ``base`` is not a string, does not
    exist, or the chain comes back to a file already in it.
    """
    path = Path(path)
    data = load_yaml(path)
    if "base" not in data:
        return data
    base = data.pop("base")
    if not isinstance(base, str) or not base:
        raise ConfigError(f"{path}: base: expected a config name or a YAML path, got {base!r}")
    candidate = Path(base)
    if candidate.suffix in (".yaml", ".yml") and not candidate.is_absolute():
        candidate = path.parent / candidate
    try:
        base_path = config_path("train", candidate if candidate.suffix else base)
    except ConfigError as exc:
        raise ConfigError(f"{path}: base: {exc}") from None
    chain = (*_seen, path.resolve())
    if base_path.resolve() in chain:
        names = " -> ".join(str(p) for p in (*chain, base_path.resolve()))
        raise ConfigError(f"{path}: base: the configs include each other ({names})")
    return merge(read_train_yaml(base_path, chain), data)
