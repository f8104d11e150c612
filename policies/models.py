"""HSMM policy configs, the number of states K, and fitted models cached on disk.

``configs/policy/hsmm_<L>.yaml`` hold the ``HSMMPolicyConfig`` of the letters S, M, C;
every other letter (from a demonstration file) gets ``configs/policy/hsmm_default.yaml``, whose
``n_states: auto`` chooses K from the demonstrations (``default_n_states``). ``get_model``
fits the HSMM on first use on the demonstrations it is given (the env's own,
``env.unwrapped.demos``: generated or from a file) and caches it under
``$SAFESHIELD_CACHE_DIR`` (default ``~/.cache/safeshield/models``) or a given folder. The cache
file name carries a hash of everything the fit depends on (the demonstrations' content, the
fit settings, K, the fit and model-format versions), so changed data or settings never return a
stale model. Files are written atomically (temporary file, then rename).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from policies.hsmm import FIT_VERSION, HSMM, MODEL_FORMAT
from policies.mpc import TrackingMPC
from safeshield_env.config import config_names, config_path, from_mapping, load_yaml, require
from safeshield_env.errors import SafeShieldError
from safeshield_env.task.letters import LETTER_NAME, Demos, reference

#: Environment variable naming the model cache folder.
CACHE_ENV = "SAFESHIELD_CACHE_DIR"


@dataclass(frozen=True)
class HSMMPolicyConfig:
    """HSMM learning and MPC parameters of one letter (``configs/policy/hsmm_<L>.yaml``).

    Attributes
    ----------
    letter : str
        The letter's name (letters and digits: ``S``, ``A``, ``G2``...).
    n_states : int or "auto"
        Number of HSMM states K: set per letter (S, M, C empirically, as in the paper), or
        ``"auto"``: ``default_n_states`` of the demonstrations at fit time.
    n_restarts, max_iter, tol, reg, duration_reg, seed
        [`policies.hsmm.HSMM`][] learning parameters (``seed``: k-means restarts).
    observe, gate
        [`policies.hsmm.HSMM`][] online-update options (observation model, outlier gate).
    horizon : int
        MPC horizon N_p (steps).
    R : float
        Input cost ``R * I``.
    c_x_fraction : float or None
        When set, ``c_x`` is derived from the plan ([`policies.replanning.via_weight`][]) so
        that a via-point moves the plan by this fraction of the way asked; None keeps ``c_x``.
    c_x, c_xdot : float
        Via-point position / velocity weights.
    via_steps : tuple of int
        Horizon steps at which via-points may be placed (paper: 10 and 20).
    """

    letter: str
    n_states: int | Literal["auto"] = "auto"
    n_restarts: int = 8
    max_iter: int = 100
    tol: float = 1e-6
    reg: float = 1e-2
    duration_reg: float = 0.1
    seed: int = 0
    observe: Literal["position", "state"] = "position"
    gate: float | None = 8.0
    horizon: int = 50
    R: float = 1e-8
    c_x: float = 2e-3
    c_xdot: float = 0.0
    c_x_fraction: float | None = 0.9
    via_steps: tuple[int, ...] = (10, 20)

    def __post_init__(self) -> None:
        require(
            isinstance(self.letter, str) and LETTER_NAME.fullmatch(self.letter) is not None,
            "letter",
            f"must be a name of letters and digits, got {self.letter!r}",
        )
        require(
            self.n_states == "auto" or (isinstance(self.n_states, int) and self.n_states >= 2),
            "n_states",
            f"must be an integer >= 2 or 'auto', got {self.n_states!r}",
        )
        require(self.n_restarts >= 1, "n_restarts", f"must be >= 1, got {self.n_restarts}")
        require(self.max_iter >= 1, "max_iter", f"must be >= 1, got {self.max_iter}")
        require(self.tol >= 0, "tol", f"must be >= 0, got {self.tol}")
        require(self.reg >= 0, "reg", f"must be >= 0, got {self.reg}")
        require(self.duration_reg >= 0, "duration_reg", f"must be >= 0, got {self.duration_reg}")
        require(self.gate is None or self.gate > 0, "gate", f"must be > 0 or null, got {self.gate}")
        require(self.horizon >= 1, "horizon", f"must be >= 1, got {self.horizon}")
        require(self.R > 0, "R", f"must be > 0, got {self.R}")
        require(self.c_x >= 0, "c_x", f"must be >= 0, got {self.c_x}")
        require(self.c_xdot >= 0, "c_xdot", f"must be >= 0, got {self.c_xdot}")
        require(
            self.c_x_fraction is None or 0 < self.c_x_fraction < 1,
            "c_x_fraction",
            f"must be in (0, 1) or null, got {self.c_x_fraction}",
        )
        require(
            all(1 <= s <= self.horizon for s in self.via_steps),
            "via_steps",
            f"must lie in 1..horizon={self.horizon}, got {list(self.via_steps)}",
        )

    def hsmm_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of [`policies.hsmm.HSMM`][]."""
        return {
            "n_restarts": self.n_restarts,
            "max_iter": self.max_iter,
            "tol": self.tol,
            "reg": self.reg,
            "duration_reg": self.duration_reg,
            "seed": self.seed,
            "observe": self.observe,
            "gate": self.gate,
        }


#: The policy config of letters without a ``configs/policy/hsmm_<L>.yaml`` of their own.
DEFAULT_POLICY = "hsmm_default"


def load_policy_config(name: str, **overrides: Any) -> HSMMPolicyConfig:
    """The policy config of a letter, or a named / path config.

    A letter's name ``L`` (letters and digits) loads ``configs/policy/hsmm_<L>.yaml`` (tried as
    given, then upper-cased) when it is shipped, else ``DEFAULT_POLICY`` for letter ``L``
    (K chosen from the demonstrations). Anything else is a config name under
    ``configs/policy`` or a YAML path. Keyword arguments override YAML values (validated the
    same way).
    """
    data: dict[str, Any]
    if isinstance(name, str) and LETTER_NAME.fullmatch(name):
        shipped = config_names("policy")
        key = next((f"hsmm_{n}" for n in (name, name.upper()) if f"hsmm_{n}" in shipped), None)
        data = load_yaml(config_path("policy", key or DEFAULT_POLICY))
        data.setdefault("letter", name)
    else:
        data = load_yaml(config_path("policy", name))
    data.update(overrides)
    return from_mapping(HSMMPolicyConfig, data, "policy")


#: Path length (m) of the tracking reference per HSMM state in ``default_n_states``.
PATH_PER_STATE = 0.08
#: Range of K that ``default_n_states`` keeps to.
N_STATES_RANGE = (4, 16)


def default_n_states(
    demos: Demos,
    per_state: float = PATH_PER_STATE,
    bounds: tuple[int, int] = N_STATES_RANGE,
) -> int:
    """The number of HSMM states K for demonstrations without a configured K.

    ``K = clip(round(L / per_state), *bounds)``: one state per 8 cm of the path of the
    tracking reference (the time-aligned mean of the full demonstrations), i.e. at the default
    drawing speed 0.25 m/s one state per 0.32 s (19 control steps).

    Why (measured by ``benchmarks/hsmm_k_rule.py``, K in 4..16, closed loop HSMM + MPC without
    a human, max distance to the reference): above a minimum (about 8 states for the generated
    S and M, 4-6 for C and for pbdlib's handwriting) the error is flat within a few mm and not
    monotone in K, while below it the generated M loses 21-23 mm and 45-61 % in duration. Plain
    BIC does not choose (it keeps falling to K = 12-16, where the generated S and M lose their
    timing: consecutive samples are not independent). The rule gives the shipped configs' K
    for S (8) and M (12) and 7 for C (config 6; 5.0 vs 4.8 mm), and on pbdlib's S, M, C
    9 / 12 / 9 with 4.1 / 4.9 / 7.9 mm (best K of the grid: 3.9 / 4.4 / 4.0 mm). It needs no
    fitting and is deterministic. Caveat: it scales with the letter's size, which suits the
    path's detail but not the duration model.
    """
    ref, _ = reference(demos)
    length = float(np.linalg.norm(np.diff(ref[:, :3], axis=0), axis=1).sum())
    lo, hi = bounds
    return int(np.clip(round(length / per_state), lo, hi))


def n_states_for(config: HSMMPolicyConfig, demos: Demos) -> int:
    """K of ``config``, or ``default_n_states`` of ``demos`` when it is ``"auto"``."""
    return default_n_states(demos) if config.n_states == "auto" else int(config.n_states)


def default_cache_dir() -> Path:
    """``$SAFESHIELD_CACHE_DIR`` or ``~/.cache/safeshield/models``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "safeshield" / "models"


def demos_digest(demos: Demos) -> str:
    """SHA-256 (hex) of the demonstrations' content: every array's values and shape, which
    ones are full, and the sample period."""
    h = hashlib.sha256()
    h.update(json.dumps({"dt": demos.dt, "full": list(demos.is_full)}).encode())
    for d in demos:
        a = np.ascontiguousarray(d, dtype=np.float64)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def model_key(config: HSMMPolicyConfig, demos: Demos) -> str:
    """Hash of everything the fitted model depends on (hex, 16 characters)."""
    payload: dict[str, Any] = {
        "fit": {"n_states": n_states_for(config, demos), **config.hsmm_kwargs()},
        "demos": demos_digest(demos),
        "fit_version": FIT_VERSION,
        "model_format": MODEL_FORMAT,
    }
    blob = json.dumps(payload, sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def get_model(
    demos: Demos,
    config: HSMMPolicyConfig | None = None,
    cache_dir: str | Path | None = None,
    refit: bool = False,
) -> HSMM:
    """The HSMM fitted on ``demos``: loaded from the cache, or fitted and cached.

    Parameters
    ----------
    demos : Demos
        The demonstrations (e.g. ``env.unwrapped.demos``); their letter names the model.
    config : HSMMPolicyConfig, optional
        Default ``load_policy_config(demos.letter)``; its letter must be the demonstrations'.
    cache_dir : path, optional
        Default ``default_cache_dir``.
    refit : bool
        Fit again even if a cached model exists (and overwrite it).
    """
    letter = demos.letter
    config = config if config is not None else load_policy_config(letter)
    if config.letter != letter:
        raise SafeShieldError(
            f"get_model: config is for letter {config.letter!r}, demonstrations are of {letter!r}"
        )
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"hsmm_{letter}_{model_key(config, demos)}.npz"
    if path.is_file() and not refit:
        try:
            return HSMM.load(path)
        except SafeShieldError:
            pass  # unreadable (e.g. interrupted by an older writer): fit again, overwrite
    model = HSMM(n_states_for(config, demos), **config.hsmm_kwargs()).fit(demos)
    model.save(path)
    return model


def make_mpc(model: HSMM, config: HSMMPolicyConfig, dt: float | None = None) -> TrackingMPC:
    """The tracking MPC of a fitted model with the config's R, c_x, c_xdot."""
    kwargs: dict[str, Any] = {"R": config.R, "c_x": config.c_x, "c_xdot": config.c_xdot}
    if dt is not None:
        kwargs["dt"] = dt
    return TrackingMPC.from_hsmm(model, **kwargs)
