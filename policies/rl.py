"""RL baselines: stable-baselines3 PPO, SAC and TD3 on ``SafeShield/DrawLetter-v0``, with and
without the shield (``safeshield train``).

How the shield meets learning
-----------------------------
The shield (:class:`safeshield_env.shield.ShieldWrapper`) wraps the env, so for the agent it is
part of the dynamics: the agent *proposes* an action, the shield executes it when it can verify
it and otherwise the next input of its earlier-verified fail-safe stop, and the agent sees the
observation and reward that followed. By default every algorithm learns from its own proposed
action: the transition ``(obs, proposed, reward, next_obs)`` is what the shielded env did with
that proposal, and PPO's likelihood-ratio update stays exact for the action it sampled. (The
shielded env is only nearly Markov in the observation: the progress of a running stop is visible
only as the ``shield_active`` slot, 1.0 while a stop runs.) ``shield.intervention_penalty``
(default 0, so shielded and unshielded runs share one reward) subtracts a penalty per substituted
step, teaching the agent to propose what the shield accepts.

For the off-policy algorithms (SAC, TD3) ``shield.store_executed_action: true`` stores the action
the shield actually executed in the replay buffer instead (:class:`ExecutedActionReplayBuffer`,
rescaled to [-1, 1] as SB3 stores its own actions). The critic then learns the value of the action
that really produced each transition; the actor is still trained through the critic on its own
proposals. Steps without an intervention are stored unchanged. PPO refuses the option: its update
needs the log-probability of the action it sampled.

Ctrl-C saves a checkpoint before exiting; ``--resume`` continues from the latest checkpoint
(model, replay buffer, VecNormalize statistics, training figures) with
``reset_num_timesteps=False`` up to the same total (PPO rounds up to a whole rollout).

A run folder (``--out``, default ``runs/<algo>_<shield|noshield>_s<seed>``) holds ``config.yaml``
(the effective config; ``--resume`` reads it), ``final_model.zip`` and ``best_model.zip`` (best
periodic evaluation) with ``*_vecnormalize.pkl`` beside them, ``checkpoints/`` (model, VecNormalize
statistics, replay buffer, training figures), ``monitor/`` (per-episode CSVs with success,
contacts while moving, interventions, stops), ``logs/progress_*.csv``, ``tb/`` (TensorBoard:
``shield/*``, ``safety/*``, ``eval/*``), ``evaluations.json`` and ``train_summary.json``.

rl_zoo3
-------
The configs ``configs/train/<algo>.yaml`` keep the hyperparameters in rl-baselines3-zoo's format
under the env ids (safeshield's own ``env``/``shield``/``train`` sections are ignored by the zoo),
so they also serve as the zoo's ``--conf-file``; importing ``safeshield_env`` registers the ids::

    python -m rl_zoo3.train --algo ppo --env SafeShield/DrawLetter-v0 \\
        --gym-packages safeshield_env --conf-file configs/train/ppo.yaml
    # shielded: --env SafeShield/DrawLetterShielded-v0 [--env-kwargs shield:"{'config':'paper'}"]
    # env options: --env-kwargs letter:"'S'" (the zoo does not read the env: section)

Without ``--conf-file`` the zoo stops with "Hyperparameters not found" (it has none for these
ids). ``store_executed_action`` and the shield figures in TensorBoard are ``safeshield train``'s
only. ``safeshield evaluate --model`` also loads a zoo model, with the zoo's ``vecnormalize.pkl``
and the env kwargs of its ``args.yml``.
"""

from __future__ import annotations

import ast
import contextlib
import inspect
import json
import re
import sys
import time
import warnings
import zipfile
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import (
    CSVOutputFormat,
    HumanOutputFormat,
    KVWriter,
    Logger,
)
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from policies.evaluate import build_env
from safeshield_env import ENV_ID, SHIELDED_ENV_ID
from safeshield_env.atomic import atomic_open, atomic_path
from safeshield_env.config import config_path, from_mapping, load_yaml
from safeshield_env.errors import ConfigError, SafeShieldError
from safeshield_env.rollout import run_episodes, summarize

#: Algorithms of ``--algo``.
ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}
#: Algorithms with a replay buffer.
OFF_POLICY: frozenset[str] = frozenset({"sac", "td3"})
#: Per-episode figures Monitor writes to its CSV (from the final step's info).
EPISODE_KEYS: tuple[str, ...] = ("is_success", "contacts_while_moving", "interventions", "stops")

# rl_zoo3 keys handled here rather than passed to the algorithm.
_ZOO_KEYS = frozenset(
    {"n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs", "noise_type", "noise_std"}
)
# rl_zoo3 keys this trainer does not implement (env and wrappers come from env:/shield:).
_ZOO_UNSUPPORTED = frozenset(
    {
        "frame_stack",
        "env_wrapper",
        "vec_env_wrapper",
        "callback",
        "noise_std_final",
        "normalize_kwargs",
    }
)
# Algorithm arguments this trainer sets itself.
_RESERVED = frozenset(
    {
        "env",
        "seed",
        "device",
        "verbose",
        "tensorboard_log",
        "_init_setup_model",
        "replay_buffer_class",
        "action_noise",
        "stats_window_size",
    }
)
# Hyperparameters that accept rl_zoo3's "lin_<value>" linear schedule.
_SCHEDULE_KEYS = frozenset({"learning_rate", "clip_range", "clip_range_vf"})
_NORMALIZE_KEYS = frozenset(
    {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon"}
)
_TOP_KEYS = (ENV_ID, SHIELDED_ENV_ID, "algo", "env", "shield", "train")


# ---------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------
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
        Reward penalty per step on which the shield substituted the action.
    store_executed_action : bool
        Off-policy only: store the executed instead of the proposed action in the replay buffer.
    """

    enabled: bool = True
    config: str = "default"
    model: str | None = None
    intervention_penalty: float = 0.0
    store_executed_action: bool = False

    def __post_init__(self) -> None:
        if self.intervention_penalty < 0:
            raise ConfigError(
                f"intervention_penalty: must be >= 0, got {self.intervention_penalty}"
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
        Base reset seed of the evaluation episodes.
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
    checkpoint_freq: int = 20_000
    keep_checkpoints: int = 3
    num_threads: int = 1
    vec_env: str = "auto"
    log_interval: int = 4

    def __post_init__(self) -> None:
        for name in ("eval_freq", "checkpoint_freq"):
            if getattr(self, name) < 0:
                raise ConfigError(f"{name}: must be >= 0, got {getattr(self, name)}")
        for name in ("eval_episodes", "keep_checkpoints", "num_threads", "log_interval"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name}: must be >= 1, got {getattr(self, name)}")
        if self.vec_env not in ("auto", "subproc", "dummy"):
            raise ConfigError(f"vec_env: must be one of auto, subproc, dummy; got {self.vec_env!r}")


@dataclass(frozen=True)
class TrainConfig:
    """A validated train config (see :func:`load_train_config`).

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
        return _as_int(self.hyperparams["n_timesteps"], f"{self.source}: n_timesteps", 1)

    @property
    def n_envs(self) -> int:
        """Parallel envs."""
        return _as_int(self.hyperparams.get("n_envs", 1), f"{self.source}: n_envs", 1)

    @property
    def normalize_kwargs(self) -> dict[str, Any] | None:
        """VecNormalize keyword arguments, or None without normalisation."""
        return _normalize_kwargs(self.hyperparams, f"{self.source}: {ENV_ID}")

    def algo_kwargs(self, n_envs: int | None = None) -> dict[str, Any]:
        """Keyword arguments of the SB3 algorithm (policy included, env/seed excluded)."""
        return _algo_kwargs(
            self.algo,
            self.hyperparams,
            f"{self.source}: {ENV_ID}",
            self.n_envs if n_envs is None else n_envs,
        )

    def to_dict(self) -> dict[str, Any]:
        """The config as a YAML-serialisable mapping (:func:`parse_train_config` reads it)."""
        return {
            "algo": self.algo,
            ENV_ID: dict(self.hyperparams),
            "env": dict(self.env),
            "shield": asdict(self.shield),
            "train": asdict(self.train),
        }


def _as_int(value: Any, where: str, minimum: int | None = None) -> int:
    # YAML writes 1e6 as a float (rl_zoo3 uses !!float 1e6): accept integral floats.
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or (isinstance(value, float) and not value.is_integer())
    ):
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    if minimum is not None and value < minimum:
        raise ConfigError(f"{where}: must be >= {minimum}, got {value!r}")
    return int(value)


def _as_float(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


_TORCH_NAMES = {
    "nn": torch.nn,
    "th.nn": torch.nn,
    "torch.nn": torch.nn,
    "optim": torch.optim,
    "th.optim": torch.optim,
    "torch.optim": torch.optim,
}


def _torch_class(name: str, where: str) -> type:
    """``nn.ReLU``, ``th.optim.Adam`` ... -> the class (only torch.nn modules and optimizers)."""
    prefix, _, attr = name.rpartition(".")
    mod = _TORCH_NAMES.get(prefix)
    obj = getattr(mod, attr, None) if mod is not None else None
    if not (isinstance(obj, type) and issubclass(obj, (torch.nn.Module, torch.optim.Optimizer))):
        raise ConfigError(
            f"{where}: {name!r} is not a torch class (use e.g. nn.ReLU, nn.Tanh, th.optim.Adam)"
        )
    return obj


def _literal(node: ast.AST, where: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _literal(node.operand, where)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, where) for e in node.elts]
    if isinstance(node, ast.Dict) and all(k is not None for k in node.keys):
        pairs = zip(node.keys, node.values, strict=True)
        return {_literal(k, where): _literal(v, where) for k, v in pairs}
    if (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "dict"
        and not node.args
        and all(k.arg for k in node.keywords)
    ):
        return {k.arg: _literal(k.value, where) for k in node.keywords}
    if isinstance(node, (ast.Attribute, ast.Name)):
        return _torch_class(ast.unparse(node), where)
    raise ConfigError(
        f"{where}: unsupported expression {ast.unparse(node)!r} (allowed: numbers, strings, "
        "lists, dict(...)/{...}, nn.<Module>, th.optim.<Optimizer>)"
    )


def parse_expression(text: str, where: str) -> Any:
    """Evaluate rl_zoo3's string hyperparameters (``"dict(net_arch=[64, 64])"``) safely.

    Only literals, ``dict(...)`` and torch classes are allowed: no ``eval`` of config text.
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{where}: cannot parse {text!r}: {exc.msg}") from None
    return _literal(tree.body, where)


def _policy_kwargs(value: Any, where: str) -> dict[str, Any]:
    if isinstance(value, str):
        value = parse_expression(value, where)
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a mapping or a 'dict(...)' string, got {value!r}")
    out = dict(value)
    for key in ("activation_fn", "optimizer_class"):
        if isinstance(out.get(key), str):
            out[key] = _torch_class(out[key], f"{where}.{key}")
    return out


def _normalize_kwargs(hyper: Mapping[str, Any], where: str) -> dict[str, Any] | None:
    value = hyper.get("normalize", False)
    if isinstance(value, str):
        value = parse_expression(value, f"{where}.normalize")
    if isinstance(value, bool):
        kw: dict[str, Any] = {} if value else None  # type: ignore[assignment]
    elif isinstance(value, Mapping):
        kw = dict(value)
    else:
        raise ConfigError(f"{where}.normalize: expected true/false or a mapping, got {value!r}")
    if kw is None:
        return None
    unknown = sorted(set(kw) - _NORMALIZE_KEYS)
    if unknown:
        raise ConfigError(
            f"{where}.normalize: unknown VecNormalize option {unknown[0]!r}; "
            f"known: {sorted(_NORMALIZE_KEYS)}"
        )
    if "gamma" in hyper and "gamma" not in kw:
        # as rl_zoo3 does: discount the normalised return with the algorithm's gamma
        kw["gamma"] = _as_float(hyper["gamma"], f"{where}.gamma")
    return kw


def _action_noise(hyper: Mapping[str, Any], where: str, n_envs: int) -> ActionNoise | None:
    kind = hyper.get("noise_type")
    if kind is None:
        return None
    std = _as_float(hyper.get("noise_std", 0.1), f"{where}.noise_std")
    mean, sigma = np.zeros(3), std * np.ones(3)
    if kind == "normal":
        noise: ActionNoise = NormalActionNoise(mean, sigma)
    elif kind == "ornstein-uhlenbeck":
        noise = OrnsteinUhlenbeckActionNoise(mean, sigma)
    else:
        raise ConfigError(
            f"{where}.noise_type: {kind!r} is not one of ['normal', 'ornstein-uhlenbeck']"
        )
    return VectorizedActionNoise(noise, n_envs) if n_envs > 1 else noise


def _coerce(key: str, value: Any, default: Any, where: str) -> Any:
    """Check one algorithm hyperparameter against the type of its SB3 default."""
    w = f"{where}.{key}"
    if key in _SCHEDULE_KEYS and isinstance(value, str):
        m = re.fullmatch(r"lin_([-+0-9.eE]+)", value)
        if m is None:
            raise ConfigError(f"{w}: expected a number or 'lin_<number>', got {value!r}")
        return LinearSchedule(start=_as_float(float(m.group(1)), w), end=0.0, end_fraction=1.0)
    if key == "train_freq" and isinstance(value, (list, tuple)):
        if len(value) != 2 or value[1] not in ("step", "episode"):
            raise ConfigError(f"{w}: expected N or [N, 'step'|'episode'], got {value!r}")
        return (_as_int(value[0], w, 1), value[1])
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{w}: expected true/false, got {value!r}")
        return value
    if isinstance(default, int):
        return _as_int(value, w)
    if isinstance(default, float):
        return _as_float(value, w)
    if isinstance(default, str):
        # e.g. SAC's ent_coef: "auto", "auto_0.1" or a number
        if not isinstance(value, (str, int, float)) or isinstance(value, bool):
            raise ConfigError(f"{w}: expected a string or a number, got {value!r}")
        return value
    return value


def _algo_kwargs(algo: str, hyper: Mapping[str, Any], where: str, n_envs: int) -> dict[str, Any]:
    """rl_zoo3-style hyperparameters -> keyword arguments of the SB3 algorithm."""
    cls = ALGOS[algo]
    params = {
        n: p
        for n, p in inspect.signature(cls.__init__).parameters.items()
        if n != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }
    policy = hyper.get("policy", "MlpPolicy")
    if not isinstance(policy, str):
        raise ConfigError(f"{where}.policy: expected a name like 'MlpPolicy', got {policy!r}")
    kwargs: dict[str, Any] = {"policy": policy}
    for key, value in hyper.items():
        if key in _ZOO_KEYS:
            continue
        if key in _ZOO_UNSUPPORTED:
            raise ConfigError(
                f"{where}.{key}: rl_zoo3's {key!r} is not supported by safeshield train "
                "(the env comes from the env: and shield: sections)"
            )
        if key in _RESERVED:
            raise ConfigError(f"{where}.{key}: set by safeshield train, remove it from the config")
        if key not in params:
            known = sorted((set(params) - _RESERVED - {"policy"}) | _ZOO_KEYS)
            raise ConfigError(
                f"{where}: unknown hyperparameter {key!r} for {cls.__name__}; known: {known}"
            )
        kwargs[key] = _coerce(key, value, params[key].default, where)
    if "policy_kwargs" in hyper:
        kwargs["policy_kwargs"] = _policy_kwargs(hyper["policy_kwargs"], f"{where}.policy_kwargs")
    noise = _action_noise(hyper, where, n_envs)
    if noise is not None:
        if algo not in OFF_POLICY:
            raise ConfigError(f"{where}.noise_type: action noise is for sac/td3, not {algo}")
        kwargs["action_noise"] = noise
    return kwargs


def parse_train_config(
    algo: str,
    data: Mapping[str, Any],
    source: str = "<config>",
    *,
    shield: bool | None = None,
    timesteps: int | None = None,
    seed: int | None = None,
    n_envs: int | None = None,
    env_overrides: Mapping[str, Any] | None = None,
) -> TrainConfig:
    """Validate a train-config mapping; keyword arguments override it (as the CLI flags do).

    Raises :class:`ConfigError` naming ``source`` and the field on unknown keys, wrong types
    and inconsistent options.
    """
    algo = str(algo).lower()
    if algo not in ALGOS:
        raise ConfigError(f"--algo: {algo!r} is not one of {sorted(ALGOS)}")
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
    if shield is not None:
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


def _check_env_kwargs(env: Mapping[str, Any], source: str) -> None:
    kw = dict(env)
    if "render_mode" in kw:
        raise ConfigError(f"{source}: env.render_mode: training envs do not render")
    from safeshield_env.envs.config import make_config  # imports the task; only when needed

    try:
        make_config(kw.pop("config", None), **kw)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_train_config(algo: str, config: str | Path | None = None, **overrides: Any) -> TrainConfig:
    """Read ``configs/train/<algo>.yaml`` (or ``config``: a name there or a path) and validate it.

    ``overrides`` are those of :func:`parse_train_config` (``shield``, ``timesteps``, ``seed``,
    ``n_envs``, ``env_overrides``).
    """
    path = config_path("train", str(config) if config is not None else str(algo).lower())
    return parse_train_config(algo, load_yaml(path), str(path), **overrides)


# ---------------------------------------------------------------------------------------------
# Envs
# ---------------------------------------------------------------------------------------------
class EpisodeFigures(gym.Wrapper):
    """Copies the shield's counters into flat info keys (``interventions``, ``stops``; 0
    without a shield) so that Monitor can write them with the other :data:`EPISODE_KEYS`."""

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        sh = info.get("shield") or {}
        info["interventions"] = int(sh.get("interventions", 0))
        info["stops"] = int(sh.get("stops", 0))
        info.setdefault("is_success", False)
        info.setdefault("contacts_while_moving", 0)
        return obs, r, term, trunc, info


def make_env(
    env_kwargs: Mapping[str, Any] | None = None,
    shield: ShieldSettings | None = None,
    rank: int = 0,
    monitor_dir: str | Path | None = None,
    append_monitor: bool = False,
) -> Callable[[], gym.Env]:
    """A picklable factory of one training env: the env, the shield if ``shield.enabled``,
    :class:`EpisodeFigures`, and SB3's Monitor (CSV ``monitor_dir/<rank>.monitor.csv``).

    Seeding is left to the VecEnv (``venv.seed(s)`` resets env ``i`` with ``s + i``).
    """
    kwargs = dict(env_kwargs or {})

    def _init() -> gym.Env:
        on = shield is not None and shield.enabled
        env = build_env(kwargs, on, shield.wrapper_kwargs() if on else None)
        env = EpisodeFigures(env)
        filename = None
        if monitor_dir is not None:
            Path(monitor_dir).mkdir(parents=True, exist_ok=True)
            filename = str(Path(monitor_dir) / str(rank))
        return Monitor(
            env, filename, info_keywords=EPISODE_KEYS, override_existing=not append_monitor
        )

    return _init


def make_vec_env(
    cfg: TrainConfig,
    monitor_dir: str | Path | None = None,
    vecnormalize_path: str | Path | None = None,
    append_monitor: bool = False,
) -> VecEnv:
    """The training VecEnv of ``cfg``: SubprocVecEnv (DummyVecEnv for one env or
    ``train.vec_env: dummy``) and VecNormalize if configured, with its statistics loaded from
    ``vecnormalize_path`` when given (resume)."""
    n = cfg.n_envs
    fns = [make_env(cfg.env, cfg.shield, i, monitor_dir, append_monitor) for i in range(n)]
    kind = cfg.train.vec_env
    if kind == "subproc" or (kind == "auto" and n > 1):
        venv: VecEnv = SubprocVecEnv(fns)
    else:
        venv = DummyVecEnv(fns)
    norm = cfg.normalize_kwargs
    if norm is None:
        if vecnormalize_path is not None:
            raise SafeShieldError(
                f"{vecnormalize_path}: VecNormalize stats given for a run without normalize"
            )
        return venv
    if vecnormalize_path is not None:
        venv = VecNormalize.load(str(vecnormalize_path), venv)
        venv.training = True
        return venv
    return VecNormalize(venv, **norm)


# ---------------------------------------------------------------------------------------------
# Replay buffer storing the executed action
# ---------------------------------------------------------------------------------------------
def executed_buffer_actions(
    buffer_action: np.ndarray, infos: Sequence[Mapping[str, Any]], space: gym.spaces.Box
) -> np.ndarray:
    """Replace each env's buffer action by the shield's executed action where it intervened.

    The executed action (in the action space's units, as the env received it) is rescaled to
    [-1, 1] exactly as SB3 scales its buffer actions (``policy.scale_action``) and clipped.
    """
    out = np.array(buffer_action, dtype=np.float32, copy=True)
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    for i, info in enumerate(infos):
        sh = info.get("shield") if isinstance(info, Mapping) else None
        if not sh or not sh.get("intervened"):
            continue
        a = np.asarray(sh["executed_action"], dtype=np.float64).reshape(out.shape[1:])
        out[i] = np.clip(2.0 * (a - low) / (high - low) - 1.0, -1.0, 1.0)
    return out


class ExecutedActionReplayBuffer(ReplayBuffer):
    """ReplayBuffer that stores the shield's executed action instead of the proposed one on the
    steps where the shield intervened (``shield.store_executed_action: true``)."""

    #: Stored transitions whose action was replaced (for tests and diagnostics).
    substituted: int = 0

    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        """As ``ReplayBuffer.add``, with the executed action where the shield intervened."""
        new = executed_buffer_actions(
            np.asarray(action).reshape(self.n_envs, -1), infos, self.action_space
        )
        self.substituted += int(np.any(new != np.asarray(action).reshape(new.shape), axis=1).sum())
        super().add(obs, next_obs, new, reward, done, infos)


def build_model(cfg: TrainConfig, venv: VecEnv, verbose: int = 0) -> BaseAlgorithm:
    """A new SB3 model of ``cfg`` on ``venv`` (CPU, seeded with ``cfg.train.seed``)."""
    kwargs = cfg.algo_kwargs(venv.num_envs)
    if cfg.algo in OFF_POLICY and cfg.shield.enabled and cfg.shield.store_executed_action:
        kwargs["replay_buffer_class"] = ExecutedActionReplayBuffer
    try:
        return ALGOS[cfg.algo](
            env=venv, seed=cfg.train.seed, device="cpu", verbose=verbose, **kwargs
        )
    except (TypeError, ValueError, AssertionError, KeyError) as exc:
        raise ConfigError(
            f"{cfg.source}: cannot build {cfg.algo.upper()} from its hyperparameters: {exc}"
        ) from None


# ---------------------------------------------------------------------------------------------
# Loading trained models
# ---------------------------------------------------------------------------------------------
class NormalizedPolicy:
    """SB3-style ``predict`` that first normalises observations with VecNormalize statistics,
    as the model saw them in training (``vec_normalize`` None: observations unchanged)."""

    def __init__(self, model: BaseAlgorithm, vec_normalize: VecNormalize | None = None):
        self.model = model
        self.vec_normalize = vec_normalize

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """As ``BaseAlgorithm.predict``."""
        if self.vec_normalize is not None:
            obs = self.vec_normalize.normalize_obs(np.asarray(obs, dtype=np.float32))
        return self.model.predict(
            obs, state=state, episode_start=episode_start, deterministic=deterministic
        )


@dataclass
class TrainedModel:
    """A loaded model and how it was trained.

    Attributes
    ----------
    policy : NormalizedPolicy
        The model with its observation normalisation.
    algo : str
    path, vecnormalize : Path
        The model file and the statistics loaded (None: none saved).
    config : TrainConfig or None
        The safeshield run's config, if the model comes from ``safeshield train``.
    env_kwargs : dict
        Env kwargs of the training run (safeshield or rl_zoo3), else empty.
    shield : bool or None
        Whether it trained inside the shield (None: unknown).
    shield_options : dict
        ``ShieldWrapper`` kwargs of the training run.
    """

    policy: NormalizedPolicy
    algo: str
    path: Path
    vecnormalize: Path | None
    config: TrainConfig | None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    shield: bool | None = None
    shield_options: dict[str, Any] = field(default_factory=dict)


def companion(model_path: str | Path, kind: str) -> Path:
    """``<stem>_<kind>`` beside a model file: ``vecnormalize.pkl``, ``replay_buffer.pkl``,
    ``stats.json``."""
    p = Path(model_path)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    return p.with_name(f"{stem}_{kind}")


def find_vecnormalize(model_path: str | Path) -> Path | None:
    """VecNormalize statistics saved beside a model: ``<stem>_vecnormalize.pkl`` (safeshield),
    else rl_zoo3's ``vecnormalize.pkl`` in the folder or its ``<env id>`` subfolder."""
    p = Path(model_path)
    cands = [companion(p, "vecnormalize.pkl"), p.parent / "vecnormalize.pkl"]
    cands += [
        p.parent / i.replace("/", "-") / "vecnormalize.pkl" for i in (ENV_ID, SHIELDED_ENV_ID)
    ]
    return next((c for c in cands if c.is_file()), None)


def _run_config_for(model_path: Path) -> TrainConfig | None:
    for d in (model_path.parent, model_path.parent.parent):
        f = d / "config.yaml"
        if f.is_file():
            data = load_yaml(f)
            if "algo" in data:
                return parse_train_config(str(data["algo"]), data, str(f))
    return None


class _ZooLoader(yaml.SafeLoader):
    """SafeLoader that also reads the OrderedDict tag of rl_zoo3's ``args.yml``."""


_ZooLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
    lambda loader, node: dict(loader.construct_sequence(node.value[0], deep=True)),
)


def _zoo_run_args(model_path: Path) -> dict[str, Any] | None:
    """rl_zoo3's saved arguments (``<log>/<env id>/args.yml`` beside the model), if any."""
    for env_id in (ENV_ID, SHIELDED_ENV_ID):
        f = model_path.parent / env_id.replace("/", "-") / "args.yml"
        if f.is_file():
            try:
                data = yaml.load(f.read_text(), Loader=_ZooLoader)  # a SafeLoader subclass
            except yaml.YAMLError as exc:
                raise SafeShieldError(f"{f}: cannot read rl_zoo3's arguments: {exc}") from None
            return data if isinstance(data, dict) else None
    return None


def detect_algo(model_path: str | Path) -> str:
    """The algorithm of an SB3 ``.zip``, from its policy class and saved attributes."""
    try:
        with zipfile.ZipFile(model_path) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise SafeShieldError(f"{model_path}: not a stable-baselines3 model file ({exc})") from None
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    for algo in ALGOS:
        if module.startswith(f"stable_baselines3.{algo}."):
            return algo
    # PPO's policy lives in stable_baselines3.common.policies (shared with A2C)
    if {"clip_range", "n_epochs"} <= set(data):
        return "ppo"
    raise SafeShieldError(
        f"{model_path}: cannot tell the algorithm (policy module {module!r}); "
        f"expected one of {sorted(ALGOS)}"
    )


def load_trained(path: str | Path) -> TrainedModel:
    """Load a model for evaluation with its VecNormalize statistics and training settings
    (from the safeshield run's ``config.yaml`` or rl_zoo3's ``args.yml``).

    Raises :class:`SafeShieldError` if the file is missing or not an SB3 model, or if its run
    was normalised and the statistics are missing (the policy would see wrong inputs).
    """
    p = Path(path)
    if not p.is_file():
        raise SafeShieldError(f"--model: no such file {p}")
    cfg = _run_config_for(p)
    zoo = _zoo_run_args(p) if cfg is None else None
    env_kwargs: dict[str, Any] = {}
    shield: bool | None = None
    shield_options: dict[str, Any] = {}
    if cfg is not None:
        algo, env_kwargs, shield = cfg.algo, dict(cfg.env), cfg.shield.enabled
        shield_options = cfg.shield.wrapper_kwargs()
    elif zoo is not None and str(zoo.get("algo")) in ALGOS:
        algo = str(zoo["algo"])
        env_kwargs = dict(zoo.get("env_kwargs") or {})
        # the shielded id takes the wrapper's options as its `shield` kwarg
        shield_options = dict(env_kwargs.pop("shield", None) or {})
        shield = zoo.get("env") == SHIELDED_ENV_ID
    else:
        algo = detect_algo(p)
    model = ALGOS[algo].load(str(p), device="cpu")
    vn_path = find_vecnormalize(p)
    if vn_path is None and cfg is not None and cfg.normalize_kwargs is not None:
        raise SafeShieldError(
            f"{p}: the run normalises observations but "
            f"{companion(p, 'vecnormalize.pkl')} is missing"
        )
    vn = None
    if vn_path is not None:
        dummy = DummyVecEnv([lambda: _SpacesOnly(model.observation_space, model.action_space)])
        vn = VecNormalize.load(str(vn_path), dummy)
        vn.training, vn.norm_reward = False, False
    return TrainedModel(
        NormalizedPolicy(model, vn), algo, p, vn_path, cfg, env_kwargs, shield, shield_options
    )


class _SpacesOnly(gym.Env):
    """Stand-in env that only carries spaces (VecNormalize.load wants a VecEnv to check them)."""

    def __init__(self, obs_space: gym.Space, act_space: gym.Space):
        self.observation_space, self.action_space = obs_space, act_space


# ---------------------------------------------------------------------------------------------
# Training figures, evaluation, checkpoints
# ---------------------------------------------------------------------------------------------
@dataclass
class TrainingStats:
    """Per-episode training figures accumulated over a run (kept across ``--resume``)."""

    episodes: int = 0
    contacts_while_moving: int = 0
    episodes_with_contact: int = 0
    interventions: int = 0
    stops: int = 0
    successes: int = 0
    return_sum: float = 0.0
    wall_time_s: float = 0.0
    recent: deque = field(default_factory=lambda: deque(maxlen=100))

    def add(self, ret: float, success: bool, contacts: int, interventions: int, stops: int) -> None:
        """Count one finished episode."""
        self.episodes += 1
        self.contacts_while_moving += contacts
        self.episodes_with_contact += int(contacts > 0)
        self.interventions += interventions
        self.stops += stops
        self.successes += int(success)
        self.return_sum += ret
        self.recent.append((ret, bool(success)))

    def summary(self) -> dict[str, Any]:
        """Totals and means (``*_last100``: over the last 100 episodes)."""
        n = max(self.episodes, 1)
        rec = list(self.recent)
        return {
            "episodes": self.episodes,
            "contacts_while_moving": self.contacts_while_moving,
            "episodes_with_contact": self.episodes_with_contact,
            "interventions_mean": self.interventions / n,
            "stops_mean": self.stops / n,
            "success_rate": self.successes / n,
            "return_mean": self.return_sum / n,
            # None, not NaN, without episodes: the summary is written as strict JSON
            "return_mean_last100": float(np.mean([r for r, _ in rec])) if rec else None,
            "success_rate_last100": float(np.mean([s for _, s in rec])) if rec else None,
            "wall_time_s": self.wall_time_s,
        }

    def to_json(self) -> dict[str, Any]:
        """State for a checkpoint."""
        d = {
            k: getattr(self, k)
            for k in (
                "episodes",
                "contacts_while_moving",
                "episodes_with_contact",
                "interventions",
                "stops",
                "successes",
                "return_sum",
                "wall_time_s",
            )
        }
        d["recent"] = [list(x) for x in self.recent]
        return d

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> TrainingStats:
        """Inverse of :meth:`to_json`."""
        s = cls(**{k: v for k, v in d.items() if k != "recent"})
        s.recent.extend((float(r), bool(ok)) for r, ok in d.get("recent", []))
        return s


class ShieldStatsCallback(BaseCallback):
    """Logs the shield's and the safety figures of every finished training episode.

    TensorBoard keys (means over the episodes since the last dump): ``shield/interventions``,
    ``shield/stops``, ``safety/contacts_while_moving``, ``rollout/success``; running totals
    ``safety/contacts_while_moving_total`` and ``safety/episodes_with_contact_total``.
    """

    def __init__(self, stats: TrainingStats):
        super().__init__()
        self.stats = stats

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if not done or "episode" not in info:
                continue
            contacts = int(info.get("contacts_while_moving", 0))
            iv, st = int(info.get("interventions", 0)), int(info.get("stops", 0))
            ok = bool(info.get("is_success", False))
            self.stats.add(float(info["episode"]["r"]), ok, contacts, iv, st)
            self.logger.record_mean("shield/interventions", iv)
            self.logger.record_mean("shield/stops", st)
            self.logger.record_mean("safety/contacts_while_moving", contacts)
            self.logger.record_mean("rollout/success", float(ok))
            st_ = self.stats
            self.logger.record("safety/contacts_while_moving_total", st_.contacts_while_moving)
            self.logger.record("safety/episodes_with_contact_total", st_.episodes_with_contact)
        return True


def save_model_with_stats(model: BaseAlgorithm, path: Path, replay_buffer: bool = False) -> None:
    """Save ``model`` to ``path`` (.zip) with its VecNormalize statistics (and replay buffer)
    beside it; each file atomically, the model last (its presence marks a complete set)."""
    vn = model.get_vec_normalize_env()
    if vn is not None:
        with atomic_path(companion(path, "vecnormalize.pkl")) as tmp:
            vn.save(str(tmp))
    if replay_buffer:
        with atomic_path(companion(path, "replay_buffer.pkl")) as tmp:
            model.save_replay_buffer(tmp)
    with atomic_path(path) as tmp:
        model.save(tmp)


class PeriodicEval(BaseCallback):
    """EvalCallback-style evaluation every ``freq`` env steps through
    :func:`safeshield_env.rollout.run_episodes` (the one loop), in a separate env built like the
    training envs (shielded iff training is), with the training VecNormalize statistics.

    Logs ``eval/*`` (return, success, contacts while moving, interventions, stops, tracking
    error), appends to ``evaluations.json`` and saves ``best_model.zip`` on a new best return.
    """

    def __init__(self, cfg: TrainConfig, run_dir: Path, history: list[dict[str, Any]]):
        super().__init__()
        self.cfg, self.run_dir, self.history = cfg, run_dir, history
        self.best = max((h["return_mean"] for h in history), default=-np.inf)
        self.env: gym.Env | None = None
        self._next = 0

    def _on_training_start(self) -> None:
        f = self.cfg.train.eval_freq
        self._next = (self.num_timesteps // f + 1) * f

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            f = self.cfg.train.eval_freq
            self._next = (self.num_timesteps // f + 1) * f
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, Any]:
        """Run the evaluation episodes now; returns the summary."""
        if self.env is None:
            sh = self.cfg.shield
            self.env = build_env(
                self.cfg.env, sh.enabled, sh.wrapper_kwargs() if sh.enabled else None
            )
        policy = NormalizedPolicy(self.model, self.model.get_vec_normalize_env())
        stats = run_episodes(
            self.env,
            policy,
            self.cfg.train.eval_episodes,
            seed=self.cfg.train.eval_seed,
            deterministic=True,
        )
        s = dict(summarize(stats), timesteps=int(self.num_timesteps))
        for k in (
            "return_mean",
            "success_rate",
            "contacts_while_moving",
            "interventions_mean",
            "stops_mean",
            "tracking_error_mean",
        ):
            self.logger.record(f"eval/{k}", s[k])
        self.logger.dump(self.num_timesteps)
        self.history.append(s)
        with atomic_open(self.run_dir / "evaluations.json") as f:
            json.dump(self.history, f, indent=1)
        if s["return_mean"] > self.best:
            self.best = s["return_mean"]
            save_model_with_stats(self.model, self.run_dir / "best_model.zip")
        return s

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Close the evaluation env."""
        if self.env is not None:
            self.env.close()
            self.env = None


_CKPT = re.compile(r"ckpt_(\d+)\.zip")


@dataclass(frozen=True)
class Checkpoint:
    """One checkpoint: the model file and its step count (companions via :func:`companion`)."""

    model: Path
    steps: int


def list_checkpoints(ckpt_dir: str | Path) -> list[Checkpoint]:
    """Complete checkpoints in ``ckpt_dir``, oldest first."""
    d = Path(ckpt_dir)
    found = [(m, p) for p in d.glob("ckpt_*.zip") if (m := _CKPT.fullmatch(p.name))]
    return sorted((Checkpoint(p, int(m.group(1))) for m, p in found), key=lambda c: c.steps)


class Checkpointer(BaseCallback):
    """Saves a checkpoint every ``freq`` env steps: model, VecNormalize statistics, replay buffer
    (off-policy) and training figures, into ``checkpoints/ckpt_<steps>.*``; keeps the last
    ``keep``. :meth:`save` is also called on Ctrl-C and at the end of training."""

    def __init__(
        self,
        ckpt_dir: Path,
        freq: int,
        keep: int,
        stats: TrainingStats,
        off_policy: bool,
        clock: Callable[[], float],
    ):
        super().__init__()
        self.dir, self.freq, self.keep, self.stats = ckpt_dir, freq, keep, stats
        self.off_policy, self.clock = off_policy, clock
        self._next = 0

    def _on_training_start(self) -> None:
        if self.freq:
            self._next = (self.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        if self.freq and self.num_timesteps >= self._next:
            self._next = (self.num_timesteps // self.freq + 1) * self.freq
            self.save(self.model)
        return True

    def save(self, model: BaseAlgorithm) -> Path:
        """Write a checkpoint of ``model`` at its current step count; returns the model path."""
        path = self.dir / f"ckpt_{model.num_timesteps:09d}.zip"
        self.stats.wall_time_s = self.clock()
        with atomic_open(companion(path, "stats.json")) as f:
            json.dump(self.stats.to_json(), f)
        save_model_with_stats(model, path, replay_buffer=self.off_policy)
        for old in list_checkpoints(self.dir)[: -self.keep]:
            for f in [old.model] + [
                companion(old.model, k)
                for k in ("vecnormalize.pkl", "replay_buffer.pkl", "stats.json")
            ]:
                f.unlink(missing_ok=True)
        return path


def _tensorboard_writer(folder: Path) -> KVWriter | None:
    """SB3's TensorBoard writer, or None (with a warning) when tensorboard is not installed."""
    try:
        from stable_baselines3.common.logger import TensorBoardOutputFormat

        return TensorBoardOutputFormat(str(folder))
    except (ImportError, AssertionError):
        warnings.warn(
            "tensorboard is not installed: no TensorBoard logs (pip install tensorboard)",
            stacklevel=2,
        )
        return None


def _logger(run_dir: Path, start: int, verbose: int) -> Logger:
    # One CSV per training segment: SB3's CSV writer truncates its file, and a resumed run
    # must not lose the earlier segment's log. TensorBoard merges event files of one folder.
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    formats: list[KVWriter] = [CSVOutputFormat(str(logs / f"progress_{start:09d}.csv"))]
    if verbose:
        formats.insert(0, HumanOutputFormat(sys.stdout))
    tb = _tensorboard_writer(run_dir / "tb")
    if tb is not None:
        formats.append(tb)
    return Logger(str(logs), formats)


@dataclass
class TrainResult:
    """What :func:`train` did.

    Attributes
    ----------
    run_dir : Path
    model_path : Path
        ``final_model.zip`` (Ctrl-C raises KeyboardInterrupt after its checkpoint instead).
    num_timesteps : int
        Env steps done in total (all segments).
    training : dict
        :meth:`TrainingStats.summary`.
    last_eval : dict or None
        The last periodic evaluation's summary.
    """

    run_dir: Path
    model_path: Path
    num_timesteps: int
    training: dict[str, Any]
    last_eval: dict[str, Any] | None


def default_run_dir(algo: str, shield: bool, seed: int) -> Path:
    """``runs/<algo>_<shield|noshield>_s<seed>``."""
    return Path("runs") / f"{algo}_{'shield' if shield else 'noshield'}_s{seed}"


def _resume_config(run_dir: Path, algo: str, given: Mapping[str, Any]) -> TrainConfig:
    f = run_dir / "config.yaml"
    if not f.is_file():
        raise SafeShieldError(f"--resume: {f} not found (is {run_dir} a safeshield train run?)")
    data = load_yaml(f)
    cfg = parse_train_config(algo, data, str(f), timesteps=given.get("timesteps"))
    saved = {"shield": cfg.shield.enabled, "seed": cfg.train.seed, "n_envs": cfg.n_envs}
    for k, v in saved.items():
        if given.get(k) is not None and given[k] != v:
            raise SafeShieldError(
                f"--resume: the run has {k}={v!r}; it cannot change to "
                f"{given[k]!r} (start a new --out instead)"
            )
    for k, v in (given.get("env_overrides") or {}).items():
        if cfg.env.get(k) != v:
            raise SafeShieldError(
                f"--resume: the run's env has {k}={cfg.env.get(k)!r}; it cannot change to {v!r}"
            )
    return cfg


def train(
    algo: str,
    config: str | Path | None = None,
    *,
    shield: bool | None = None,
    timesteps: int | None = None,
    seed: int | None = None,
    n_envs: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    env_overrides: Mapping[str, Any] | None = None,
    progress_bar: bool = False,
    verbose: int = 0,
    callbacks: Sequence[BaseCallback] = (),
) -> TrainResult:
    """Train an SB3 agent; see the module docstring for the run folder it writes.

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
    config : str or path, optional
        Train config (default ``configs/train/<algo>.yaml``); ignored with ``resume`` (the run's
        ``config.yaml`` is used).
    shield, timesteps, seed, n_envs, env_overrides
        Override the config (``--shield/--no-shield``, ``--timesteps``, ...). On resume only
        ``timesteps`` may differ from the run (to extend it); others must match.
    out : path, optional
        Run folder (default :func:`default_run_dir`). A new run refuses a folder that holds one.
    resume : bool
        Continue from the latest checkpoint in ``out``: model, replay buffer and VecNormalize
        statistics, with ``reset_num_timesteps=False``, up to the same total step count.
    progress_bar : bool
        SB3's progress bar (tqdm + rich).
    verbose : int
        SB3 verbosity (1: training tables on stdout).
    callbacks : sequence of BaseCallback
        Extra callbacks.

    Returns
    -------
    TrainResult

    Raises
    ------
    KeyboardInterrupt
        After saving a checkpoint (continue with ``resume=True``).
    """
    algo = str(algo).lower()
    given = {
        "shield": shield,
        "timesteps": timesteps,
        "seed": seed,
        "n_envs": n_envs,
        "env_overrides": env_overrides,
    }
    if resume:
        if out is None:
            raise SafeShieldError("--resume needs --out RUN_DIR (the run to continue)")
        run_dir = Path(out)
        cfg = _resume_config(run_dir, algo, given)
        ckpts = list_checkpoints(run_dir / "checkpoints")
        if not ckpts:
            raise SafeShieldError(f"--resume: no checkpoint in {run_dir / 'checkpoints'}")
        ckpt: Checkpoint | None = ckpts[-1]
    else:
        cfg = load_train_config(
            algo,
            config,
            shield=shield,
            timesteps=timesteps,
            seed=seed,
            n_envs=n_envs,
            env_overrides=env_overrides,
        )
        run_dir = (
            Path(out)
            if out is not None
            else default_run_dir(algo, cfg.shield.enabled, cfg.train.seed)
        )
        if (run_dir / "config.yaml").exists():
            raise SafeShieldError(
                f"--out: {run_dir} already holds a run; continue it with "
                "--resume or choose another --out"
            )
        ckpt = None
    run_dir.mkdir(parents=True, exist_ok=True)
    with atomic_open(run_dir / "config.yaml") as f:
        f.write(f"# effective config of this run (safeshield train, from {cfg.source})\n")
        yaml.safe_dump(cfg.to_dict(), f, sort_keys=False)

    torch.set_num_threads(cfg.train.num_threads)
    off = cfg.algo in OFF_POLICY
    if ckpt is not None:
        for need, kind in (
            (cfg.normalize_kwargs is not None, "vecnormalize.pkl"),
            (off, "replay_buffer.pkl"),
        ):
            if need and not companion(ckpt.model, kind).is_file():
                raise SafeShieldError(f"--resume: {companion(ckpt.model, kind)} is missing")
        stats = TrainingStats.from_json(json.loads(companion(ckpt.model, "stats.json").read_text()))
    else:
        stats = TrainingStats()
    history: list[dict[str, Any]] = []
    if ckpt is not None and (run_dir / "evaluations.json").is_file():
        history = [
            h
            for h in json.loads((run_dir / "evaluations.json").read_text())
            if h["timesteps"] <= ckpt.steps
        ]

    venv = make_vec_env(
        cfg,
        run_dir / "monitor",
        companion(ckpt.model, "vecnormalize.pkl")
        if ckpt and cfg.normalize_kwargs is not None
        else None,
        append_monitor=ckpt is not None,
    )
    evaluator: PeriodicEval | None = None
    model: BaseAlgorithm | None = None
    t0, wall0 = time.perf_counter(), stats.wall_time_s
    try:
        if ckpt is None:
            model = build_model(cfg, venv, verbose)
        else:
            model = ALGOS[cfg.algo].load(
                str(ckpt.model), env=venv, device="cpu", print_system_info=False
            )
            model.verbose = verbose
            if off:
                model.load_replay_buffer(companion(ckpt.model, "replay_buffer.pkl"))
            # A fresh, reproducible stream for the continued segment.
            model.set_random_seed(cfg.train.seed + model.num_timesteps)
        start = model.num_timesteps
        model.set_logger(_logger(run_dir, start, verbose))
        saver = Checkpointer(
            run_dir / "checkpoints",
            cfg.train.checkpoint_freq,
            cfg.train.keep_checkpoints,
            stats,
            off,
            lambda: wall0 + time.perf_counter() - t0,
        )
        cbs: list[BaseCallback] = [ShieldStatsCallback(stats), saver]
        if cfg.train.eval_freq:
            evaluator = PeriodicEval(cfg, run_dir, history)
            cbs.append(evaluator)
        cbs.extend(callbacks)
        remaining = cfg.n_timesteps - start
        try:
            if remaining > 0:
                model.learn(
                    remaining,
                    callback=CallbackList(cbs),
                    log_interval=cfg.train.log_interval,
                    reset_num_timesteps=False,
                    progress_bar=progress_bar,
                )
        except KeyboardInterrupt:
            path = saver.save(model)
            print(
                f"safeshield train: interrupted at {model.num_timesteps} steps; saved {path}; "
                f"continue with --resume --out {run_dir}",
                file=sys.stderr,
            )
            raise
        saver.save(model)
        final = run_dir / "final_model.zip"
        save_model_with_stats(model, final)
        summary = {
            "algo": cfg.algo,
            "shield": cfg.shield.enabled,
            "seed": cfg.train.seed,
            "n_envs": cfg.n_envs,
            "timesteps": int(model.num_timesteps),
            "training": stats.summary(),
            "last_eval": history[-1] if history else None,
        }
        summary["steps_per_s"] = model.num_timesteps / max(stats.wall_time_s, 1e-9)
        with atomic_open(run_dir / "train_summary.json") as f:
            json.dump(summary, f, indent=2)
        return TrainResult(
            run_dir,
            final,
            int(model.num_timesteps),
            stats.summary(),
            history[-1] if history else None,
        )
    finally:
        if evaluator is not None:
            evaluator.close()
        if model is not None and getattr(model, "_logger", None) is not None:
            model.logger.close()
        # After Ctrl-C the subprocess workers may be gone already: closing must not mask it.
        with contextlib.suppress(EOFError, BrokenPipeError, ConnectionError, OSError):
            venv.close()


__all__ = [
    "ALGOS",
    "EPISODE_KEYS",
    "OFF_POLICY",
    "Checkpoint",
    "Checkpointer",
    "EpisodeFigures",
    "ExecutedActionReplayBuffer",
    "NormalizedPolicy",
    "PeriodicEval",
    "RunSettings",
    "ShieldSettings",
    "ShieldStatsCallback",
    "TrainConfig",
    "TrainResult",
    "TrainedModel",
    "TrainingStats",
    "build_model",
    "companion",
    "default_run_dir",
    "detect_algo",
    "executed_buffer_actions",
    "find_vecnormalize",
    "list_checkpoints",
    "load_train_config",
    "load_trained",
    "make_env",
    "make_vec_env",
    "parse_expression",
    "parse_train_config",
    "save_model_with_stats",
    "train",
]
