"""rl-baselines3-zoo-format hyperparameters -> keyword arguments of the SB3 algorithm.

A train config keeps its hyperparameters as rl_zoo3 writes them (``n_timesteps``, ``n_envs``,
``normalize``, ``policy_kwargs: "dict(net_arch=[64, 64])"``, ``learning_rate: lin_3e-4``,
``noise_type``/``noise_std``, ``train_freq: [1, episode]``); ``algo_kwargs`` turns them into
what ``PPO(...)``/``SAC(...)``/``TD3(...)`` take, checking each against the algorithm's signature
and the type of its default, with errors naming the field.

Why not rl_zoo3's own code: its conversions are private methods of ``ExperimentManager``
(``_preprocess_schedules``, ``_preprocess_normalization``, ``_preprocess_action_noise``, ...)
that need a whole experiment (arguments, log folders) to call, ``eval()`` the string values of
``policy_kwargs`` and ``normalize`` (config text would run as code), and fail with asserts or
bare ``ValueError``s that name neither the file nor the field; importing it pulls optuna,
huggingface_hub, sb3_contrib and moviepy. What is reused is SB3's own: the linear schedule is
SB3's ``stable_baselines3.common.utils.LinearSchedule`` (rl_zoo3's ``SimpleLinearSchedule``
is the same function) and the noise classes are SB3's. The string values are read by a small
evaluator that allows literals, ``dict(...)`` and torch classes (``nn.ReLU``) only.
"""

from __future__ import annotations

import ast
import inspect
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
import stable_baselines3
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
    VectorizedActionNoise,
)
from stable_baselines3.common.utils import LinearSchedule

from policies.jobs.rl import ALGO_NAMES
from policies.learners.ppo_lagrangian import PPOLagrangian
from safeshield_env.config import require
from safeshield_env.errors import ConfigError

#: SB3 class of each algorithm name.
ALGOS: dict[str, type[BaseAlgorithm]] = {
    name: getattr(stable_baselines3, name.upper()) for name in ALGO_NAMES if name != "ppolag"
} | {"ppolag": PPOLagrangian}
#: Algorithms with a replay buffer.
OFF_POLICY: frozenset[str] = frozenset({"sac", "td3"})

# rl_zoo3 keys handled here rather than passed to the algorithm.
_ZOO_KEYS = frozenset(
    {"n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs", "noise_type", "noise_std"}
)
# ... of which these are action noise: off-policy algorithms only.
_NOISE_KEYS = frozenset({"noise_type", "noise_std"})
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
# Algorithm arguments the trainer sets itself.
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
_NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


def as_int(value: Any, where: str, minimum: int | None = None) -> int:
    """An integer config value (integral floats accepted: YAML reads ``1e6`` as a float)."""
    require(
        not isinstance(value, bool)
        and isinstance(value, (int, float))
        and not (isinstance(value, float) and not value.is_integer()),
        where,
        f"expected an integer, got {value!r}",
    )
    require(minimum is None or value >= minimum, where, f"must be >= {minimum}, got {value!r}")
    return int(value)


def as_float(value: Any, where: str) -> float:
    """A finite number."""
    require(
        not isinstance(value, bool) and isinstance(value, (int, float)) and np.isfinite(value),
        where,
        f"expected a finite number, got {value!r}",
    )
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
    require(
        isinstance(obj, type) and issubclass(obj, (torch.nn.Module, torch.optim.Optimizer)),
        where,
        f"{name!r} is not a torch class (use e.g. nn.ReLU, nn.Tanh, th.optim.Adam)",
    )
    return obj  # type: ignore[return-value]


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
        return {_literal(k, where): _literal(v, where) for k, v in pairs}  # type: ignore[arg-type]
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
    require(
        isinstance(value, Mapping),
        where,
        f"expected a mapping or a 'dict(...)' string, got {value!r}",
    )
    out = dict(value)
    for key in ("activation_fn", "optimizer_class"):
        if isinstance(out.get(key), str):
            out[key] = _torch_class(out[key], f"{where}.{key}")
    return out


def normalize_kwargs(hyper: Mapping[str, Any], where: str) -> dict[str, Any] | None:
    """VecNormalize keyword arguments of ``normalize`` (None: no normalisation).

    ``normalize`` is true/false, a mapping, or a ``"dict(...)"`` string, as in rl_zoo3; like
    rl_zoo3, VecNormalize discounts with the algorithm's ``gamma`` unless it sets its own.
    """
    w = f"{where}.normalize"
    value = hyper.get("normalize", False)
    if isinstance(value, str):
        value = parse_expression(value, w)
    require(
        isinstance(value, (bool, Mapping)), w, f"expected true/false or a mapping, got {value!r}"
    )
    if value is False:
        return None
    kw: dict[str, Any] = {} if value is True else dict(value)
    unknown = sorted(set(kw) - _NORMALIZE_KEYS)
    if unknown:
        raise ConfigError(
            f"{w}: unknown VecNormalize option {unknown[0]!r}; known: {sorted(_NORMALIZE_KEYS)}"
        )
    if "gamma" in hyper and "gamma" not in kw:
        kw["gamma"] = as_float(hyper["gamma"], f"{where}.gamma")
    return kw


def action_noise(hyper: Mapping[str, Any], where: str, n_envs: int) -> ActionNoise | None:
    """rl_zoo3's ``noise_type`` (normal, ornstein-uhlenbeck) with ``noise_std``, or None."""
    kind = hyper.get("noise_type")
    if kind is None:
        return None
    require(
        kind in _NOISE_TYPES, f"{where}.noise_type", f"{kind!r} is not one of {list(_NOISE_TYPES)}"
    )
    std = as_float(hyper.get("noise_std", 0.1), f"{where}.noise_std")
    mean, sigma = np.zeros(3), std * np.ones(3)
    noise: ActionNoise = (
        NormalActionNoise(mean, sigma)
        if kind == "normal"
        else OrnsteinUhlenbeckActionNoise(mean, sigma)
    )
    return VectorizedActionNoise(noise, n_envs) if n_envs > 1 else noise


def _coerce(key: str, value: Any, default: Any, where: str) -> Any:
    """Check one algorithm hyperparameter against the type of its SB3 default."""
    w = f"{where}.{key}"
    if key in _SCHEDULE_KEYS and isinstance(value, str):
        m = re.fullmatch(r"lin_([-+0-9.eE]+)", value)
        require(m is not None, w, f"expected a number or 'lin_<number>', got {value!r}")
        start = as_float(float(m.group(1)), w)  # type: ignore[union-attr]
        return LinearSchedule(start=start, end=0.0, end_fraction=1.0)
    if key == "train_freq" and isinstance(value, (list, tuple)):
        require(
            len(value) == 2 and value[1] in ("step", "episode"),
            w,
            f"expected N or [N, 'step'|'episode'], got {value!r}",
        )
        return (as_int(value[0], w, 1), value[1])
    if isinstance(default, bool):
        require(isinstance(value, bool), w, f"expected true/false, got {value!r}")
        return value
    if isinstance(default, int):
        return as_int(value, w)
    if isinstance(default, float):
        return as_float(value, w)
    if isinstance(default, str):
        # e.g. SAC's ent_coef: "auto", "auto_0.1" or a number
        require(
            isinstance(value, (str, int, float)) and not isinstance(value, bool),
            w,
            f"expected a string or a number, got {value!r}",
        )
    return value


def algo_kwargs(algo: str, hyper: Mapping[str, Any], where: str, n_envs: int) -> dict[str, Any]:
    """rl_zoo3-style hyperparameters -> keyword arguments of the SB3 algorithm ``algo``.

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
    hyper : mapping
        The hyperparameters as written in the config.
    where : str
        Prefix of error messages (file and section).
    n_envs : int
        Parallel envs (action noise is vectorised over them).

    Returns
    -------
    dict
        ``policy`` included; ``env``, ``seed`` and the other ``_RESERVED`` keys excluded.
    """
    cls = ALGOS[algo]
    params = {
        n: p
        for n, p in inspect.signature(cls.__init__).parameters.items()
        if n != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }
    policy = hyper.get("policy", "MlpPolicy")
    require(
        isinstance(policy, str),
        f"{where}.policy",
        f"expected a name like 'MlpPolicy', got {policy!r}",
    )
    kwargs: dict[str, Any] = {"policy": policy}
    for key, value in hyper.items():
        if key in _ZOO_KEYS:
            continue
        require(
            key not in _ZOO_UNSUPPORTED,
            f"{where}.{key}",
            f"rl_zoo3's {key!r} is not supported by safeshield train "
            "(the env comes from the env: and shield: sections)",
        )
        require(
            key not in _RESERVED,
            f"{where}.{key}",
            "set by safeshield train, remove it from the config",
        )
        if key not in params:
            zoo = _ZOO_KEYS if algo in OFF_POLICY else _ZOO_KEYS - _NOISE_KEYS
            known = sorted((set(params) - _RESERVED - {"policy"}) | zoo)
            raise ConfigError(
                f"{where}: unknown hyperparameter {key!r} for {cls.__name__}; known: {known}"
            )
        kwargs[key] = _coerce(key, value, params[key].default, where)
    if "policy_kwargs" in hyper:
        kwargs["policy_kwargs"] = _policy_kwargs(hyper["policy_kwargs"], f"{where}.policy_kwargs")
    noise = action_noise(hyper, where, n_envs)
    if noise is not None:
        require(
            algo in OFF_POLICY,
            f"{where}.noise_type",
            f"action noise is for sac/td3, not {algo}",
        )
        kwargs["action_noise"] = noise
    return kwargs
