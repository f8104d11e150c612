"""Motion playback: the compiled spline evaluation (:func:`safeshield_env.human.motion.
_spline_values`) is scipy's ``CubicSpline`` bit for bit, clamped and looped, one time and many."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from safeshield_env.human.loaders import load_motion


@pytest.fixture(scope="module", params=["embedded:cmu_62_07", "deepmimic:walk"])
def motion(request):
    return load_motion(request.param)


def _scipy(m, times: np.ndarray) -> np.ndarray:
    """What playback was before it was compiled: CubicSpline at the clamped or looped times."""
    t0, t1 = float(m.t[0]), float(m.t[-1])
    tt = t0 + (times - t0) % m.period if m.loop else np.clip(times, t0, t1)
    return m._spline()(tt)


@pytest.mark.parametrize("loop", [False, True])
def test_playback_is_scipy_at_the_edges(motion, loop):
    m = dataclasses.replace(motion, loop=loop)
    t0, t1 = float(m.t[0]), float(m.t[-1])
    edges = np.concatenate(
        [m.t, m.t + m.period, [t0, t1, np.nextafter(t1, np.inf), np.nextafter(t0, -np.inf)],
         [t1 + 0.5, t0 + m.period, t0 - 3 * m.period, t1 + 7 * m.period]]
    )  # fmt: skip
    np.testing.assert_array_equal(m.positions_many(edges), _scipy(m, edges))
    for t in edges[::7]:
        np.testing.assert_array_equal(m.positions(float(t)), _scipy(m, np.array([t]))[0])


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    times=st.lists(st.floats(-50.0, 400.0, allow_nan=False), min_size=1, max_size=8),
    loop=st.booleans(),
)
def test_playback_is_scipy_anywhere(motion, times, loop):
    m = dataclasses.replace(motion, loop=loop)
    tt = np.asarray(times)
    np.testing.assert_array_equal(m.positions_many(tt), _scipy(m, tt))
