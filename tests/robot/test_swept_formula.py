"""The compiled swept-volume enclosure is the proven one: ``robot/reach/swept.py``'s formula (its
module docstring), recomputed here in plain numpy from the kinematics and the capsules' motion
bounds, term by term. The dense-time check (``tests/robot/test_swept_dense_time.py``) shows
the enclosure holds; this one pins it to the construction the proof is about, so a weakened term
(a halved bulge ``K``, which the loose bound might survive on the sampled steps) is seen."""

from __future__ import annotations

import numpy as np
import pytest

from safeshield_env.robot import RobotModel
from safeshield_env.robot.model import ROBOT_SPECS


def reference(model: RobotModel, q_a: np.ndarray, q_b: np.ndarray):
    """Ends (m, 2, 3) and radii (m,) of the enclosures, from the module docstring."""
    c = model.capsule_arrays
    fa, fb = model.kinematics.frames(q_a), model.kinematics.frames(q_b)
    d = np.abs(q_b - q_a)
    pre = np.concatenate([[0.0], np.cumsum(d)[:-1]])  # S_i
    ends, radii = [], []
    for j in range(len(c.radius)):
        f = c.frame[j]

        def world(fr, p, f=f):
            return fr[f, :, :3] @ p + fr[f, :, 3]

        a0, a1, b0, b1 = world(fa, c.a[j]), world(fb, c.a[j]), world(fa, c.b[j]), world(fb, c.b[j])
        big_d = float(np.sum(d * c.rho[j]))
        tail = big_d - np.concatenate([[0.0], np.cumsum(d * c.rho[j])[:-1]])  # T_i
        big_m = float(np.sum(d * (2.0 * pre * c.lever[j] + tail)))
        k = min(2.0 * big_d, big_m / 2.0)
        ma, mb = 0.5 * (a0 + a1), 0.5 * (b0 + b1)
        da, db = a1 - a0, b1 - b0
        length = np.linalg.norm(mb - ma)
        if length > 1e-12:
            u = (mb - ma) / length
            e = 0.5 * max(abs(da @ u), abs(db @ u))
            w = max(np.linalg.norm(da - (da @ u) * u), np.linalg.norm(db - (db @ u) * u))
        else:
            u, e, w = np.zeros(3), 0.0, max(np.linalg.norm(da), np.linalg.norm(db))
        g = k / 4 + w * w / (4 * k) if 0 < k and w <= k else w / 2
        ends.append([ma - e * u, mb + e * u])
        radii.append(c.radius[j] + g)
    return np.array(ends), np.array(radii)


@pytest.mark.parametrize("name", sorted(ROBOT_SPECS))
@pytest.mark.parametrize("scale", [0.0, 0.02, 0.3, 1.0])
def test_compiled_enclosure_is_the_documented_formula(name, scale):
    model = RobotModel.load(name)
    rng = np.random.default_rng(int(scale * 1000) + len(name))
    for _ in range(10):
        q_a = rng.uniform(model.chain.lower, model.chain.upper)
        q_b = np.clip(q_a + rng.uniform(-scale, scale, model.dof), model.chain.lower,
                      model.chain.upper)  # fmt: skip
        ends, radii = reference(model, q_a, q_b)
        got = model.swept(q_a, q_b)
        np.testing.assert_allclose(got.radius, radii, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.a, ends[:, 0], atol=1e-12)
        np.testing.assert_allclose(got.b, ends[:, 1], atol=1e-12)
