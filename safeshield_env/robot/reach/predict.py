"""The shield's prediction of a plan in one kernel: the joints the controller reaches after each
commanded EE position, and every link's enclosure over every interval (the joints move on the
straight line between consecutive states, as the env executes them)."""

from __future__ import annotations

import numpy as np

from safeshield_env.jit import jit
from safeshield_env.robot.controller import (
    PRM_ITERATIONS,
    ControllerParams,
    controller_scratch,
    controller_step,
)
from safeshield_env.robot.kinematics import fk_frames
from safeshield_env.robot.reach.swept import CapsuleArrays, swept_from_frames, swept_scratch


@jit
def plan_scratch(n: int) -> tuple:
    """Scratch for ``predict_plan`` with ``n`` joints (allocate once, reuse)."""
    return controller_scratch(n), swept_scratch(n)


@jit
def within_limits(q: np.ndarray, limits: np.ndarray) -> bool:
    for i in range(q.shape[0]):
        if not (limits[0, i] <= q[i] <= limits[1, i]):
            return False
    return True


@jit
def predict_plan(
    q0: np.ndarray,
    x_cmds: np.ndarray,
    params: ControllerParams,
    caps: CapsuleArrays,
    scratch: tuple,
    out_q: np.ndarray,
    out_a: np.ndarray,
    out_b: np.ndarray,
    out_r: np.ndarray,
) -> None:
    """Joints ``out_q`` (K, n) after each commanded EE position ``x_cmds`` (K, 3) from ``q0``,
    and for each interval ``k`` (from the joints before step ``k`` to those after it) the
    link enclosures ``[out_a[k], out_b[k]]`` (K, m, 3), radii ``out_r[k]`` (K, m).

    Equal, bit for bit, to ``safeshield_env.robot.controller.controller_rollout``
    followed by ``safeshield_env.robot.reach.swept.swept_capsules`` per interval, with each
    state's frames computed once. With one controller iteration the step's own forward
    kinematics is that of its start state (left in ``scratch``), so only the last state needs
    another (for ``q0`` outside its limits, or more iterations, each state's is recomputed).
    ``scratch``: ``plan_scratch``.
    """
    ctl_scratch, (fa, fb, flat) = scratch
    frames = ctl_scratch[0]
    jp, jr = params.jp, params.jr
    # controller outputs stay within the limits, so one check of q0 covers every state
    reuse = int(params.prm[PRM_ITERATIONS]) == 1 and within_limits(q0, params.limits)
    n_steps = x_cmds.shape[0]
    controller_step(q0, x_cmds[0], params, ctl_scratch, out_q[0])
    if reuse:
        fa[:] = frames
    else:
        fk_frames(q0, jp, jr, fa)
    q = q0
    for k in range(n_steps):
        if k + 1 < n_steps:
            controller_step(out_q[k], x_cmds[k + 1], params, ctl_scratch, out_q[k + 1])
        if reuse and k + 1 < n_steps:
            fb[:] = frames
        else:
            fk_frames(out_q[k], jp, jr, fb)
        swept_from_frames(fa, fb, q, out_q[k], caps, flat, out_a[k], out_b[k], out_r[k])
        fa, fb = fb, fa
        q = out_q[k]
