"""Model files: saving a model with its VecNormalize statistics (and replay buffer), the
checkpoints of a run, and loading a trained model for evaluation (a ``safeshield train`` run or an
rl_zoo3 log folder) with its normalisation and training settings."""

from __future__ import annotations

import base64
import json
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from policies.jobs.rl.config import TrainConfig, parse_train_config
from policies.jobs.rl.hyperparams import ALGOS
from policies.learners.buffers import ExecutedActionReplayBuffer

# re-exported: they were defined here before policies.pretrained (which needs no torch)
from policies.pretrained import PRETRAINED_DIR as PRETRAINED_DIR
from policies.pretrained import PRETRAINED_PREFIX as PRETRAINED_PREFIX
from policies.pretrained import model_path
from safeshield_env import ENV_ID, SHIELDED_ENV_ID
from safeshield_env.atomic import atomic_path
from safeshield_env.config import load_yaml
from safeshield_env.errors import SafeShieldError


def companion(model_path: str | Path, kind: str) -> Path:
    """``<stem>_<kind>`` beside a model file: ``vecnormalize.pkl``, ``replay_buffer.pkl``,
    ``stats.json``, ``config.yaml`` (a shipped model's run config)."""
    p = Path(model_path)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    return p.with_name(f"{stem}_{kind}")


_CKPT = re.compile(r"ckpt_(\d+)\.zip")

#: The models a ``safeshield train`` run folder holds: the model at the end of training and
#: the best periodic evaluation's (``--model RUN_DIR`` takes the first that is there).
FINAL_MODEL = "final_model.zip"
BEST_MODEL = "best_model.zip"
RUN_MODELS: tuple[str, ...] = (FINAL_MODEL, BEST_MODEL)


@dataclass(frozen=True)
class Checkpoint:
    """One checkpoint: the model file and its step count (companions via ``companion``)."""

    model: Path
    steps: int


def list_checkpoints(ckpt_dir: str | Path) -> list[Checkpoint]:
    """Complete checkpoints in ``ckpt_dir``, oldest first."""
    d = Path(ckpt_dir)
    found = [(m, p) for p in d.glob("ckpt_*.zip") if (m := _CKPT.fullmatch(p.name))]
    return sorted((Checkpoint(p, int(m.group(1))) for m, p in found), key=lambda c: c.steps)


def run_model(run_dir: str | Path) -> Path:
    """The model of a ``safeshield train`` run folder: its ``FINAL_MODEL``, else its
    ``BEST_MODEL``.

    Raises ``SafeShieldError`` naming the folder and the files looked for when neither is
    there (with the latest checkpoint, if any, to pass instead or to resume from).
    """
    d = Path(run_dir)
    for name in RUN_MODELS:
        if (d / name).is_file():
            return d / name
    looked = " or ".join(str(d / name) for name in RUN_MODELS)
    msg = f"--model: the folder {d} holds no trained model (looked for {looked})"
    ckpts = list_checkpoints(d / "checkpoints")
    if ckpts:
        msg += (
            f"; its latest checkpoint is {ckpts[-1].model} (give it as --model, or finish the "
            f"run with safeshield train --resume --out {d})"
        )
    raise SafeShieldError(msg)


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
    """The run config of a model: ``<stem>_config.yaml`` beside it (a shipped model), else the
    run folder's ``config.yaml`` (the model's folder or its parent, for checkpoints)."""
    cands = [companion(model_path, "config.yaml")]
    cands += [d / "config.yaml" for d in (model_path.parent, model_path.parent.parent)]
    for f in cands:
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


#: Where ``policies.learners.buffers.ExecutedActionReplayBuffer`` lived before the agents
#: and the jobs were apart: SB3 pickles a model's replay buffer class by module path, so a model
#: saved then (``pretrained:sac_M``, older runs and checkpoints) names this module.
_OLD_BUFFERS_MODULE = b"policies.rl.buffers"


def load_model(algo: str, path: str | Path, **kwargs: Any) -> BaseAlgorithm:
    """``ALGOS[algo].load(path, **kwargs)``, also for a model saved when its replay buffer class
    lived under its old module path (given to SB3 as the class it is now)."""
    custom: dict[str, Any] = {}
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        pickled = (data.get("replay_buffer_class") or {}).get(":serialized:", "")
        if _OLD_BUFFERS_MODULE in base64.b64decode(pickled):
            custom["replay_buffer_class"] = ExecutedActionReplayBuffer
    except (OSError, KeyError, ValueError, AttributeError, zipfile.BadZipFile):
        pass  # SB3's load reports what is wrong with the file
    return ALGOS[algo].load(str(path), custom_objects=custom or None, **kwargs)


def load_trained(path: str | Path) -> TrainedModel:
    """Load a model for evaluation with its VecNormalize statistics and training settings
    (from ``<stem>_config.yaml`` beside it, the safeshield run's ``config.yaml`` or rl_zoo3's
    ``args.yml``); ``path`` may name a shipped agent (``model_path``) or a ``safeshield
    train`` run folder (its model: ``run_model``).

    Raises ``SafeShieldError`` if the file is missing or not an SB3 model, if a folder
    holds no trained model, or if its run was normalised and the statistics are missing (the
    policy would see wrong inputs).
    """
    p = model_path(path)
    if p.is_dir():
        p = run_model(p)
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
    model = load_model(algo, p, device="cpu")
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
