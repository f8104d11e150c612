"""Saving and loading fitted HSMMs: ``.npz`` (arrays + JSON metadata) or ``.json``, no pickle.

The format (``MODEL_FORMAT``) names the parameters without the estimator's trailing
underscore (``means``, ``covariances``, ...), as the files written before the estimator / filter
split did: those load unchanged.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from safeshield_env.atomic import atomic_open
from safeshield_env.errors import SafeShieldError

if TYPE_CHECKING:
    from policies.hsmm.model import HSMM

#: Format version of saved models.
MODEL_FORMAT: int = 1

#: Parameter arrays: the saved name; the estimator's attribute is ``<name>_``.
ARRAYS = (
    "means",
    "covariances",
    "priors",
    "transitions",
    "hmm_transitions",
    "duration_means",
    "duration_stds",
)
#: Hyperparameters saved beside them (constructor keyword arguments).
HYPER = (
    "n_restarts",
    "max_iter",
    "tol",
    "reg",
    "duration_reg",
    "d_max_sigmas",
    "rest_speed",
    "observe",
    "gate",
    "min_loglik",
    "seed",
)


def to_dict(model: HSMM) -> dict[str, Any]:
    """Parameters and metadata of a fitted ``model`` as plain JSON-serialisable values."""
    model._require_fitted()
    out: dict[str, Any] = {
        "format": MODEL_FORMAT,
        "n_states": model.n_states,
        "final_state": model.final_state_,
    }
    out.update({h: getattr(model, h) for h in HYPER})
    out.update({a: getattr(model, a + "_").tolist() for a in ARRAYS})
    out["log_likelihood"] = model.log_likelihood_
    out["history"] = list(model.history_)
    out["restart_log_likelihoods"] = list(model.restart_log_likelihoods_)
    return out


def from_dict(cls: type[HSMM], data: dict[str, Any], where: str = "model") -> HSMM:
    """Inverse of ``to_dict``; errors name ``where`` and the missing / bad entry."""
    missing = [a for a in (*ARRAYS, "final_state", "format") if a not in data]
    if missing:
        raise SafeShieldError(f"{where}: entry {missing[0]!r} missing")
    if data["format"] != MODEL_FORMAT:
        raise SafeShieldError(f"{where}: model format {data['format']!r}, expected {MODEL_FORMAT}")
    hyper = {h: data[h] for h in HYPER if h in data}
    means = np.asarray(data["means"], float)
    model = cls(max(means.shape[0] if means.ndim == 2 else 1, 1), **hyper)
    model._set_params(
        *(np.asarray(data[a], float) for a in ARRAYS[:4]),
        np.asarray(data["duration_means"], float),
        np.asarray(data["duration_stds"], float),
        int(data["final_state"]),
        np.asarray(data["hmm_transitions"], float),
        where=where,
    )
    model.log_likelihood_ = float(data.get("log_likelihood", float("nan")))
    model.history_ = [float(v) for v in data.get("history", [])]
    model.restart_log_likelihoods_ = [float(v) for v in data.get("restart_log_likelihoods", [])]
    return model


def save(model: HSMM, path: str | Path) -> Path:
    """Write ``model`` to ``.npz`` (arrays + a JSON metadata string) or ``.json``.

    Written atomically (``safeshield_env.atomic.atomic_open``); no pickle either way.
    """
    path = Path(path)
    data = to_dict(model)
    with atomic_open(path, "wb") as f:
        if path.suffix == ".json":
            f.write(json.dumps(data).encode())
        else:
            arrays = {a: getattr(model, a + "_") for a in ARRAYS}
            meta = {kk: v for kk, v in data.items() if kk not in ARRAYS}
            np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
    return path


def load(cls: type[HSMM], path: str | Path) -> HSMM:
    """Read a model written by ``save`` (``.npz`` or ``.json``) as a ``cls``."""
    path = Path(path)
    if not path.is_file():
        raise SafeShieldError(f"model file {path} not found")
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise SafeShieldError(f"{path}: not a readable JSON model ({exc})") from None
        if not isinstance(data, dict):
            raise SafeShieldError(f"{path}: expected a JSON object")
        return from_dict(cls, data, str(path))
    try:
        with np.load(path, allow_pickle=False) as z:
            if "meta" not in z.files:
                raise SafeShieldError(f"{path}: array 'meta' missing")
            data = json.loads(str(z["meta"]))
            for a in ARRAYS:
                if a not in z.files:
                    raise SafeShieldError(f"{path}: array {a!r} missing")
                data[a] = z[a]
    except (OSError, ValueError) as exc:
        if isinstance(exc, SafeShieldError):
            raise
        raise SafeShieldError(f"{path}: not a readable model file ({exc})") from None
    return from_dict(cls, data, str(path))
