"""Building the env, with or without the shield: the one assembly.

Every shielded id (``SafeShield/DrawLetterShielded-v0``, ``...-v1``,
``SafeShield/ReachShielded-v1``) is registered with
[`make_base`][safeshield_env.envs.make.make_base] as its entry point and
[`apply_shield`][safeshield_env.envs.make.apply_shield] as an ``additional_wrappers`` entry, so
``gym.make`` builds::

    ShieldWrapper(TimeLimit(OrderEnforcing(PassiveEnvChecker(DrawLetterEnv))))

(or ``ReachEnv``)

(``TimeLimit`` only where the id or ``max_episode_steps`` asks for one). The shield is the
outermost wrapper, so ``isinstance(env, ShieldWrapper)`` tells a shielded env and the shield
sees every truncation. [`make_env`][safeshield_env.envs.make.make_env] is ``gym.make`` of the
matching id, nothing else.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym

from safeshield_env import ENV_ID, SHIELDED_IDS
from safeshield_env.contracts import MotionSource
from safeshield_env.envs.config import make_config
from safeshield_env.envs.core import SafeShieldEnv
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.envs.reach import GoalConditionedEnv, ReachEnv
from safeshield_env.errors import ConfigError
from safeshield_env.shield.wrapper import ShieldWrapper

#: The keyword arguments ``ShieldWrapper`` takes besides the env (a mapping's keys).
SHIELD_OPTIONS: tuple[str, ...] = tuple(
    name
    for name in inspect.signature(ShieldWrapper.__init__).parameters
    if name not in ("self", "env")
)


def shield_options(shield: bool | str | Path | Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The ``ShieldWrapper`` keyword arguments ``shield`` asks for, or None for no shield.

    ``None`` or ``False``: no shield; ``True``: the wrapper's defaults; a string or path: a shield
    preset name (``configs/shield/<name>.yaml``) or YAML file, i.e. ``{"config": shield}``; a
    mapping: its keyword arguments (``SHIELD_OPTIONS``: ``config``, ``model``,
    ``ee_radius``, ``intervention_penalty``). An unknown key is a
    [`ConfigError`][safeshield_env.errors.ConfigError] naming it and the known keys.
    """
    if shield is None or shield is False:
        return None
    if shield is True:
        return {}
    if isinstance(shield, str | Path):
        return {"config": str(shield)}
    if isinstance(shield, Mapping):
        unknown = sorted(set(map(str, shield)) - set(SHIELD_OPTIONS))
        if unknown:
            raise ConfigError(
                f"unknown shield option {unknown[0]!r}; known keys: {sorted(SHIELD_OPTIONS)}"
            )
        return dict(shield)
    raise ConfigError(
        "shield: expected true/false, a preset name or a mapping of ShieldWrapper options, "
        f"got {shield!r}"
    )


def make_env(
    shield: bool | Mapping[str, Any] | None = None, env_id: str = ENV_ID, **env_kwargs: Any
) -> gym.Env:
    """``gym.make(env_id, **env_kwargs)``, or of its shielded id if ``shield`` asks for one.

    Parameters
    ----------
    shield : bool or mapping, optional
        See [`shield_options`][safeshield_env.envs.make.shield_options]: None/False no shield, True
        the default shield, a mapping the wrapper's keyword arguments (e.g. ``{"config":
        "paper"}``).
    env_id : str
        An unshielded id (``SafeShield/DrawLetter-v0``, the default; ``SafeShield/DrawLetter-v1``,
        ``SafeShield/Reach-v1``) or a shielded one (then ``shield`` may be omitted).
    **env_kwargs
        ``gym.make`` keyword arguments of the env (``letter``, ``human_motion``,
        ``render_mode``, ``max_episode_steps``, ...).

    Returns
    -------
    gymnasium.Env
        With a shield, ``ShieldWrapper`` is the outermost wrapper (the assembly above).
    """
    options = shield_options(shield)
    shielded_ids = set(SHIELDED_IDS.values())
    if env_id not in SHIELDED_IDS and env_id not in shielded_ids:
        known = sorted(set(SHIELDED_IDS) | shielded_ids)
        raise ConfigError(f"env_id: unknown id {env_id!r}; known: {known}")
    if env_id in shielded_ids:
        return _gym_make(env_id, **({} if options is None else {"shield": options}), **env_kwargs)
    if options is None:
        return _gym_make(env_id, **env_kwargs)
    return _gym_make(SHIELDED_IDS[env_id], shield=options, **env_kwargs)


def _gym_make(env_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make`` without Gymnasium's "out of date" notice for a v0 id: v0 is kept on
    purpose (the shipped agents and the paper's experiment use it), so jobs that ask for it
    by name should not print a deprecation on every env they build."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*is out of date", category=DeprecationWarning)
        return gym.make(env_id, **kwargs)


def make_task_env(
    render_mode: str | None = None,
    config: str | None = None,
    motion: MotionSource | None = None,
    **overrides: Any,
) -> SafeShieldEnv:
    """The env of the config's task: [`DrawLetterEnv`][safeshield_env.envs.DrawLetterEnv],
    ``ReachEnv``, or ``GoalConditionedEnv`` with ``goal_observation`` (the entry point of the v1
    ids; arguments as theirs)."""
    cfg = make_config(config, **dict(overrides))
    if cfg.task.kind == "reach":
        cls = GoalConditionedEnv if cfg.goal_observation else ReachEnv
    else:
        cls = DrawLetterEnv
    return cls(render_mode=render_mode, config=config, motion=motion, **overrides)


def make_base(shield: Mapping[str, Any] | bool | None = None, **env_kwargs: Any) -> SafeShieldEnv:
    """The entry point of the shielded ids: ``make_task_env(**env_kwargs)``; ``shield`` (the
    wrapper's options) stays in the spec's kwargs, where
    [`apply_shield`][safeshield_env.envs.make.apply_shield] reads it."""
    if shield is False:
        raise ConfigError("shield: a shielded id needs a shield; use its unshielded twin without")
    shield_options(shield)  # a bad value fails before the simulation starts
    return make_task_env(**env_kwargs)


def apply_shield(env: gym.Env) -> ShieldWrapper:
    """The ``additional_wrappers`` entry of the shielded ids: ``ShieldWrapper(env, **options)``
    with the options ``gym.make`` was given as ``shield=`` (kept in the env's spec)."""
    spec = env.unwrapped.spec
    options = shield_options((spec.kwargs if spec is not None else {}).get("shield", True))
    try:
        return ShieldWrapper(env, **(options or {}))
    except BaseException:
        env.close()  # a bad shield option must not leave a PyBullet client behind
        raise
