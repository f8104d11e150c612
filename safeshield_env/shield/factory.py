"""Building the env, with or without the shield: :func:`make_env` (the one way every job builds
one) and :func:`make_shielded` (the entry point of ``SafeShield/DrawLetterShielded-v0``)."""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym

from safeshield_env import ENV_ID, SHIELDED_ENV_ID
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.errors import ConfigError
from safeshield_env.shield.wrapper import ShieldWrapper

#: The keyword arguments :class:`ShieldWrapper` takes besides the env (a mapping's keys).
SHIELD_OPTIONS: tuple[str, ...] = tuple(
    name
    for name in inspect.signature(ShieldWrapper.__init__).parameters
    if name not in ("self", "env")
)


def shield_options(shield: bool | str | Path | Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The ``ShieldWrapper`` keyword arguments ``shield`` asks for, or None for no shield.

    ``None`` or ``False``: no shield; ``True``: the wrapper's defaults; a string or path: a shield
    preset name (``configs/shield/<name>.yaml``) or YAML file, i.e. ``{"config": shield}``; a
    mapping: its keyword arguments (:data:`SHIELD_OPTIONS`: ``config``, ``model``,
    ``ee_radius``, ``intervention_penalty``). An unknown key is a
    :class:`~safeshield_env.errors.ConfigError` naming it and the known keys.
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


def make_env(shield: bool | Mapping[str, Any] | None = None, **env_kwargs: Any) -> gym.Env:
    """``gym.make("SafeShield/DrawLetter-v0", **env_kwargs)``, inside ``ShieldWrapper`` if asked.

    Parameters
    ----------
    shield : bool or mapping, optional
        See :func:`shield_options`: None/False no shield, True the default shield, a mapping
        the wrapper's keyword arguments (e.g. ``{"config": "paper"}``).
    **env_kwargs
        ``gym.make`` keyword arguments of the env (``letter``, ``human_motion``,
        ``render_mode``, ...).

    Returns
    -------
    gymnasium.Env
        The ShieldWrapper is the outermost wrapper (around Gymnasium's own), so
        ``isinstance(env, ShieldWrapper)`` tells a shielded env.
    """
    options = shield_options(shield)
    env = gym.make(ENV_ID, **env_kwargs)
    return env if options is None else _wrap(env, options)


def make_shielded(shield: Mapping[str, Any] | None = None, **env_kwargs: Any) -> gym.Env:
    """``DrawLetterEnv(**env_kwargs)`` wrapped in ``ShieldWrapper(**shield)``: the entry point of
    ``SafeShield/DrawLetterShielded-v0`` (``gym.make`` adds its own wrappers around it).

    ``shield`` takes the wrapper's keyword arguments (``config``, ``model``, ``ee_radius``,
    ``intervention_penalty``); everything else goes to the env.
    """
    options = shield_options(shield) if shield is not None else {}
    if options is None:
        raise ConfigError(f"shield: {SHIELDED_ENV_ID} is the shielded env; use {ENV_ID} without it")
    return _wrap(DrawLetterEnv(**env_kwargs), options)


def _wrap(env: gym.Env, options: Mapping[str, Any]) -> ShieldWrapper:
    try:
        return ShieldWrapper(env, **options)
    except BaseException:
        env.close()  # a bad shield option must not leave a PyBullet client behind
        raise
