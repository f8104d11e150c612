"""Shared fixtures: the location of ../shared/data (tests using it skip when it is absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

#: ``<repo>/../shared/data``: CI clones the repo elsewhere with shared/ beside it.
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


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
