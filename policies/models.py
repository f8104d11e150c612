"""Per-letter HSMM policy configs and fitted models, cached on disk.

``configs/policy/hsmm_{S,M,C}.yaml`` hold :class:`HSMMPolicyConfig`; :func:`get_model` fits the
HSMM on first use from the letter's demonstrations and caches it under
``$SAFESHIELD_CACHE_DIR`` (default ``~/.cache/safeshield/models``) or a given folder. The cache
file name carries a hash of everything the fit depends on (policy config, task config, generator
and model-format versions, and the data file's content for pbdlib data), so a changed config
never returns a stale model. Files are written atomically (temporary file, then rename).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from policies.hsmm import FIT_VERSION, HSMM, MODEL_FORMAT
from policies.mpc import TrackingMPC
from safeshield_env.config import config_path, from_mapping, load_yaml, require
from safeshield_env.errors import SafeShieldError
from safeshield_env.task.letters import (
    GENERATOR_VERSION,
    LETTERS,
    PBDLIB_FILE,
    Demos,
    LetterTaskConfig,
    generate_demos,
    load_pbdlib_letters,
)

#: Environment variable naming the model cache folder.
CACHE_ENV = "SAFESHIELD_CACHE_DIR"


@dataclass(frozen=True)
class HSMMPolicyConfig:
    """HSMM learning and MPC parameters of one letter (``configs/policy/hsmm_<L>.yaml``).

    Attributes
    ----------
    letter : {"S", "M", "C"}
    n_states : int
        Number of HSMM states K (set per letter, empirically as in the paper).
    n_restarts, max_iter, tol, reg, duration_reg, seed
        :class:`policies.hsmm.HSMM` learning parameters (``seed``: k-means restarts).
    observe, gate
        :class:`policies.hsmm.HSMM` online-update options (observation model, outlier gate).
    demo_source : {"generated", "pbdlib"}
        Demonstrations from :func:`generate_demos` (paper counts) or pbdlib's handwriting file.
    demo_seed : int
        Seed of the generated demonstrations.
    horizon : int
        MPC horizon N_p (steps).
    R : float
        Input cost ``R * I``.
    c_x_fraction : float or None
        When set, ``c_x`` is derived from the plan (:func:`policies.replanning.via_weight`) so
        that a via-point moves the plan by this fraction of the way asked; None keeps ``c_x``.
    c_x, c_xdot : float
        Via-point position / velocity weights.
    via_steps : tuple of int
        Horizon steps at which via-points may be placed (paper: 10 and 20).
    """

    letter: str
    n_states: int
    n_restarts: int = 8
    max_iter: int = 100
    tol: float = 1e-6
    reg: float = 1e-2
    duration_reg: float = 0.1
    seed: int = 0
    observe: Literal["position", "state"] = "position"
    gate: float | None = 8.0
    demo_source: Literal["generated", "pbdlib"] = "generated"
    demo_seed: int = 0
    horizon: int = 50
    R: float = 1e-8
    c_x: float = 2e-3
    c_xdot: float = 0.0
    c_x_fraction: float | None = 0.9
    via_steps: tuple[int, ...] = (10, 20)

    def __post_init__(self) -> None:
        require(self.letter in LETTERS, "letter", f"{self.letter!r} is not one of {list(LETTERS)}")
        require(self.n_states >= 2, "n_states", f"must be >= 2, got {self.n_states}")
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
        """Keyword arguments of :class:`policies.hsmm.HSMM`."""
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


def load_policy_config(name: str, **overrides: Any) -> HSMMPolicyConfig:
    """Load ``configs/policy/hsmm_<L>.yaml`` for a letter ``L``, or a named / path config.

    Keyword arguments override YAML values (validated the same way).
    """
    key = f"hsmm_{name.upper()}" if name.upper() in LETTERS else name
    path = config_path("policy", key)
    data = load_yaml(path)
    data.update(overrides)
    return from_mapping(HSMMPolicyConfig, data, "policy")


def default_cache_dir() -> Path:
    """``$SAFESHIELD_CACHE_DIR`` or ``~/.cache/safeshield/models``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "safeshield" / "models"


def load_demos(config: HSMMPolicyConfig, task: LetterTaskConfig | None = None) -> Demos:
    """The demonstrations a policy config learns from."""
    task = task if task is not None else LetterTaskConfig()
    if config.demo_source == "pbdlib":
        return load_pbdlib_letters(config.letter, config=task)
    return generate_demos(config.letter, task, seed=config.demo_seed)


def model_key(config: HSMMPolicyConfig, task: LetterTaskConfig | None = None) -> str:
    """Hash of everything the fitted model depends on (hex, 16 characters)."""
    task = task if task is not None else LetterTaskConfig()
    fit_fields = {
        "letter": config.letter,
        "n_states": config.n_states,
        "demo_source": config.demo_source,
        "demo_seed": config.demo_seed,
        **config.hsmm_kwargs(),
    }
    payload: dict[str, Any] = {
        "fit": fit_fields,
        "task": dataclasses.asdict(task),
        "generator_version": GENERATOR_VERSION,
        "fit_version": FIT_VERSION,
        "model_format": MODEL_FORMAT,
    }
    if config.demo_source == "pbdlib":
        try:
            payload["data_sha256"] = hashlib.sha256(PBDLIB_FILE.read_bytes()).hexdigest()
        except OSError:
            payload["data_sha256"] = None  # load_demos will raise naming the file
    blob = json.dumps(payload, sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def get_model(
    letter: str,
    config: HSMMPolicyConfig | None = None,
    task: LetterTaskConfig | None = None,
    cache_dir: str | Path | None = None,
    refit: bool = False,
) -> HSMM:
    """The fitted HSMM of ``letter``: loaded from the cache, or fitted and cached.

    Parameters
    ----------
    letter : {"S", "M", "C"}
    config : HSMMPolicyConfig, optional
        Default ``load_policy_config(letter)``.
    task : LetterTaskConfig, optional
        Plane and demonstration generator parameters; default ``LetterTaskConfig()``.
    cache_dir : path, optional
        Default :func:`default_cache_dir`.
    refit : bool
        Fit again even if a cached model exists (and overwrite it).
    """
    letter = letter.upper() if isinstance(letter, str) else letter
    config = config if config is not None else load_policy_config(str(letter))
    if config.letter != letter:
        raise SafeShieldError(f"get_model: config is for letter {config.letter!r}, not {letter!r}")
    cache = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache / f"hsmm_{letter}_{model_key(config, task)}.npz"
    if path.is_file() and not refit:
        try:
            return HSMM.load(path)
        except SafeShieldError:
            pass  # unreadable (e.g. interrupted by an older writer): fit again, overwrite
    model = HSMM(config.n_states, **config.hsmm_kwargs()).fit(load_demos(config, task))
    model.save(path)
    return model


def make_mpc(model: HSMM, config: HSMMPolicyConfig, dt: float | None = None) -> TrackingMPC:
    """The tracking MPC of a fitted model with the config's R, c_x, c_xdot."""
    kwargs: dict[str, Any] = {"R": config.R, "c_x": config.c_x, "c_xdot": config.c_xdot}
    if dt is not None:
        kwargs["dt"] = dt
    return TrackingMPC.from_hsmm(model, **kwargs)
