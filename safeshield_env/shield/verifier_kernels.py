"""The verifier's compiled core: one call per env step checks one short-term plan.

``verify_kernel`` mirrors the numpy reference
[Verifier.explain][safeshield_env.shield.verifier.Verifier.explain], built from
``safeshield_env.robot.reach.stop``,
[`safeshield_env.shield.occupancy`][] and
[RobotModel.predict_plan][safeshield_env.robot.model.RobotModel.predict_plan]; the tests check that
both agree.

Steps of a call:

1. the plan in task space: the proposal ``u`` for one step from the commanded EE state
   ``(x, v)``, then the fail-safe stop, integrated exactly as the env's double integrator does
   (same formula and operation order, the same snap of round-off speeds to rest), so the
   commanded positions the env will hand its controller are reproduced bit for bit;
2. the robot's occupancy per step: the Prop. 1 capsule of the EE ball (``robot_reach: ee``), or
   (``links``) the joints the shared controller reaches after each step (the env's own
   controller code, as ``safeshield_env.robot.reach.predict.predict_plan`` does) and every
   link's enclosure over each step's straight joint path;
3. the human's occupancy per step and model, and the check: a robot capsule avoids a part in a
   step when it misses the part's capsule of at least one of the part's models.

All arguments are plain arrays (numba's dispatcher costs about 0.2 us per argument, a
NamedTuple more): the robot's arrays are packed once by ``pack_robot`` and unpacked here as
views.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from safeshield_env.geometry import PARALLEL_EPS, POINT_EPS2
from safeshield_env.jit import jit
from safeshield_env.robot.command import REST_SPEED
from safeshield_env.robot.controller import PRM_ITERATIONS, ControllerParams, controller_step
from safeshield_env.robot.kinematics import fk_frames
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.reach.predict import within_limits
from safeshield_env.robot.reach.swept import CapsuleArrays, joint_steps, swept_link, travel_bound

if TYPE_CHECKING:
    from safeshield_env.shield.occupancy import HumanOccupancy

#: Verdict reasons by kernel status code.
REASONS: tuple[str, ...] = ("verified", "collision", "invalid_input", "human_unknown", "no_stop")
OK, COLLISION, INVALID, UNKNOWN, NO_STOP = range(5)
#: Magnitude (m, m/s, s) above which a state, a keypoint or an age counts as corrupt.
BIG = 1e6
#: Robot occupancy models (``ShieldConfig.robot_reach``), by kernel code.
ROBOT_CODES: dict[str, int] = {"ee": 0, "links": 1}
#: Robot capsules the human check's scratch has room for (more are allocated per call).
MAX_LINKS = 16
#: Indices of the scalar parameters in ``prm``.
P_DT, P_BRAKE, P_EE_R, P_DY, P_DV, P_ULIM, P_MAXSTEPS, P_EPS2, P_PAR, P_ROBOT, P_EXACT = range(11)
#: ``prm`` index of the settle time (s): after the plan's stop the arm may still move, within the
#: tracking bound the capsules are inflated by, for this long (``control: dynamic``), so the rest
#: pose's capsules are checked over one more interval of this length. 0: no settle interval.
P_SETTLE = 11


@jit
def _clip01(z: float) -> float:
    if z < 0.0:
        return 0.0
    if z > 1.0:
        return 1.0
    return z


@jit
def _norm3(x: float, y: float, z: float) -> float:
    """Euclidean norm without underflow: |u| = 1e-200 is tiny, not 0 (which would mean rest)."""
    m = max(abs(x), abs(y), abs(z))
    if m == 0.0 or m > 1e150:
        return math.sqrt(x * x + y * y + z * z)
    x, y, z = x / m, y / m, z / m
    return m * math.sqrt(x * x + y * y + z * z)


@jit
def seg_dist(
    ax: float, ay: float, az: float, bx: float, by: float, bz: float,
    cx: float, cy: float, cz: float, dx: float, dy: float, dz: float,
    point_eps2: float = POINT_EPS2, parallel_eps: float = PARALLEL_EPS,
) -> float:  # fmt: skip
    """Distance between segments [A, B] and [C, D]; scalar twin of geometry.closest_params.

    The thresholds are arguments, not globals: numba freezes globals into its on-disk cache,
    which is invalidated by edits of this file only, not of geometry.py.
    """
    d1x, d1y, d1z = bx - ax, by - ay, bz - az
    d2x, d2y, d2z = dx - cx, dy - cy, dz - cz
    rx, ry, rz = ax - cx, ay - cy, az - cz
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    if a <= point_eps2:
        s = 0.0
        t = _clip01(f / e) if e > point_eps2 else 0.0
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= point_eps2:
            t = 0.0
            s = _clip01(-c / a)
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            # Cross-product forms of a e - b^2 and b f - c e (accurate for near-parallel segments).
            nx = d1y * d2z - d1z * d2y
            ny = d1z * d2x - d1x * d2z
            nz = d1x * d2y - d1y * d2x
            denom = nx * nx + ny * ny + nz * nz
            if denom > parallel_eps * a * e:
                mx = d2y * rz - d2z * ry
                my = d2z * rx - d2x * rz
                mz = d2x * ry - d2y * rx
                s = _clip01((nx * mx + ny * my + nz * mz) / denom)
            else:
                s = 0.0
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = _clip01(-c / a)
            elif t > 1.0:
                t = 1.0
                s = _clip01((b - c) / a)
    wx = rx + d1x * s - d2x * t
    wy = ry + d1y * s - d2y * t
    wz = rz + d1z * s - d2z * t
    return math.sqrt(wx * wx + wy * wy + wz * wz)


# ------------------------------------------------------------------------------ the plan


@jit
def task_plan(x, v, u, prm):  # noqa: C901
    """Status, inputs (K, 3) and commanded states ``xs``, ``vs`` (K + 1, 3) of the plan.

    The stop: ``m = ceil(|v1| / (a_brake dt))`` steps (relative slack 1e-12, as
    ``safeshield_env.robot.reach.stop.stop_steps``) at ``a_brake`` along ``-v1 / |v1|``, the
    last one ``|v_last| / dt`` (at most ``a_brake``) so that the plan ends at rest.
    """
    dt = prm[P_DT]
    a_brake = prm[P_BRAKE]
    u_lim = prm[P_ULIM]
    max_steps = int(prm[P_MAXSTEPS])
    empty = np.zeros((0, 3))
    for k in range(3):
        if not (abs(x[k]) <= BIG and abs(v[k]) <= BIG and abs(u[k]) <= BIG):
            return INVALID, empty, empty, empty
    if _norm3(u[0], u[1], u[2]) > u_lim:
        return INVALID, empty, empty, empty
    v1x, v1y, v1z = v[0] + u[0] * dt, v[1] + u[1] * dt, v[2] + u[2] * dt
    sp = _norm3(v1x, v1y, v1z)
    if v1x * v1x + v1y * v1y + v1z * v1z < REST_SPEED * REST_SPEED:
        sp = 0.0  # the integrator snaps this to rest
    m = 0
    ex, ey, ez = 0.0, 0.0, 0.0
    if sp > 0.0:
        q = sp / (a_brake * dt)
        if not (q <= max_steps):
            return NO_STOP, empty, empty, empty
        m = max(1, int(math.ceil(q * (1.0 - 1e-12))))
        if m > max_steps:
            return NO_STOP, empty, empty, empty
        ex, ey, ez = v1x / sp, v1y / sp, v1z / sp
    inputs = np.empty((m + 1, 3))
    inputs[0, 0], inputs[0, 1], inputs[0, 2] = u[0], u[1], u[2]
    step = a_brake * dt
    for k in range(1, m + 1):
        spd = sp - (k - 1) * step
        alpha = a_brake if k < m else min(spd / dt, a_brake)
        inputs[k, 0], inputs[k, 1], inputs[k, 2] = -alpha * ex, -alpha * ey, -alpha * ez
    xs = np.empty((m + 2, 3))
    vs = np.empty((m + 2, 3))
    for i in range(3):
        xs[0, i], vs[0, i] = x[i], v[i]
    half = 0.5
    for k in range(m + 1):
        # DoubleIntegrator.step: x + v dt + 0.5 u dt dt, v + u dt, round-off speeds to rest
        s2 = 0.0
        for i in range(3):
            xs[k + 1, i] = xs[k, i] + vs[k, i] * dt + half * inputs[k, i] * dt * dt
            vs[k + 1, i] = vs[k, i] + inputs[k, i] * dt
            s2 += vs[k + 1, i] * vs[k + 1, i]
        if s2 < REST_SPEED * REST_SPEED:
            vs[k + 1, 0], vs[k + 1, 1], vs[k + 1, 2] = 0.0, 0.0, 0.0
    return OK, inputs, xs, vs


@jit
def ee_capsules(xs, vs, inputs, ee_r, dt, settle):
    """Prop. 1 capsules (K, 1) of the EE ball of radius ``ee_r`` over each plan step, and with
    ``settle > 0`` one more row: the ball at the plan's rest point (the settle interval)."""
    k_steps = inputs.shape[0]
    rows = k_steps + 1 if settle > 0.0 else k_steps
    ra = np.empty((rows, 1, 3))
    rb = np.empty((rows, 1, 3))
    rr = np.empty((rows, 1))
    for k in range(k_steps):
        for i in range(3):
            ra[k, 0, i] = xs[k, i]
            rb[k, 0, i] = xs[k + 1, i]
        un = _norm3(inputs[k, 0], inputs[k, 1], inputs[k, 2])
        rr[k, 0] = ee_r + un * dt * dt / 8.0
    if rows > k_steps:
        for i in range(3):
            ra[k_steps, 0, i] = xs[k_steps, i]
            rb[k_steps, 0, i] = xs[k_steps, i]
        rr[k_steps, 0] = ee_r
    return ra, rb, rr


# ------------------------------------------------------------------------------ the robot


def pack_robot(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """The controller's and the link capsules' arrays as one float and one int array.

    Layout: ``ri = [n, m, offsets...]`` into ``rf`` for ``r_target, jp, jr, ja, ee, limits,
    q_rest, ctl_prm, cap_a, cap_b, cap_r, rho, lever`` and then the capsules' frames.
    """
    params = model.controller.params
    caps = model.capsule_arrays
    parts = [
        params.r_target, params.jp, params.jr, params.ja, params.ee, params.limits,
        params.q_rest, params.prm, caps.a, caps.b, caps.radius, caps.rho, caps.lever,
    ]  # fmt: skip
    offsets, flat, at = [], [], 0
    for p in parts:
        offsets.append(at)
        flat.append(np.ascontiguousarray(p, dtype=np.float64).reshape(-1))
        at += flat[-1].size
    offsets.append(at)
    n, m = model.dof, len(model.capsules)
    ri = np.array([n, m, *offsets, *caps.frame], dtype=np.int64)
    return np.concatenate(flat), ri


def robot_work(model: RobotModel) -> np.ndarray:
    """Scratch for ``verify_kernel`` (controller and swept-volume frames), allocated once."""
    n = model.dof
    return np.zeros(3 * (n + 1) * 12 + 6 * n + 9 + 105 + n + 2 * n)


@jit
def _unpack(rf, ri, work):
    n, m = ri[0], ri[1]
    o = ri[2:16]
    params = ControllerParams(
        rf[o[0] : o[1]].reshape((3, 3)),
        rf[o[1] : o[2]].reshape((n, 3)),
        rf[o[2] : o[3]].reshape((n, 3, 3, 3)),
        rf[o[3] : o[4]].reshape((n, 3)),
        rf[o[4] : o[5]].reshape((3, 4)),
        rf[o[5] : o[6]].reshape((3, n)),
        rf[o[6] : o[7]],
        rf[o[7] : o[8]],
    )
    caps = CapsuleArrays(
        ri[16 : 16 + m],
        rf[o[8] : o[9]].reshape((m, 3)),
        rf[o[9] : o[10]].reshape((m, 3)),
        rf[o[10] : o[11]],
        rf[o[11] : o[12]].reshape((m, n)),
        rf[o[12] : o[13]].reshape((m, n)),
    )
    f = 12 * (n + 1)
    frames = work[0:f].reshape((n + 1, 3, 4))
    fa = work[f : 2 * f].reshape((n + 1, 3, 4))
    fb = work[2 * f : 3 * f].reshape((n + 1, 3, 4))
    at = 3 * f
    jac = work[at : at + 6 * n].reshape((6, n))
    at += 6 * n
    rot = work[at : at + 9].reshape((3, 3))
    at += 9
    cflat = work[at : at + 105 + n]
    at += 105 + n
    sflat = work[at : at + 2 * n]
    scratch = ((frames, jac, rot, cflat), (fa, fb, sflat))
    return params, caps, scratch, n, m


# ------------------------------------------------------------------------------ the human


def pack_human(occ: HumanOccupancy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The human model of ``occ`` as one float and one int array, and its scratch.

    ``hf = [acc (J), spd (J), infl (P)]``, ``hi = [J, P, part joints (P, 2), part models
    (P, 3)]``; the scratch holds the per-call joint states and spheres and the robot boxes.
    """
    acc, infl = occ.accel, occ.part_inflation
    nj, np_ = len(acc), len(infl)
    hf = np.concatenate([acc, occ.speed, infl]).astype(np.float64)
    pj, pm = np.asarray(occ.part_joints).reshape(-1), np.asarray(occ.part_models).reshape(-1)
    hi = np.concatenate([[nj, np_], pj, pm])
    # the part boxes take 18 np_ (3 models x 2 corners x 3); a size of 6 np_ overran the
    # buffer (heap corruption) from 9 parts on: two people's whole bodies are 12
    return hf, hi.astype(np.int64), np.zeros(20 * nj + 18 * np_ + 6 + 6 * MAX_LINKS)


def human_params(occ: HumanOccupancy) -> np.ndarray:
    """The parameter vector of the human kernels (``human_state``, ``interval_sets``)
    for ``occ``: its ``dy`` and ``dv`` (-1: auto) set, the robot's entries zero."""
    prm = np.zeros(P_SETTLE + 1)
    prm[P_DY] = occ.config.dy
    prm[P_DV] = -1.0 if occ.config.dv == "auto" else float(occ.config.dv)
    return prm


# The human's arrays are flat and indexed by hand in the kernels below: numba's reshape costs
# ~50 ns a call, as much as a distance check. Layout (nj joints, np_ parts):
#   hf: acc[j] = hf[j], spd[j] = hf[nj + j], infl[p] = hf[2 nj + p]
#   hi: hi[0] = nj, hi[1] = np_, joints of part p: hi[2 + 2 p + c],
#       its models: hi[2 + 2 np_ + 3 p + m]
#   hw: y[j, i] = hw[3 j + i], w: + 3 nj, dv[j] = hw[6 nj + j], s0[j] = hw[7 nj + j],
#       centre[m, j, i] = hw[8 nj + 3 (m nj + j) + i], radius[m, j] = hw[17 nj + m nj + j],
#       part box[m, p, side, i] = hw[20 nj + 3 (2 (m np_ + p) + side) + i]


@jit
def human_state(pos, vel, rows, hf, hi, hw, prm, diff_dt):  # noqa: C901
    """Joint states into the scratch; status (OK or UNKNOWN) and the usable models as bits
    (1 acceleration, 2 velocity, 4 combined): the acceleration and combined ones need a
    velocity estimate (without one their sets are "everything"), and every part needs one."""
    dy = prm[P_DY]
    dv_fixed = prm[P_DV]  # < 0: auto
    nj, np_ = hi[0], hi[1]
    used = 0
    for p in range(np_):
        for mi in range(3):
            if hi[2 + 2 * np_ + 3 * p + mi]:
                used |= 1 << mi
    vel_ok = True
    for j in range(nj):
        r = rows[j]
        for i in range(3):
            hw[3 * j + i] = pos[r, i]
            hw[3 * nj + 3 * j + i] = vel[r, i]
            if not (abs(pos[r, i]) <= BIG):
                return UNKNOWN, 0
            if not (abs(vel[r, i]) <= BIG):
                vel_ok = False
        if dv_fixed >= 0.0:
            hw[6 * nj + j] = dv_fixed
        elif diff_dt > 0.0 and diff_dt <= BIG:
            hw[6 * nj + j] = 2.0 * dy / diff_dt + 0.5 * hf[j] * diff_dt
        else:
            vel_ok = False
    avail = used if vel_ok else used & 2
    for p in range(np_):
        ok = False
        for mi in range(3):
            if hi[2 + 2 * np_ + 3 * p + mi] and (avail >> mi) & 1:
                ok = True
        if not ok:
            return UNKNOWN, 0
    for j in range(nj):  # the combined model's largest start speed
        if vel_ok:
            wj = 3 * nj + 3 * j
            sp = _norm3(hw[wj], hw[wj + 1], hw[wj + 2]) + hw[6 * nj + j]
            hw[7 * nj + j] = min(sp, hf[nj + j])
        else:
            hw[7 * nj + j] = hf[nj + j]
    return OK, avail


@jit
def interval_sets(hf, hi, hw, dy, ta, tb, avail):
    """Every joint's sphere over ``[ta, tb]`` per usable model
    ([`occupancy`][safeshield_env.shield.occupancy]), and every part's box per model (the bounding
    box of its capsule), into the scratch."""
    nj, np_ = hi[0], hi[1]
    c0, r0, b0 = 8 * nj, 17 * nj, 20 * nj
    for j in range(nj):
        yj, wj = 3 * j, 3 * nj + 3 * j
        acc, spd, dv, s0 = hf[j], hf[nj + j], hw[6 * nj + j], hw[7 * nj + j]
        if avail & 1:
            # smallest sphere enclosing the balls at ta and tb (occupancy.interval_ball)
            r_a = dy + dv * ta + 0.5 * acc * ta * ta
            r_b = dy + dv * tb + 0.5 * acc * tb * tb
            ax_, ay_, az_ = (
                hw[yj] + hw[wj] * ta,
                hw[yj + 1] + hw[wj + 1] * ta,
                hw[yj + 2] + hw[wj + 2] * ta,
            )
            bx_, by_, bz_ = (
                hw[yj] + hw[wj] * tb,
                hw[yj + 1] + hw[wj + 1] * tb,
                hw[yj + 2] + hw[wj + 2] * tb,
            )
            gx, gy, gz = bx_ - ax_, by_ - ay_, bz_ - az_
            d = math.sqrt(gx * gx + gy * gy + gz * gz)
            k = c0 + 3 * j
            if d + r_a <= r_b:
                hw[k], hw[k + 1], hw[k + 2], hw[r0 + j] = bx_, by_, bz_, r_b
            elif d + r_b <= r_a:
                hw[k], hw[k + 1], hw[k + 2], hw[r0 + j] = ax_, ay_, az_, r_a
            else:
                big = 0.5 * (d + r_a + r_b)
                fr = (big - r_a) / d
                hw[k], hw[k + 1], hw[k + 2] = ax_ + gx * fr, ay_ + gy * fr, az_ + gz * fr
                hw[r0 + j] = big
        if avail & 2:  # velocity: B(y0, dy + v_max tb)
            k = c0 + 3 * (nj + j)
            hw[k], hw[k + 1], hw[k + 2] = hw[yj], hw[yj + 1], hw[yj + 2]
            hw[r0 + nj + j] = dy + spd * tb
        if avail & 4:  # combined: B(y0, dy + D(tb)), occupancy.combined_distance
            t_star = (spd - s0) / acc if acc > 0.0 else np.inf
            ramp = min(tb, t_star)
            k = c0 + 3 * (2 * nj + j)
            hw[k], hw[k + 1], hw[k + 2] = hw[yj], hw[yj + 1], hw[yj + 2]
            hw[r0 + 2 * nj + j] = (
                dy + s0 * ramp + 0.5 * acc * ramp * ramp + spd * max(tb - t_star, 0.0)
            )
    for mi in range(3):
        if not (avail >> mi) & 1:
            continue
        for p in range(np_):
            i0, i1 = hi[2 + 2 * p], hi[3 + 2 * p]
            hr = max(hw[r0 + mi * nj + i0], hw[r0 + mi * nj + i1]) + hf[2 * nj + p]
            k0, k1 = c0 + 3 * (mi * nj + i0), c0 + 3 * (mi * nj + i1)
            box = b0 + 6 * (mi * np_ + p)
            for i in range(3):
                hw[box + i] = min(hw[k0 + i], hw[k1 + i]) - hr
                hw[box + 3 + i] = max(hw[k0 + i], hw[k1 + i]) + hr


@jit
def _box_gap(hw, box, lo, hi_) -> float:
    """Separation of the part box at ``hw[box]`` from the box ``lo``-``hi_`` (> 0: apart; a
    lower bound of the gap of what they hold)."""
    return max(hw[box] - hi_[0], lo[0] - hw[box + 3], hw[box + 1] - hi_[1],
               lo[1] - hw[box + 4], hw[box + 2] - hi_[2], lo[2] - hw[box + 5])  # fmt: skip


@jit
def _interval_gap(ra, rb, rr, use, rbox, hf, hi, hw, prm, avail):  # noqa: C901
    """Smallest over the parts and the robot capsules ``(ra, rb, rr)`` (L) with ``use`` set of
    the largest gap over the part's models, after ``interval_sets`` (NaN: a gap that is
    not a number). A capsule avoids a part when it misses one model's set of it (each holds the
    part), and different capsules may use different models. ``rbox``: each capsule's box
    (L, 2, 3). With ``prm[P_EXACT]`` every gap is computed; without, a capsule is left once one
    model clears it and a pair of apart boxes counts with their separation (a lower bound)."""
    exact = prm[P_EXACT] != 0.0
    point_eps2, parallel_eps = prm[P_EPS2], prm[P_PAR]
    nj, np_ = hi[0], hi[1]
    c0, r0, b0 = 8 * nj, 17 * nj, 20 * nj
    minc = np.inf
    for p in range(np_):
        i0, i1 = hi[2 + 2 * p], hi[3 + 2 * p]
        infl = hf[2 * nj + p]
        for link in range(rr.shape[0]):
            if not use[link]:
                continue
            best = -np.inf
            # the combined set is usually the smallest, then the velocity model's: first
            for mi in (2, 1, 0):
                if not hi[2 + 2 * np_ + 3 * p + mi] or not (avail >> mi) & 1:
                    continue
                g = -np.inf
                hr = max(hw[r0 + mi * nj + i0], hw[r0 + mi * nj + i1]) + infl
                k0, k1 = c0 + 3 * (mi * nj + i0), c0 + 3 * (mi * nj + i1)
                if not exact:
                    g = _box_gap(hw, b0 + 6 * (mi * np_ + p), rbox[link, 0], rbox[link, 1])
                    if not g > 0.0:
                        # bounding spheres: the distance of the segments' midpoints less
                        # their half lengths bounds the segment distance from below
                        mx = 0.5 * (ra[link, 0] + rb[link, 0] - hw[k0] - hw[k1])
                        my = 0.5 * (ra[link, 1] + rb[link, 1] - hw[k0 + 1] - hw[k1 + 1])
                        mz = 0.5 * (ra[link, 2] + rb[link, 2] - hw[k0 + 2] - hw[k1 + 2])
                        ex = ra[link, 0] - rb[link, 0]
                        ey = ra[link, 1] - rb[link, 1]
                        ez = ra[link, 2] - rb[link, 2]
                        fx, fy, fz = (
                            hw[k0] - hw[k1],
                            hw[k0 + 1] - hw[k1 + 1],
                            hw[k0 + 2] - hw[k1 + 2],
                        )
                        g = (
                            math.sqrt(mx * mx + my * my + mz * mz)
                            - 0.5 * math.sqrt(ex * ex + ey * ey + ez * ez)
                            - 0.5 * math.sqrt(fx * fx + fy * fy + fz * fz)
                            - rr[link]
                            - hr
                        )
                if not g > 0.0:
                    dd = seg_dist(
                        ra[link, 0], ra[link, 1], ra[link, 2],
                        rb[link, 0], rb[link, 1], rb[link, 2],
                        hw[k0], hw[k0 + 1], hw[k0 + 2], hw[k1], hw[k1 + 1], hw[k1 + 2],
                        point_eps2, parallel_eps,
                    )  # fmt: skip
                    g = dd - rr[link] - hr
                    if not (g == g):
                        return np.nan
                best = max(best, g)
                if best > 0.0 and not exact:
                    break  # this capsule avoids the part
            minc = min(minc, best)
    return minc


@jit
def _capsule_boxes(ra, rb, rr, rbox):
    """Each capsule's bounding box (L, 2, 3)."""
    for link in range(rr.shape[0]):
        for i in range(3):
            rbox[link, 0, i] = min(ra[link, i], rb[link, i]) - rr[link]
            rbox[link, 1, i] = max(ra[link, i], rb[link, i]) + rr[link]


@jit
def human_check(ra, rb, rr, pos, vel, rows, hf, hi, hw, prm, age, diff_dt, n_plan):
    """Status and clearance of given robot capsules ``(ra, rb, rr)`` (K, L) against the human:
    per step ``k`` (``[age + k dt, age + (k + 1) dt]`` after the stamp), ``_interval_gap``;
    rows from ``n_plan`` on are the settle interval (``prm[P_SETTLE]`` long).
    The clearance is exact with ``prm[P_EXACT]``; without, it is exact when the plan is not
    verified (every model of a part it hits is computed) and a lower bound (> 0) when it is."""
    status, avail = human_state(pos, vel, rows, hf, hi, hw, prm, diff_dt)
    if status != OK:
        return status, -np.inf
    dt, dy = prm[P_DT], prm[P_DY]
    nl = rr.shape[1]
    use = np.ones(nl, dtype=np.bool_)
    rbox = np.empty((nl, 2, 3))
    minc = np.inf
    for k in range(rr.shape[0]):
        ta = age + k * dt
        tb = ta + dt if k < n_plan else ta + prm[P_SETTLE]
        interval_sets(hf, hi, hw, dy, ta, tb, avail)
        _capsule_boxes(ra[k], rb[k], rr[k], rbox)
        g = _interval_gap(ra[k], rb[k], rr[k], use, rbox, hf, hi, hw, prm, avail)
        if not (g == g):
            return COLLISION, np.nan
        minc = min(minc, g)
    if minc > 0.0:
        return OK, minc
    return COLLISION, minc


@jit
def links_check(q0, xs, pos, vel, rows, hf, hi, hw, rf, ri, work, prm, age, diff_dt):  # noqa: C901
    """Status and clearance of the whole robot along the plan ``xs`` (K + 1, 3) from joints
    ``q0``: per step, the controller's next joints (the env's own step), then every link whose
    box, grown by how far its points can travel in the step
    (``safeshield_env.robot.reach.swept.travel_bound``), meets a part's box gets its tight
    enclosure (``safeshield_env.robot.reach.swept.swept_link``) and the exact check; the
    others are apart from every part by a positive margin, which is all the check needs of them."""
    status, avail = human_state(pos, vel, rows, hf, hi, hw, prm, diff_dt)
    if status != OK:
        return status, -np.inf
    params, caps, scratch, n, m = _unpack(rf, ri, work)
    ctl, (fa, fb, sflat) = scratch
    frames = ctl[0]
    d, pre = sflat[:n], sflat[n : 2 * n]
    dt, dy = prm[P_DT], prm[P_DY]
    nj, np_ = hi[0], hi[1]
    ra, rb, rr = np.empty((m, 3)), np.empty((m, 3)), np.empty(m)
    rbox = np.empty((m, 2, 3))
    use = np.zeros(m, dtype=np.bool_)
    k_steps = xs.shape[0] - 1
    settle = prm[P_SETTLE]
    # the controller's frames are those of its start joints after one iteration (plan.py)
    reuse = int(params.prm[PRM_ITERATIONS]) == 1 and within_limits(q0, params.limits)
    q_a = q0.copy()
    q_b = np.empty(n)
    q_c = np.empty(n)
    controller_step(q_a, xs[1], params, ctl, q_b)
    if reuse:
        fa[:] = frames
    else:
        fk_frames(q_a, params.jp, params.jr, fa)
    minc = np.inf
    for k in range(k_steps + 1 if settle > 0.0 else k_steps):
        ta = age + k * dt
        if k == k_steps:  # the settle interval: the rest pose (q_a, frames fa), not moving
            q_b[:] = q_a
            fb[:] = fa
            interval_sets(hf, hi, hw, dy, ta, ta + settle, avail)
        else:
            if k + 1 < k_steps:
                controller_step(q_b, xs[k + 2], params, ctl, q_c)
            if reuse and k + 1 < k_steps:
                fb[:] = frames
            else:
                fk_frames(q_b, params.jp, params.jr, fb)
            interval_sets(hf, hi, hw, dy, ta, ta + dt, avail)
        joint_steps(q_a, q_b, d, pre)
        near = False
        far = np.inf  # the smallest margin of the links left out
        for j in range(m):
            f = caps.frame[j]
            grow = caps.radius[j] + travel_bound(caps, j, d)
            for i in range(3):
                pa = fa[f, i, 0] * caps.a[j, 0] + fa[f, i, 1] * caps.a[j, 1]
                pa += fa[f, i, 2] * caps.a[j, 2] + fa[f, i, 3]
                pb = fa[f, i, 0] * caps.b[j, 0] + fa[f, i, 1] * caps.b[j, 1]
                pb += fa[f, i, 2] * caps.b[j, 2] + fa[f, i, 3]
                rbox[j, 0, i] = min(pa, pb) - grow
                rbox[j, 1, i] = max(pa, pb) + grow
            # apart from every part under one of its models: out of this step's check
            margin = np.inf
            for p in range(np_):
                part = -np.inf
                for mi in (2, 1, 0):
                    if hi[2 + 2 * np_ + 3 * p + mi] and (avail >> mi) & 1:
                        box = 20 * nj + 6 * (mi * np_ + p)
                        part = max(part, _box_gap(hw, box, rbox[j, 0], rbox[j, 1]))
                        if part > 0.0:
                            break
                margin = min(margin, part)
            use[j] = not margin > 0.0
            if use[j]:
                near = True
                ra[j, 0], ra[j, 1], ra[j, 2], rb[j, 0], rb[j, 1], rb[j, 2], rr[j] = swept_link(
                    fa, fb, caps, j, d, pre
                )
                for i in range(3):
                    rbox[j, 0, i] = min(ra[j, i], rb[j, i]) - rr[j]
                    rbox[j, 1, i] = max(ra[j, i], rb[j, i]) + rr[j]
            else:
                far = min(far, margin)
        g = far
        if near:
            g = min(g, _interval_gap(ra, rb, rr, use, rbox, hf, hi, hw, prm, avail))
            if not (g == g):
                return COLLISION, np.nan
        minc = min(minc, g)
        fa, fb = fb, fa
        q_a, q_b, q_c = q_b, q_c, q_a
    if minc > 0.0:
        return OK, minc
    return COLLISION, minc


# ------------------------------------------------------------------------------ one call


@jit
def verify_kernel(x, v, u, q0, pos, vel, rows, hf, hi, hw, rf, ri, work, prm, age, diff_dt):
    """Status, clearance and stop inputs of one plan (module docstring)."""
    empty = np.zeros((0, 3))
    status, inputs, xs, vs = task_plan(x, v, u, prm)
    if status != OK:
        return status, -np.inf, empty
    stop = inputs[1:]
    if v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0 and u[0] == 0.0 and u[1] == 0.0 and u[2] == 0.0:
        return OK, np.inf, stop  # the plan never moves: safe by definition
    if not (age >= -1e-9 and age <= BIG):
        return INVALID, -np.inf, empty
    if age < 0.0:
        age = 0.0
    if prm[P_ROBOT] == 0.0:
        ra, rb, rr = ee_capsules(xs, vs, inputs, prm[P_EE_R], prm[P_DT], prm[P_SETTLE])
        status, clearance = human_check(
            ra, rb, rr, pos, vel, rows, hf, hi, hw, prm, age, diff_dt, inputs.shape[0]
        )
        return status, clearance, stop
    for i in range(q0.shape[0]):
        if not (abs(q0[i]) <= BIG):
            return INVALID, -np.inf, empty
    status, clearance = links_check(
        q0, xs, pos, vel, rows, hf, hi, hw, rf, ri, work, prm, age, diff_dt
    )
    return status, clearance, stop
