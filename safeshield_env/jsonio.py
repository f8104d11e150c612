"""Strict JSON for every result file: non-finite floats (NaN, inf) are written as ``null``.

Python's ``json`` writes ``NaN`` by default, which strict parsers (JavaScript's ``JSON.parse``,
``jq``, most other languages) reject; a missing figure is ``null`` instead, and
``allow_nan=False`` makes any non-finite float that slipped through an error at write time.
Read a ``null`` back as a float with ``np.asarray(values, dtype=float)`` (it becomes NaN).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from safeshield_env.atomic import atomic_open


def strict(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None and numpy scalars/arrays as Python
    values (recursively through mappings, lists and tuples)."""
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, Mapping):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict(v) for v in obj]
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of [`strict`][safeshield_env.jsonio.strict] ``(obj)`` with
    ``allow_nan=False``."""
    return json.dumps(strict(obj), allow_nan=False, **kwargs)


def dump(obj: Any, f: IO[str], **kwargs: Any) -> None:
    """``json.dump`` of [`strict`][safeshield_env.jsonio.strict] ``(obj)`` into an open text file,
    ``allow_nan=False``."""
    json.dump(strict(obj), f, allow_nan=False, **kwargs)


def write_json(path: str | Path, obj: Any, **kwargs: Any) -> None:
    """Write ``obj`` as strict JSON to ``path`` atomically (``atomic_open``)."""
    with atomic_open(path) as f:
        dump(obj, f, **kwargs)
