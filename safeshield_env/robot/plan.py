"""The shield's prediction of a plan in one kernel: the joints the controller reaches after each
commanded EE position, and every link's enclosure over every interval (the joints move on the
straight line between consecutive states, as the env executes them)."""

from __future__ import annotations

import numpy as np

from safeshield_env.robot._jit import jit
from safeshield_env.robot.controller import ControllerParams, controller_scratch, controller_step
from safeshield_env.robot.kinematics import fk_frames
from safeshield_env.robot.swept import CapsuleArrays, swept_from_frames, swept_scratch


@jit
def plan_scratch(n: int) -> tuple:
    """Scratch for :func:`predict_plan` with ``n`` joints (allocate once, reuse)."""
    return controller_scratch(n), swept_scratch(n)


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

    Equal to :func:`~safeshield_env.robot.controller.controller_rollout` followed by
    :func:`~safeshield_env.robot.swept.swept_capsules` per interval, with each state's frames
    computed once (K + 1 forward kinematics instead of 2 K). ``scratch``: :func:`plan_scratch`.
    """
    ctl_scratch, (fa, fb, flat) = scratch
    jp, jr = params.jp, params.jr
    fk_frames(q0, jp, jr, fa)
    q = q0
    for k in range(x_cmds.shape[0]):
        controller_step(q, x_cmds[k], params, ctl_scratch, out_q[k])
        fk_frames(out_q[k], jp, jr, fb)
        swept_from_frames(fa, fb, q, out_q[k], caps, flat, out_a[k], out_b[k], out_r[k])
        fa, fb = fb, fa
        q = out_q[k]
