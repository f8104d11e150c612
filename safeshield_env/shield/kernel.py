"""The verifier's compiled core: one call per env step checks one short-term plan.

:func:`verify_kernel` mirrors the numpy reference :meth:`Verifier.explain
<safeshield_env.shield.verifier.Verifier.explain>`, built from :mod:`safeshield_env.shield.plan`,
:mod:`safeshield_env.shield.occupancy` and :meth:`RobotModel.predict_plan
<safeshield_env.robot.model.RobotModel.predict_plan>`; the tests check that both agree.

Steps of a call:

1. the plan in task space: the proposal ``u`` for one step from the commanded EE state
   ``(x, v)``, then the fail-safe stop, integrated exactly as the env's double integrator does
   (same formula and operation order, the same snap of round-off speeds to rest), so the
   commanded positions the env will hand its controller are reproduced bit for bit;
2. the robot's occupancy per step: the Prop. 1 capsule of the EE ball (``robot_model: ee``), or
   (``links``) the joints the shared controller reaches after each step
   (:func:`~safeshield_env.robot.plan.predict_plan`, the env's own controller code) and every
   link's enclosure over each step's straight joint path;
3. the human's occupancy per step and model, and the check: a part is avoided in a step when
   every robot capsule misses the part's capsule of at least one of its models.

All arguments are plain arrays (numba's dispatcher costs about 0.2 us per argument, a
NamedTuple more): the robot's arrays are packed once by :func:`pack_robot` and unpacked here as
views.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from safeshield_env.geometry import PARALLEL_EPS, POINT_EPS2
from safeshield_env.robot.command import REST_SPEED
from safeshield_env.robot.controller import ControllerParams
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.plan import predict_plan
from safeshield_env.robot.swept import CapsuleArrays

try:
    import numba

    # error_model="numpy": x/0 gives inf/nan instead of raising, as in the numpy reference.
    jit = numba.njit(cache=True, nogil=True, error_model="numpy")
except ImportError:  # pragma: no cover - numba is a declared dependency; this keeps it optional

    def jit(func: Any) -> Any:
        return func


#: Verdict reasons by kernel status code.
REASONS: tuple[str, ...] = ("verified", "collision", "invalid_input", "human_unknown", "no_stop")
OK, COLLISION, INVALID, UNKNOWN, NO_STOP = range(5)
#: Magnitude (m, m/s, s) above which a state, a keypoint or an age counts as corrupt.
BIG = 1e6
#: Robot occupancy models (``ShieldConfig.robot_model``), by kernel code.
ROBOT_CODES: dict[str, int] = {"ee": 0, "links": 1}
#: Indices of the scalar parameters in ``prm``.
P_DT, P_BRAKE, P_EE_R, P_DY, P_DV, P_ULIM, P_MAXSTEPS, P_EPS2, P_PAR, P_ROBOT, P_EXACT = range(11)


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
    :func:`~safeshield_env.shield.plan.stop_steps`) at ``a_brake`` along ``-v1 / |v1|``, the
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
def ee_capsules(xs, vs, inputs, ee_r, dt):
    """Prop. 1 capsules (K, 1) of the EE ball of radius ``ee_r`` over each plan step."""
    k_steps = inputs.shape[0]
    ra = np.empty((k_steps, 1, 3))
    rb = np.empty((k_steps, 1, 3))
    rr = np.empty((k_steps, 1))
    for k in range(k_steps):
        for i in range(3):
            ra[k, 0, i] = xs[k, i]
            rb[k, 0, i] = xs[k + 1, i]
        un = _norm3(inputs[k, 0], inputs[k, 1], inputs[k, 2])
        rr[k, 0] = ee_r + un * dt * dt / 8.0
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
    """Scratch for :func:`verify_kernel` (controller and swept-volume frames), allocated once."""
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


@jit
def link_capsules(q0, xs, rf, ri, work):
    """Joints (K, n) after each plan step and every link's enclosure (K, m) per step."""
    params, caps, scratch, n, m = _unpack(rf, ri, work)
    k_steps = xs.shape[0] - 1
    qs = np.empty((k_steps, n))
    ra = np.empty((k_steps, m, 3))
    rb = np.empty((k_steps, m, 3))
    rr = np.empty((k_steps, m))
    predict_plan(q0, xs[1:], params, caps, scratch, qs, ra, rb, rr)
    return qs, ra, rb, rr


# ------------------------------------------------------------------------------ the human


@jit
def human_check(  # noqa: C901
    ra, rb, rr, pos, vel, rows, acc, spd, pj, infl, pm, prm, age, diff_dt
):
    """Status and clearance of robot capsules ``(ra, rb, rr)`` (K, L) against the human.

    Per step ``k`` (``[age + k dt, age + (k + 1) dt]`` after the measurement's stamp), per
    model used, every joint's interval sphere (:mod:`~safeshield_env.shield.occupancy`); per
    part, the largest over its models (``pm``) of the smallest gap to any robot capsule. The
    clearance is the smallest of these. With ``prm[P_EXACT]`` every gap is computed, so it is
    exact; without, a part is left as soon as one of its models avoids it and a part's capsule
    whose box is apart from the robot's counts with the boxes' separation: the clearance is
    then exact when the plan is not verified (every model of a part it hits is computed) and a
    lower bound (> 0) when it is.
    """
    dt = prm[P_DT]
    dy = prm[P_DY]
    dv_fixed = prm[P_DV]  # < 0: auto
    point_eps2 = prm[P_EPS2]
    parallel_eps = prm[P_PAR]
    k_steps, nl = rr.shape[0], rr.shape[1]
    nj = rows.shape[0]
    np_ = pj.shape[0]
    # which models are used, and whether the velocity estimate is needed and usable
    used = np.zeros(3, dtype=np.bool_)
    for p in range(np_):
        for mi in range(3):
            if pm[p, mi]:
                used[mi] = True
    y = np.empty((nj, 3))
    w = np.empty((nj, 3))
    dv = np.empty(nj)
    vel_ok = True
    for j in range(nj):
        r = rows[j]
        for i in range(3):
            y[j, i] = pos[r, i]
            w[j, i] = vel[r, i]
            if not (abs(y[j, i]) <= BIG):
                return UNKNOWN, -np.inf
            if not (abs(w[j, i]) <= BIG):
                vel_ok = False
        if dv_fixed >= 0.0:
            dv[j] = dv_fixed
        elif diff_dt > 0.0 and diff_dt <= BIG:
            dv[j] = 2.0 * dy / diff_dt + 0.5 * acc[j] * diff_dt
        else:
            vel_ok = False
    # a model that needs the velocity estimate is "everything" without one
    avail = np.zeros(3, dtype=np.bool_)
    avail[0] = used[0] and vel_ok
    avail[1] = used[1]
    avail[2] = used[2] and vel_ok
    for p in range(np_):
        ok = False
        for mi in range(3):
            if pm[p, mi] and avail[mi]:
                ok = True
        if not ok:
            return UNKNOWN, -np.inf
    s0 = np.empty(nj)  # the combined model's largest start speed
    for j in range(nj):
        s0[j] = min(_norm3(w[j, 0], w[j, 1], w[j, 2]) + dv[j], spd[j]) if vel_ok else spd[j]
    exact = prm[P_EXACT] != 0.0
    cen = np.empty((3, nj, 3))
    rad = np.empty((3, nj))
    lo = np.empty(3)
    hi = np.empty(3)
    minc = np.inf
    for k in range(k_steps):
        ta = age + k * dt
        tb = ta + dt
        # the robot's bounding box over this step
        for i in range(3):
            lo[i], hi[i] = np.inf, -np.inf
        for link in range(nl):
            for i in range(3):
                lo[i] = min(lo[i], ra[k, link, i] - rr[k, link], rb[k, link, i] - rr[k, link])
                hi[i] = max(hi[i], ra[k, link, i] + rr[k, link], rb[k, link, i] + rr[k, link])
        for j in range(nj):
            if avail[0]:
                # smallest sphere enclosing the balls at ta and tb (occupancy.interval_ball)
                r_a = dy + dv[j] * ta + 0.5 * acc[j] * ta * ta
                r_b = dy + dv[j] * tb + 0.5 * acc[j] * tb * tb
                ax_ = y[j, 0] + w[j, 0] * ta
                ay_ = y[j, 1] + w[j, 1] * ta
                az_ = y[j, 2] + w[j, 2] * ta
                bx_ = y[j, 0] + w[j, 0] * tb
                by_ = y[j, 1] + w[j, 1] * tb
                bz_ = y[j, 2] + w[j, 2] * tb
                gx, gy, gz = bx_ - ax_, by_ - ay_, bz_ - az_
                d = math.sqrt(gx * gx + gy * gy + gz * gz)
                if d + r_a <= r_b:
                    cen[0, j, 0], cen[0, j, 1], cen[0, j, 2], rad[0, j] = bx_, by_, bz_, r_b
                elif d + r_b <= r_a:
                    cen[0, j, 0], cen[0, j, 1], cen[0, j, 2], rad[0, j] = ax_, ay_, az_, r_a
                else:
                    big = 0.5 * (d + r_a + r_b)
                    fr = (big - r_a) / d
                    cen[0, j, 0] = ax_ + gx * fr
                    cen[0, j, 1] = ay_ + gy * fr
                    cen[0, j, 2] = az_ + gz * fr
                    rad[0, j] = big
            if avail[1]:  # velocity: B(y0, dy + v_max tb)
                cen[1, j, 0], cen[1, j, 1], cen[1, j, 2] = y[j, 0], y[j, 1], y[j, 2]
                rad[1, j] = dy + spd[j] * tb
            if avail[2]:  # combined: B(y0, dy + D(tb)), occupancy.combined_distance
                t_star = (spd[j] - s0[j]) / acc[j] if acc[j] > 0.0 else np.inf
                ramp = min(tb, t_star)
                dist = s0[j] * ramp + 0.5 * acc[j] * ramp * ramp + spd[j] * max(tb - t_star, 0.0)
                cen[2, j, 0], cen[2, j, 1], cen[2, j, 2] = y[j, 0], y[j, 1], y[j, 2]
                rad[2, j] = dy + dist
        for p in range(np_):
            i0 = pj[p, 0]
            i1 = pj[p, 1]
            best = -np.inf
            for mi in range(3):
                if not (pm[p, mi] and avail[mi]):
                    continue
                hr = max(rad[mi, i0], rad[mi, i1]) + infl[p]
                c0x, c0y, c0z = cen[mi, i0, 0], cen[mi, i0, 1], cen[mi, i0, 2]
                c1x, c1y, c1z = cen[mi, i1, 0], cen[mi, i1, 1], cen[mi, i1, 2]
                # separation of the part capsule's box from the robot's: a lower bound of
                # every gap, and enough when positive
                sep = 0.0
                for i in range(3):
                    c0 = (c0x, c0y, c0z)[i]
                    c1 = (c1x, c1y, c1z)[i]
                    plo = min(c0, c1) - hr
                    phi = max(c0, c1) + hr
                    s = max(plo - hi[i], lo[i] - phi)
                    if s > sep:
                        sep = s
                if sep > 0.0 and not exact:
                    g = sep
                else:
                    g = np.inf
                    for link in range(nl):
                        dd = seg_dist(
                            ra[k, link, 0], ra[k, link, 1], ra[k, link, 2],
                            rb[k, link, 0], rb[k, link, 1], rb[k, link, 2],
                            c0x, c0y, c0z, c1x, c1y, c1z, point_eps2, parallel_eps,
                        )  # fmt: skip
                        c = dd - rr[k, link] - hr
                        if not (c == c):  # NaN: not verified
                            return COLLISION, np.nan
                        if c < g:
                            g = c
                if g > best:
                    best = g
                if best > 0.0 and not exact:
                    break  # the part is avoided
            if best < minc:
                minc = best
    if minc > 0.0:
        return OK, minc
    return COLLISION, minc


# ------------------------------------------------------------------------------ one call


@jit
def verify_kernel(x, v, u, q0, pos, vel, rows, acc, spd, pj, infl, pm, rf, ri, work, prm, age,
                  diff_dt):  # fmt: skip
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
        ra, rb, rr = ee_capsules(xs, vs, inputs, prm[P_EE_R], prm[P_DT])
    else:
        for i in range(q0.shape[0]):
            if not (abs(q0[i]) <= BIG):
                return INVALID, -np.inf, empty
        _, ra, rb, rr = link_capsules(q0, xs, rf, ri, work)
    status, clearance = human_check(
        ra, rb, rr, pos, vel, rows, acc, spd, pj, infl, pm, prm, age, diff_dt
    )
    return status, clearance, stop
