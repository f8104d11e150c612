"""Figures of the numpy robot model, both arms: the link capsules' fit, the controller's tracking
and posture over a long random run, and the size of the swept-volume enclosures.

- ``capsules``: per capsule radius (PyBullet's 1 mm margin included), segment length, capsule
  volume / convex-hull volume of its vertices, largest gap from its surface to the hull.
- ``tracking``: ``--steps`` control steps of random accelerations (uniform per axis up to
  ``a_max``) through the env's saturation (its workspace box, ``v_max``, ``a_max``, 1/60 s), the
  arm held on steps with ``u = 0`` and ``v = 0`` as the env does; EE error = |commanded EE - FK
  of the joints|; ``max_abs_q_minus_home`` per joint; ``posture_lag``: joint distance to the
  converged pose for the same EE point (``solve`` seeded with the current joints), every 100
  steps; ``joint_speed_max``: per joint (rad/s).
- ``swept``: over the same run's steps, how much each enclosure's radius exceeds its link
  capsule's radius (median, max, m), with the construction of
  :mod:`safeshield_env.robot.reach.swept` and with the plain speed bound (``r + D/2 + travel/2``).

Prints one JSON object last.
"""

from __future__ import annotations

import argparse

import numpy as np

from safeshield_env.robot import ROBOT_SPECS, RobotModel, saturate
from safeshield_env.robot.capsules import fit_report

try:
    from _timing import emit
except ImportError:  # run as a module from the repo root
    from benchmarks._timing import emit


def capsule_table(model: RobotModel) -> dict:
    out = {}
    for cap in model.capsules:
        rep = fit_report(cap)
        out[cap.name] = {
            "links": list(cap.links),
            "radius_m": round(rep.radius, 4),
            "length_m": round(rep.length, 4),
            "volume_ratio": round(rep.volume_ratio, 2),
            "max_gap_m": round(rep.max_gap, 4),
        }
    return out


def stats(a: np.ndarray) -> dict:
    return {
        "max": float(np.max(a)),
        "p99": float(np.percentile(a, 99)),
        "median": float(np.median(a)),
    }


def tracking_run(model: RobotModel, steps: int, seed: int, v_max: float, a_max: float) -> dict:
    ctl = model.controller
    dt = ctl.config.dt
    lo, hi = (np.asarray(b, dtype=float) for b in ROBOT_SPECS[model.name].workspace)
    rng = np.random.default_rng(seed)
    x, v = 0.5 * (lo + hi), np.zeros(3)
    q = ctl.solve(x)
    err, lag, extra, plain, qdev, speed = [], [], [], [], np.zeros(model.dof), np.zeros(model.dof)
    rho = model.capsule_arrays.rho
    for k in range(steps):
        u = saturate(x, v, rng.uniform(-a_max, a_max, 3), dt, a_max, v_max, (lo, hi))
        hold = not (np.any(u) or np.any(v))
        x, v = x + v * dt + 0.5 * u * dt * dt, v + u * dt
        if not hold:
            q_next = ctl.step(q, x)
            enc = model.swept(q, q_next)
            ca, cb = model.capsules_at(q), model.capsules_at(q_next)
            travel = np.maximum(
                np.linalg.norm(cb.a - ca.a, axis=1), np.linalg.norm(cb.b - ca.b, axis=1)
            )
            big_d = rho @ np.abs(q_next - q)
            extra.append(enc.radius - model.capsule_arrays.radius)
            plain.append(0.5 * big_d + 0.5 * travel)
            speed = np.maximum(speed, np.abs(q_next - q) / dt)
            q = q_next
        err.append(float(np.linalg.norm(model.kinematics.ee_pose(q)[0] - x)))
        qdev = np.maximum(qdev, np.abs(q - model.home))
        if k % 100 == 99:
            lag.append(float(np.max(np.abs(q - ctl.solve(x, q)))))
    extra_a, plain_a = np.array(extra), np.array(plain)
    names = [c.name for c in model.capsules]
    return {
        "tracking": {
            "steps": steps,
            "box": [lo.tolist(), hi.tolist()],
            "ee_error_m": stats(np.array(err)),
            "max_abs_q_minus_home_rad": np.round(qdev, 3).tolist(),
            "posture_lag_rad": stats(np.array(lag)),
            "joint_speed_max_rad_s": np.round(speed, 2).tolist(),
            "joint_speed_limit_rad_s": np.round(ctl.limits[2] / dt, 3).tolist(),
        },
        "swept_extra_radius_m": {
            name: {
                "median": round(float(np.median(extra_a[:, j])), 5),
                "max": round(float(extra_a[:, j].max()), 5),
                "plain_speed_bound_median": round(float(np.median(plain_a[:, j])), 5),
                "plain_speed_bound_max": round(float(plain_a[:, j].max()), 5),
            }
            for j, name in enumerate(names)
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--v-max", type=float, default=1.0)
    ap.add_argument("--a-max", type=float, default=10.0)
    ap.add_argument("--robots", default="panda,iiwa")
    a = ap.parse_args()
    result = {}
    for name in a.robots.split(","):
        model = RobotModel.load(name)
        result[name] = {
            "capsules": capsule_table(model),
            **tracking_run(model, a.steps, a.seed, a.v_max, a.a_max),
            "controller": vars(model.controller.config),
        }
    emit(result)


if __name__ == "__main__":
    main()
