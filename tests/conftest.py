"""Shared fixtures: the location of ../shared/data (tests using it skip when it is absent), and
a numba cache of the sources as they are.

Numba invalidates its on-disk cache per source file: a function compiled with another file's
function inlined (``shield/verifier_kernels.py`` and ``robot/reach/stop.py`` calling
``robot/reach/swept.py``) keeps running the old inlined code after that other file is edited. Tests
therefore compile into a ``NUMBA_CACHE_DIR`` set here, before anything imports numba, named by a
digest of every source file of both packages (and the Python and numba versions): an edit
anywhere is a new, empty cache, and a session on unchanged sources reuses the last one's
compiled kernels (compiling them is about half of ``make test-fast``'s time). A session whose
sources changed while it ran drops its cache at exit; caches unused for a day are removed.
``SAFESHIELD_TEST_FRESH_NUMBA=1`` compiles into a fresh temporary cache instead.
"""

from __future__ import annotations

import atexit
import hashlib
import importlib.metadata
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

#: The checkout's root (tests import it rather than counting ``Path(__file__).parents``).
REPO = Path(__file__).resolve().parents[1]
_CACHE_ROOT = Path(tempfile.gettempdir()) / "safeshield-test-numba"
_CACHE_MAX_IDLE_S = 24 * 3600


def _source_digest() -> str:
    """A digest of what compiled code depends on: every ``.py`` file of both packages (path and
    bytes), the Python version and numba's."""
    h = hashlib.sha256(sys.version.encode())
    try:
        h.update(importlib.metadata.version("numba").encode())
    except importlib.metadata.PackageNotFoundError:
        pass
    for package in ("safeshield_env", "policies"):
        for path in sorted((REPO / package).rglob("*.py")):
            h.update(str(path.relative_to(REPO)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:20]


def _numba_cache_dir() -> str:
    if os.environ.get("SAFESHIELD_TEST_FRESH_NUMBA") == "1":
        fresh = tempfile.mkdtemp(prefix="safeshield-numba-")
        atexit.register(shutil.rmtree, fresh, ignore_errors=True)
        return fresh
    digest = _source_digest()
    cache = _CACHE_ROOT / digest
    cache.mkdir(parents=True, exist_ok=True)
    os.utime(cache)  # in use: not idle
    for other in _CACHE_ROOT.iterdir():
        if other != cache and time.time() - other.stat().st_mtime > _CACHE_MAX_IDLE_S:
            shutil.rmtree(other, ignore_errors=True)

    def drop_if_sources_changed() -> None:
        # kernels compiled after an edit during this session would be filed under the old digest
        if _source_digest() != digest:
            shutil.rmtree(cache, ignore_errors=True)

    atexit.register(drop_if_sources_changed)
    return str(cache)


_SESSION_CACHE = os.environ.get("SAFESHIELD_TEST_NUMBA_CACHE")
if _SESSION_CACHE is None or _SESSION_CACHE != os.environ.get("NUMBA_CACHE_DIR"):
    # first import in this session (a re-import under another module name keeps the cache;
    # neither variable set is the first import too, not a match)
    if "numba" in sys.modules:  # too late to move the cache: say so rather than test stale code
        raise RuntimeError("tests/conftest.py must set NUMBA_CACHE_DIR before numba is imported")
    _NUMBA_CACHE = _numba_cache_dir()
    os.environ["NUMBA_CACHE_DIR"] = os.environ["SAFESHIELD_TEST_NUMBA_CACHE"] = _NUMBA_CACHE

#: ``<repo>/../shared/data``: CI clones the repo elsewhere with shared/ beside it;
#: ``$SAFESHIELD_SHARED_DATA`` points elsewhere (e.g. from a git worktree).
SHARED_DATA = Path(os.environ.get("SAFESHIELD_SHARED_DATA") or REPO.parent / "shared" / "data")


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
