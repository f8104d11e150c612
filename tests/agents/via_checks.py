"""Shared checks of the compiled via-point searches against their numpy references."""

from __future__ import annotations

import numpy as np


def random_arm(rng: np.random.Generator, near: np.ndarray, spread: float):
    """Shoulder, elbow and wrist of a random arm whose wrist is about ``spread`` m from
    ``near`` (each segment a normal step of 0.2 m)."""
    wrist = near + rng.normal(0.0, spread, 3)
    elbow = wrist + rng.normal(0.0, 0.2, 3)
    return elbow + rng.normal(0.0, 0.2, 3), elbow, wrist


def assert_same_via_points(got: dict, want: dict, atol: float) -> int:
    """The same horizon steps with the same points (within ``atol``); returns how many."""
    assert got.keys() == want.keys()
    for h in want:
        np.testing.assert_allclose(got[h], want[h], rtol=0, atol=atol)
    return len(got)
