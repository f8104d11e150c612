"""Shared fixtures: the location of ../shared/data (tests using it skip when it is absent), and
a fresh numba cache per test session.

Numba invalidates its on-disk cache per source file: a function compiled with another file's
function inlined (``shield/verifier_kernels.py`` and ``robot/reach/stop.py`` calling
``robot/reach/swept.py``) keeps running the old inlined code after that other file is edited. Tests
therefore compile into a temporary ``NUMBA_CACHE_DIR`` set here, before anything imports numba.
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

_SESSION_CACHE = os.environ.get("SAFESHIELD_TEST_NUMBA_CACHE")
if _SESSION_CACHE is None or _SESSION_CACHE != os.environ.get("NUMBA_CACHE_DIR"):
    # first import in this session (a re-import under another module name keeps the cache;
    # neither variable set is the first import too, not a match)
    if "numba" in sys.modules:  # too late to move the cache: say so rather than test stale code
        raise RuntimeError("tests/conftest.py must set NUMBA_CACHE_DIR before numba is imported")
    _NUMBA_CACHE = tempfile.mkdtemp(prefix="safeshield-numba-")
    os.environ["NUMBA_CACHE_DIR"] = os.environ["SAFESHIELD_TEST_NUMBA_CACHE"] = _NUMBA_CACHE
    atexit.register(shutil.rmtree, _NUMBA_CACHE, ignore_errors=True)

#: ``<repo>/../shared/data``: CI clones the repo elsewhere with shared/ beside it;
#: ``$SAFESHIELD_SHARED_DATA`` points elsewhere (e.g. from a git worktree).
SHARED_DATA = Path(
    os.environ.get("SAFESHIELD_SHARED_DATA")
    or Path(__file__).resolve().parents[2] / "shared" / "data"
)


@pytest.fixture
def shared_data() -> Path:
    """The shared data folder, or skip the test."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    return SHARED_DATA


def write_static_arm(path: Path, shoulder, elbow, wrist, duration: float = 20.0) -> Path:
    """An ``.npz`` human whose tracked arm stands still at the given world points."""
    t = np.linspace(0.0, duration, 11)
    ones = np.ones((t.size, 1))
    np.savez(
        path,
        t=t,
        shoulder=ones * np.asarray(shoulder),
        elbow=ones * np.asarray(elbow),
        wrist=ones * np.asarray(wrist),
    )
    return path


def write_letters_file(path: Path, n_demos: int = 3, n: int = 120, dt: float = 0.01) -> Path:
    """A tiny 2-D handwriting file in pbdlib's format with two letters: ``A`` (up and down, an
    inverted V) and ``G`` (an arc), ``n_demos`` demonstrations each, at rest at both ends."""
    rng = np.random.default_rng(0)
    tau = np.arange(n) * dt / ((n - 1) * dt)
    s = 0.5 - 0.5 * np.cos(np.pi * tau)  # rest at both ends
    arrays = {}
    for name in ("A", "G"):
        demos = []
        for _ in range(n_demos):
            a = 1.0 + 0.05 * rng.standard_normal()
            if name == "A":
                x = np.stack([2.0 * s - 1.0, 2.0 * (1.0 - np.abs(2.0 * s - 1.0))], axis=1) * a
            else:
                th = np.radians(40.0 + 260.0 * s)
                x = np.stack([np.cos(th), np.sin(th)], axis=1) * a
            demos.append(x)
        x = np.stack(demos)
        arrays[f"{name}_x"] = x
        arrays[f"{name}_dx"] = np.gradient(x, dt, axis=1)
    np.savez(path, dt=np.array(dt), **arrays)
    return path
