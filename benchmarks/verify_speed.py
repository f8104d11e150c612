"""Time ``Verifier.verify`` per call on realistic random scenes (paper Table III: 0.19 ms mean).

Scenes: the commanded EE somewhere in the Panda's workspace box moving at 0.2-0.4 m/s with a
proposal within the acceleration limit, the human's tracked wrist 0.4-1.0 m from the EE with
arm-like limb lengths and random keypoint velocities, 60 Hz measurements up to two frames old.
Three set-ups:

``arm``
    the paper's human model (tracked arm, acceleration model) against the EE ball (``ee``);
``body``
    the whole human body, acceleration model, against the EE ball;
``links``
    the default shield: the whole body, acceleration and combined models, against every link
    of the Panda, including the prediction of the plan's joint path by the controller.

``monitor`` times what the shield adds per new measurement besides verification: the run-time
check of the human model (``AssumptionMonitor.observe``, default preset, every body keypoint).

Prints a summary line per set-up, then ONE JSON object as the last line:
``{"arm": {"median_us", "mean_us", "p99_us", "max_us", "n", "verified"}, "body": ...,
"links": ..., "monitor": {"median_us", ...}}``.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from safeshield_env.human.sensor import Measurement
from safeshield_env.robot import RobotModel
from safeshield_env.shield import Verifier
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.human_check import AssumptionMonitor

#: Set-up name -> (shield preset, overrides, human keypoints).
SETUPS: dict[str, tuple[str, dict, str]] = {
    "arm": ("paper", {"robot_reach": "ee"}, "arm"),
    "body": ("paper", {"robot_reach": "ee", "model": "body"}, "body"),
    "links": ("default", {}, "body"),
}

DT = 1.0 / 60.0
A_LIM = 10.0  # per-axis EE acceleration limit of the robot config
A_BRAKE = 10.0
ARM = ("shoulder", "elbow", "wrist")
BODY = ARM + ("other_shoulder", "other_elbow", "other_wrist", "pelvis", "neck", "head")


def _unit(rng: np.random.Generator) -> np.ndarray:
    z = rng.normal(size=3)
    return z / np.linalg.norm(z)


def scenes(n: int, names: tuple[str, ...], seed: int, robot: RobotModel) -> list[tuple]:
    """``n`` random (x, v, u, measurement, now, q) tuples."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.spec.workspace
    grid = [robot.controller.solve(np.asarray(p)) for p in rng.uniform(lo, hi, (50, 3))]
    out = []
    for i in range(n):
        q = grid[i % len(grid)]
        x = robot.kinematics.ee_pose(q)[0]
        v = _unit(rng) * rng.uniform(0.2, 0.4)
        u = np.clip(rng.normal(0.0, 3.0, 3), -A_LIM, A_LIM)
        wrist = x + rng.uniform(0.4, 1.0) * _unit(rng)
        elbow = wrist + 0.27 * _unit(rng)
        shoulder = elbow + 0.3 * _unit(rng)
        pos = [shoulder, elbow, wrist]
        if len(names) > 3:
            o_sh = shoulder + 0.35 * _unit(rng)
            o_el = o_sh + 0.3 * _unit(rng)
            neck = 0.5 * (shoulder + o_sh)
            o_wr = o_el + 0.27 * _unit(rng)
            pos += [o_sh, o_el, o_wr, neck - [0, 0, 0.5], neck, neck + [0, 0, 0.2]]
        vel = rng.normal(0.0, 0.5, (len(names), 3))
        stamp = float(rng.integers(0, 10_000)) * DT
        now = stamp + float(rng.integers(0, 3)) * DT
        out.append((x, v, u, Measurement(stamp, names, np.array(pos), vel, DT), now, q))
    return out


def time_model(setup: str, n: int, seed: int) -> tuple[dict[str, float], float]:
    """Per-call timings (us) of ``verify`` and the fraction of verified plans."""
    preset, overrides, human = SETUPS[setup]
    robot = RobotModel.load("panda")
    ver = Verifier(
        ShieldConfig.load(preset, **overrides), DT, A_BRAKE, a_max=math.sqrt(3) * A_LIM,
        robot=robot,
    )  # fmt: skip
    ver.warmup()
    data = scenes(n, ARM if human == "arm" else BODY, seed, robot)
    for x, v, u, m, now, q in data[:200]:  # warm caches and branch predictors
        ver.verify(x, v, u, m, now, q)
    verify = ver.verify
    clock = time.perf_counter_ns
    ns = np.empty(n)
    ok = 0
    for i, (x, v, u, m, now, q) in enumerate(data):
        t0 = clock()
        verdict = verify(x, v, u, m, now, q)
        ns[i] = clock() - t0
        ok += verdict.verified
    us = ns / 1000.0
    stats = {
        "median_us": round(float(np.median(us)), 3),
        "mean_us": round(float(np.mean(us)), 3),
        "p99_us": round(float(np.percentile(us, 99)), 3),
        "max_us": round(float(np.max(us)), 3),
        "n": n,
        "verified": round(ok / n, 3),
    }
    return stats, ok / n


def time_monitor(n: int, seed: int) -> dict[str, float]:
    """Per-call timings (us) of ``AssumptionMonitor.observe`` on ``n`` measurements at 60 Hz of
    a still body with millimetre noise (nothing flagged: the common case)."""
    mon = AssumptionMonitor(ShieldConfig.load("default"))
    names = mon.keypoints
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.5, 1.5, (len(names), 3))
    zeros = np.zeros((len(names), 3))
    data = [
        Measurement(k * DT, names, base + rng.normal(scale=1e-3, size=base.shape), zeros, DT)
        for k in range(n + 200)
    ]
    for m in data[:200]:
        mon.observe(m)
    clock = time.perf_counter_ns
    ns = np.empty(n)
    for i, m in enumerate(data[200:]):
        t0 = clock()
        mon.observe(m)
        ns[i] = clock() - t0
    us = ns / 1000.0
    return {
        "median_us": round(float(np.median(us)), 3),
        "mean_us": round(float(np.mean(us)), 3),
        "p99_us": round(float(np.percentile(us, 99)), 3),
        "max_us": round(float(np.max(us)), 3),
        "n": n,
        "flagged": mon.violating,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=20_000, help="verify calls per model (>= 10000)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    result = {}
    for model in SETUPS:
        stats, frac = time_model(model, args.n, args.seed)
        result[model] = stats
        print(
            f"{model:4s}: median {stats['median_us']} us, mean {stats['mean_us']} us, "
            f"p99 {stats['p99_us']} us, max {stats['max_us']} us over {stats['n']} calls; "
            f"{100 * frac:.1f}% verified"
        )
    result["monitor"] = mon = time_monitor(args.n, args.seed)
    print(f"monitor: median {mon['median_us']} us, p99 {mon['p99_us']} us over {mon['n']} calls")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
