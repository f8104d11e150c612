"""Speed of the robot-model kernels: FK of all links, one controller step, a 6-step rollout, the
swept capsules of all links over one step, and a whole 6-step plan prediction (rollout + swept
capsules of every interval).

Two figures each, after warm-up: ``call`` times single calls from Python (perf_counter_ns around
each call: includes numba's dispatch, ~0.3-1 us), ``in_kernel`` the cost when called from
another ``@njit`` kernel (as the shield will): per-call means of batches of 1,000 calls inside a
compiled loop, median and p99 over the batches (``min_us`` is the least loaded batch).
``calibration_ns_per_dependent_fma``: a chain of 1e7 dependent multiply-adds, to compare
machines and loads. Prints one JSON object last.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np

from safeshield_env.robot import (
    RobotModel,
    controller_rollout,
    controller_scratch,
    controller_step,
    fk_frames,
    plan_scratch,
    predict_plan,
    swept_capsules,
    swept_scratch,
)

try:
    from _timing import emit, summary_us
except ImportError:  # run as a module from the repo root
    from benchmarks._timing import emit, summary_us

BATCH = 1000


@numba.njit(cache=False)
def _fk_loop(q, jp, jr, out, n):
    for _ in range(n):
        fk_frames(q, jp, jr, out)


@numba.njit(cache=False)
def _step_loop(q, x, params, scratch, out, n):
    for _ in range(n):
        controller_step(q, x, params, scratch, out)


@numba.njit(cache=False)
def _rollout_loop(q, xs, params, scratch, out, n):
    for _ in range(n):
        controller_rollout(q, xs, params, scratch, out)


@numba.njit(cache=False)
def _swept_loop(qa, qb, jp, jr, caps, scratch, oa, ob, orad, n):
    for _ in range(n):
        swept_capsules(qa, qb, jp, jr, caps, scratch, oa, ob, orad)


@numba.njit(cache=False)
def _plan_loop(q, xs, params, caps, scratch, qs, oa, ob, orad, n):
    for _ in range(n):
        predict_plan(q, xs, params, caps, scratch, qs, oa, ob, orad)


@numba.njit(cache=False)
def _fma_chain(n):
    s, x = 0.0, 1.0000001
    for _ in range(n):
        s = s * x + 1e-9
    return s


def calibration_ns() -> float:
    """Median ns per dependent multiply-add over 5 runs of 1e7."""
    _fma_chain(10)
    runs = []
    for _ in range(5):
        t = time.perf_counter_ns()
        _fma_chain(10_000_000)
        runs.append((time.perf_counter_ns() - t) / 1e7)
    return float(np.median(runs))


def _calls(fn, n: int) -> list[int]:
    out = []
    for _ in range(n):
        t = time.perf_counter_ns()
        fn()
        out.append(time.perf_counter_ns() - t)
    return out


def _batches(fn, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t = time.perf_counter_ns()
        fn(BATCH)
        out.append((time.perf_counter_ns() - t) / BATCH)
    return out


def measure(name: str, calls: int, batches: int) -> dict:
    model = RobotModel.load(name)
    ctl = model.controller
    jp, jr = model.chain_arrays.jp, model.chain_arrays.jr
    m, n = len(model.capsules), model.dof
    x0 = model.kinematics.ee_pose(model.home)[0]
    q = ctl.solve(x0)
    # a plan as the shield sees it: the EE moving at 1 m/s along y brakes at 10 m/s^2 to rest,
    # which takes 6 control steps; xs are the commanded EE positions at the steps' ends
    dt = ctl.config.dt
    t = dt * np.arange(1, 7)
    xs = x0 + np.outer(t - 0.5 * 10.0 * t**2, [0.0, 1.0, 0.0])
    x1 = xs[0]
    q1 = ctl.step(q, x1)
    params, caps = ctl.params, model.capsule_arrays
    sc, ws, ps = controller_scratch(n), swept_scratch(n), plan_scratch(n)
    frames = np.empty((n + 1, 3, 4))
    out_q, out_qs = np.empty(n), np.empty((6, n))
    oa, ob, orad = np.empty((m, 3)), np.empty((m, 3)), np.empty(m)
    pa, pb, pr = np.empty((6, m, 3)), np.empty((6, m, 3)), np.empty((6, m))
    kernels = {
        "fk_all_links": (
            lambda: fk_frames(q, jp, jr, frames),
            lambda k: _fk_loop(q, jp, jr, frames, k),
        ),
        "controller_step": (
            lambda: controller_step(q, x1, params, sc, out_q),
            lambda k: _step_loop(q, x1, params, sc, out_q, k),
        ),
        "rollout_6_steps": (
            lambda: controller_rollout(q, xs, params, sc, out_qs),
            lambda k: _rollout_loop(q, xs, params, sc, out_qs, k),
        ),
        "swept_all_links": (
            lambda: swept_capsules(q, q1, jp, jr, caps, ws, oa, ob, orad),
            lambda k: _swept_loop(q, q1, jp, jr, caps, ws, oa, ob, orad, k),
        ),
        "predict_plan_6_steps": (
            lambda: predict_plan(q, xs, params, caps, ps, out_qs, pa, pb, pr),
            lambda k: _plan_loop(q, xs, params, caps, ps, out_qs, pa, pb, pr, k),
        ),
    }
    result: dict = {"links": m, "iterations": ctl.config.iterations}
    for key, (call, loop) in kernels.items():
        loop(10)  # warm-up (compiles)
        call()
        entry = {"call": summary_us(_calls(call, calls))}
        entry["in_kernel"] = summary_us(_batches(loop, batches))
        result[key] = entry
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000, help="single timed calls per kernel")
    ap.add_argument("--batches", type=int, default=200, help="batches of 1,000 in-kernel calls")
    ap.add_argument("--robots", default="panda,iiwa")
    a = ap.parse_args()
    result: dict = {"calibration_ns_per_dependent_fma": calibration_ns()}
    result.update({name: measure(name, a.calls, a.batches) for name in a.robots.split(",")})
    result["calibration_ns_per_dependent_fma_after"] = calibration_ns()
    emit(result)


if __name__ == "__main__":
    main()
