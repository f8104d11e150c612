"""Formal verification of one short-term plan (paper Sec. II, III-B): the hot path of the shield.

The short-term plan from the robot EE state ``(x, v)`` at env time ``now`` is the proposed constant
acceleration ``u`` for one control step, then the fail-safe stop
(:func:`~safeshield_env.shield.plan.fail_safe_stop`) from the resulting state. Step ``k`` of the
plan (``k = 0`` the proposal) is one interval of constant acceleration; counted from the
measurement's stamp it is ``[now - stamp + k dt, now - stamp + (k + 1) dt]``. The plan is verified
iff, for every step, the robot's Prop.-1 capsule is disjoint from every human body-part capsule of
the same interval (reachable occupancy). After the stop the robot is at rest, which is safe by
definition (Def. 2), so nothing after it is checked; a plan that never moves (``v = 0``,
``u = 0``) is verified without looking at the human.

:meth:`Verifier.verify` runs one compiled kernel (numba, cached on disk; plain Python where numba is
missing) that mirrors the numpy reference :meth:`Verifier.explain` built from
:mod:`safeshield_env.shield.occupancy`, :mod:`safeshield_env.shield.plan` and
:mod:`safeshield_env.geometry`; the tests check that both agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from safeshield_env.geometry import PARALLEL_EPS, POINT_EPS2, Capsule
from safeshield_env.human.sensor import Measurement
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.plan import MAX_STOP_STEPS, fail_safe_stop, plan_capsules, rollout

try:
    import numba

    # error_model="numpy": x/0 gives inf/nan instead of raising, as in the numpy reference.
    _jit = numba.njit(cache=True, nogil=True, error_model="numpy")
except ImportError:  # pragma: no cover - numba is a declared dependency; this keeps it optional

    def _jit(func: Any) -> Any:
        return func


#: Verdict reasons by kernel status code.
REASONS: tuple[str, ...] = ("verified", "collision", "invalid_input", "human_unknown", "no_stop")
_OK, _COLLISION, _INVALID, _UNKNOWN, _NO_STOP = range(5)
#: Magnitude (m, m/s, s) above which a state, a keypoint or an age counts as corrupt.
BIG = 1e6
_EMPTY = np.zeros((0, 3))
_EMPTY.flags.writeable = False


@dataclass(slots=True, eq=False)
class Verdict:
    """Result of :meth:`Verifier.verify`. ``bool(verdict)`` is ``verdict.verified``.

    Attributes
    ----------
    verified : bool
        Whether the plan (proposal, then its stop) is formally safe.
    stop_inputs : ndarray, shape (m, 3)
        The plan's fail-safe stop, to execute after the proposal, one row per control step
        (empty when the plan ends at rest, or when not verified because of bad input).
    clearance : float
        Smallest gap (m) between the robot capsule and a human capsule over the checked steps:
        ``> 0`` iff verified by geometry; ``inf`` when nothing moves; ``-inf`` for an unknown
        human or an invalid input. Diagnostics only.
    reason : str
        One of :data:`REASONS`: ``verified``, ``collision`` (capsules not disjoint),
        ``invalid_input`` (non-finite or too large state/proposal, or a measurement from the
        future), ``human_unknown`` (no measurement, NaN keypoints, malformed arrays),
        ``no_stop`` (stop longer than ``max_stop_steps``).
    """

    verified: bool
    stop_inputs: np.ndarray
    clearance: float
    reason: str

    def __bool__(self) -> bool:
        return self.verified


@dataclass(frozen=True, eq=False)
class PlanCheck:
    """Everything :meth:`Verifier.explain` computed for one plan (numpy reference, diagnostics).

    Attributes
    ----------
    verified : bool
        Same decision as :meth:`Verifier.verify`.
    inputs : ndarray, shape (K, 3)
        The proposal followed by the stop inputs.
    positions, velocities : ndarray, shape (K + 1, 3)
        Plan states at the step boundaries.
    intervals : ndarray, shape (K, 2)
        Each step's ``[ta, tb]``, counted from the measurement's stamp.
    robot : Capsule
        Robot capsules, batch (K,).
    human : Capsule
        Human part capsules, batch (K, P) (parts in ``Verifier.parts`` order).
    clearance : ndarray, shape (K, P)
        Gap per step and part (``inf`` for steps where the robot is at rest).
    """

    verified: bool
    inputs: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    intervals: np.ndarray
    robot: Capsule
    human: Capsule
    clearance: np.ndarray


@_jit
def _clip01(z: float) -> float:
    if z < 0.0:
        return 0.0
    if z > 1.0:
        return 1.0
    return z


@_jit
def _norm3(x: float, y: float, z: float) -> float:
    """Euclidean norm without underflow: |u| = 1e-200 is tiny, not 0 (which would mean rest)."""
    m = max(abs(x), abs(y), abs(z))
    if m == 0.0 or m > 1e150:
        return math.sqrt(x * x + y * y + z * z)
    x, y, z = x / m, y / m, z / m
    return m * math.sqrt(x * x + y * y + z * z)


@_jit
def _seg_dist(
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


@_jit
def _verify_kernel(x, v, u, pos, vel, rows, acc, pj, infl, prm, age, diff_dt):  # noqa: C901
    """Status, min clearance and stop inputs of one plan; mirrors Verifier.explain."""
    dt = prm[0]
    a_brake = prm[1]
    ee_r = prm[2]
    dy = prm[3]
    dv_fixed = prm[4]  # < 0: auto
    u_lim = prm[5]
    max_steps = int(prm[6])
    point_eps2 = prm[7]
    parallel_eps = prm[8]
    empty = np.zeros((0, 3))
    for k in range(3):
        if not (abs(x[k]) <= BIG and abs(v[k]) <= BIG and abs(u[k]) <= BIG):
            return _INVALID, -np.inf, empty
    un = _norm3(u[0], u[1], u[2])
    if un > u_lim:
        return _INVALID, -np.inf, empty
    if v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0 and u[0] == 0.0 and u[1] == 0.0 and u[2] == 0.0:
        return _OK, np.inf, empty  # the plan never moves: safe by definition
    if not (age >= -1e-9 and age <= BIG):
        return _INVALID, -np.inf, empty
    if age < 0.0:
        age = 0.0

    # Step 0 under u, then count the stop steps as occupancy.stop_steps does.
    h2 = 0.5 * dt * dt
    x1x = x[0] + v[0] * dt + u[0] * h2
    x1y = x[1] + v[1] * dt + u[1] * h2
    x1z = x[2] + v[2] * dt + u[2] * h2
    v1x = v[0] + u[0] * dt
    v1y = v[1] + u[1] * dt
    v1z = v[2] + u[2] * dt
    sp = _norm3(v1x, v1y, v1z)
    step = a_brake * dt
    m = 0
    ex, ey, ez = 0.0, 0.0, 0.0
    if sp > 0.0:
        q = sp / step
        if not (q <= max_steps):
            return _NO_STOP, -np.inf, empty
        m = max(1, int(math.ceil(q * (1.0 - 1e-12))))
        if m > max_steps:
            return _NO_STOP, -np.inf, empty
        ex, ey, ez = v1x / sp, v1y / sp, v1z / sp

    # Human joints: measured state and per-joint velocity bound.
    nj = rows.shape[0]
    y = np.empty((nj, 3))
    w = np.empty((nj, 3))
    dv = np.empty(nj)
    auto_ok = diff_dt > 0.0 and diff_dt <= BIG
    for j in range(nj):
        r = rows[j]
        for k in range(3):
            y[j, k] = pos[r, k]
            w[j, k] = vel[r, k]
            if not (abs(y[j, k]) <= BIG and abs(w[j, k]) <= BIG):
                return _UNKNOWN, -np.inf, empty
        if dv_fixed >= 0.0:
            dv[j] = dv_fixed
        elif auto_ok:
            dv[j] = 2.0 * dy / diff_dt + 0.5 * acc[j] * diff_dt
        else:
            return _UNKNOWN, -np.inf, empty

    stop = np.empty((m, 3))
    cen = np.empty((nj, 3))
    rad = np.empty(nj)
    minc = np.inf
    bad = False
    # Robot segment of the current step: [p, q], radius rr.
    px, py, pz = x[0], x[1], x[2]
    qx, qy, qz = x1x, x1y, x1z
    rr = ee_r + un * dt * dt / 8.0
    dist = 0.0  # distance travelled along e during the stop
    for k in range(m + 1):
        if k > 0:
            spd = sp - (k - 1) * step
            alpha = a_brake if k < m else min(spd / dt, a_brake)
            nd = dist + spd * dt - alpha * h2
            px, py, pz = x1x + ex * dist, x1y + ey * dist, x1z + ez * dist
            qx, qy, qz = x1x + ex * nd, x1y + ey * nd, x1z + ez * nd
            rr = ee_r + alpha * dt * dt / 8.0
            dist = nd
            stop[k - 1, 0] = -alpha * ex
            stop[k - 1, 1] = -alpha * ey
            stop[k - 1, 2] = -alpha * ez
        ta = age + k * dt
        tb = ta + dt
        for j in range(nj):
            # Smallest sphere enclosing the reachable balls at ta and tb (occupancy.interval_ball).
            ra = dy + dv[j] * ta + 0.5 * acc[j] * ta * ta
            rb = dy + dv[j] * tb + 0.5 * acc[j] * tb * tb
            ax_, ay_, az_ = y[j, 0] + w[j, 0] * ta, y[j, 1] + w[j, 1] * ta, y[j, 2] + w[j, 2] * ta
            bx_, by_, bz_ = y[j, 0] + w[j, 0] * tb, y[j, 1] + w[j, 1] * tb, y[j, 2] + w[j, 2] * tb
            gx, gy, gz = bx_ - ax_, by_ - ay_, bz_ - az_
            d = math.sqrt(gx * gx + gy * gy + gz * gz)
            if d + ra <= rb:
                cen[j, 0], cen[j, 1], cen[j, 2], rad[j] = bx_, by_, bz_, rb
            elif d + rb <= ra:
                cen[j, 0], cen[j, 1], cen[j, 2], rad[j] = ax_, ay_, az_, ra
            else:
                big = 0.5 * (d + ra + rb)
                fr = (big - ra) / d
                cen[j, 0], cen[j, 1], cen[j, 2] = ax_ + gx * fr, ay_ + gy * fr, az_ + gz * fr
                rad[j] = big
        for p in range(pj.shape[0]):
            i0 = pj[p, 0]
            i1 = pj[p, 1]
            hr = max(rad[i0], rad[i1]) + infl[p]
            dd = _seg_dist(
                px, py, pz, qx, qy, qz,
                cen[i0, 0], cen[i0, 1], cen[i0, 2], cen[i1, 0], cen[i1, 1], cen[i1, 2],
                point_eps2, parallel_eps,
            )  # fmt: skip
            c = dd - rr - hr
            if c != c:
                bad = True
            elif c < minc:
                minc = c
    if bad:
        return _COLLISION, np.nan, stop
    if minc > 0.0:
        return _OK, minc, stop
    return _COLLISION, minc, stop


def _vec3(z: Any) -> np.ndarray:
    a = np.asarray(z, dtype=np.float64)
    if a.shape != (3,):
        a = a.reshape(3)
    if not a.flags.c_contiguous:
        a = np.ascontiguousarray(a)
    return a


def _f64(a: Any) -> np.ndarray:
    if type(a) is not np.ndarray or a.dtype != np.float64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.float64)
    return a


class Verifier:
    """Verifies short-term plans against the human's reachable occupancy (formal shield core).

    Parameters
    ----------
    config : ShieldConfig
        Human model (``arm`` or ``body``), error bounds, accelerations, inflations, EE radius.
    dt : float
        Control period, s (> 0): the length of every plan step.
    a_brake : float
        Braking deceleration of the fail-safe stop, m/s^2 (> 0, at most ``a_max``).
    a_max : float, optional
        Largest admissible Euclidean norm of a proposal, m/s^2; larger ones (beyond a relative
        tolerance ``tol``) are not verified. Default: no limit. With a per-axis box limit
        ``a_lim`` pass ``sqrt(3) * a_lim``.
    tol : float
        Relative tolerance on ``a_max`` (rounding in the caller's scaling).
    max_stop_steps : int
        Plans whose stop would take longer are not verified (``reason="no_stop"``).

    Notes
    -----
    One :meth:`verify` per env step. The wrapper executes ``u`` when verified and keeps
    ``verdict.stop_inputs`` as the current fail-safe (row ``i`` is the input of the ``i``-th step
    after ``u``); otherwise it executes the next row of the fail-safe kept earlier. The verifier
    keeps no state between calls besides caches, so calls are independent.

    Why a verified plan is safe, given the model's assumptions (every measured keypoint within
    ``dy`` of the truth, its velocity within ``dv``, its acceleration at most ``a`` of its class;
    the EE following the double integrator within the margin included in ``ee_radius``):

    1. at ``t`` s after the stamp each true keypoint lies in its reachable ball;
    2. over a step's interval it lies in the interval sphere (convexity, see
       :func:`~safeshield_env.shield.occupancy.interval_ball`);
    3. the segment between two true joints lies in the convex hull of their spheres, inside the
       part capsule; inflated, the part's surface stays inside the inflated capsule;
    4. the EE sphere stays inside its step's Prop.-1 capsule;
    5. disjoint capsules for every step of the same interval mean no contact while moving, and
       the plan ends at rest (Def. 2).

    So the wrapper must verify the input the env will actually execute (after any saturation),
    pass ``now`` and the stamps on one clock, and keep ``dy`` at least the sensor's noise radius.
    Distances are exact to rounding (~1e-15 of the lengths, also for near-parallel segments).
    """

    def __init__(
        self,
        config: ShieldConfig,
        dt: float,
        a_brake: float,
        a_max: float | None = None,
        *,
        tol: float = 1e-6,
        max_stop_steps: int = MAX_STOP_STEPS,
    ):
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if not (math.isfinite(a_brake) and a_brake > 0):
            raise ValueError(f"a_brake must be a finite number > 0, got {a_brake!r}")
        lim = math.inf if a_max is None else float(a_max)
        if not (lim > 0) or math.isnan(lim):
            raise ValueError(f"a_max must be > 0, got {a_max!r}")
        if a_brake > lim * (1.0 + tol):
            raise ValueError(f"a_brake ({a_brake}) exceeds the robot's a_max ({a_max})")
        if int(max_stop_steps) < 1:
            raise ValueError(f"max_stop_steps must be >= 1, got {max_stop_steps!r}")
        self.config = config
        self.dt = float(dt)
        self.a_brake = float(a_brake)
        self.a_max = lim
        self.tol = float(tol)
        self.max_stop_steps = int(max_stop_steps)
        self.reachable = HumanOccupancy(config, "reachable")
        self.expected = HumanOccupancy(config, "expected")
        #: Names of the protected body parts, the order of the parts axis of occupancies.
        self.parts: tuple[str, ...] = tuple(p.name for p in config.parts)
        dv = -1.0 if config.dv == "auto" else float(config.dv)
        self._prm = np.array(
            [self.dt, self.a_brake, config.ee_radius, config.dy, dv,
             lim * (1.0 + self.tol), float(self.max_stop_steps), POINT_EPS2, PARALLEL_EPS],
        )  # fmt: skip
        self._acc = np.ascontiguousarray(self.reachable.accel, dtype=np.float64)
        self._pj = np.ascontiguousarray(self.reachable.part_joints, dtype=np.int64)
        self._infl = np.ascontiguousarray(self.reachable.part_inflation, dtype=np.float64)
        nj = len(self.reachable.joints)
        self._none_rows = np.zeros(nj, dtype=np.int64)
        self._none_pos = np.full((1, 3), np.nan)
        self._names: tuple[str, ...] | None = None
        self._rows = self._none_rows

    # ---------------------------------------------------------------- hot path

    def verify(
        self,
        x: Any,
        v: Any,
        u: Any,
        measurement: Measurement | None,
        now: float,
    ) -> Verdict:
        """Verify the plan "``u`` for one step from ``(x, v)`` at ``now``, then the fail-safe stop".

        Parameters
        ----------
        x, v : array_like, shape (3,)
            Robot EE position (m) and velocity (m/s) at env time ``now``.
        u : array_like, shape (3,)
            Proposed EE acceleration (m/s^2), constant over the next ``dt``.
        measurement : Measurement or None
            Latest human measurement (None: human unknown).
        now : float
            Env time, s; the measurement's age is ``now - measurement.stamp``.

        Returns
        -------
        Verdict
            Never raises for bad numbers: NaN/inf/huge inputs, proposals beyond ``a_max``, NaN
            keypoints and missing measurements give ``verified=False`` with a reason.

        Raises
        ------
        ConfigError
            If the measurement lacks a keypoint the configured model needs (a setup error).
        """
        try:
            xa = _vec3(x)
            va = _vec3(v)
            ua = _vec3(u)
            now = float(now)
        except (TypeError, ValueError):
            return Verdict(False, _EMPTY, -math.inf, "invalid_input")
        if measurement is None:
            pos = vel = self._none_pos
            rows = self._none_rows
            age, diff_dt = 0.0, 1.0
        else:
            names = measurement.names
            if names is not self._names:
                self._rows = self.reachable.rows(tuple(names))
                self._names = names
            rows = self._rows
            try:
                pos = _f64(measurement.pos)
                vel = _f64(measurement.vel)
                age = now - float(measurement.stamp)
                diff_dt = float(measurement.diff_dt)
            except (TypeError, ValueError):
                pos = vel = self._none_pos
                rows = self._none_rows
                age, diff_dt = 0.0, 1.0
            else:
                n = len(names)
                if pos.shape != (n, 3) or vel.shape != (n, 3):
                    pos = vel = self._none_pos
                    rows = self._none_rows
        status, clearance, stop = _verify_kernel(
            xa, va, ua, pos, vel, rows, self._acc, self._pj, self._infl, self._prm, age, diff_dt
        )
        return Verdict(status == _OK, stop, clearance, REASONS[status])

    # ---------------------------------------------------------------- occupancy access

    def reachable_occupancy(self, measurement: Measurement, ta: Any, tb: Any) -> Capsule:
        """Reachable body-part capsules over ``[ta, tb]`` s after ``measurement.stamp``.

        ``ta``, ``tb`` broadcast to a batch shape ``S``; the result has batch ``S + (P,)`` with the
        parts in :attr:`parts` order. Unknown (NaN) keypoints give radius ``inf`` everywhere.
        """
        return self.reachable.capsules(measurement, ta, tb)

    def expected_occupancy(self, measurement: Measurement, ta: Any, tb: Any) -> Capsule:
        """Expected body-part capsules (expected accelerations) for planning around the human.

        Same conventions as :meth:`reachable_occupancy`: times counted from the measurement's
        stamp (for env times ``t0 <= t1`` pass ``ta = t0 - stamp``, ``tb = t1 - stamp``), batch
        ``S + (P,)``. Use :meth:`~safeshield_env.geometry.Capsule.distance_to_points` or
        :func:`~safeshield_env.geometry.capsule_clearance` against the robot's EE sphere
        (``config.ee_radius``) to find predicted conflicts. ``dv: auto`` uses the expected
        accelerations in the velocity-error bound.
        """
        return self.expected.capsules(measurement, ta, tb)

    # ---------------------------------------------------------------- reference / diagnostics

    def plan_inputs(self, x: Any, v: Any, u: Any) -> np.ndarray:
        """The plan's inputs (K, 3): ``u`` then :func:`fail_safe_stop` from the state after it."""
        va = _vec3(v)
        ua = _vec3(u)
        v1 = va + ua * self.dt
        stop = fail_safe_stop(v1, self.a_brake, self.dt, self.max_stop_steps)
        return np.vstack([ua[None, :], stop])

    def explain(self, x: Any, v: Any, u: Any, measurement: Measurement, now: float) -> PlanCheck:
        """The whole verification in plain numpy (slow): plan, capsules and gaps per step and part.

        Meant for debugging, plotting and testing :meth:`verify`, which reaches the same decision.
        Raises ValueError on invalid inputs instead of returning a verdict.
        """
        xa, va, ua = _vec3(x), _vec3(v), _vec3(u)
        if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(va)) and np.all(np.isfinite(ua))):
            raise ValueError("non-finite state or proposal")
        if np.linalg.norm(ua) > self.a_max * (1.0 + self.tol):
            raise ValueError(f"|u| = {np.linalg.norm(ua)} exceeds a_max = {self.a_max}")
        age = float(now) - float(measurement.stamp)
        if not (-1e-9 <= age <= BIG):
            raise ValueError(f"measurement age {age} s is negative or absurd")
        age = max(age, 0.0)
        inputs = self.plan_inputs(xa, va, ua)
        k = np.arange(len(inputs))
        intervals = np.stack([age + k * self.dt, age + (k + 1) * self.dt], axis=1)
        positions, velocities = rollout(xa, va, inputs, self.dt)
        robot = plan_capsules(xa, va, inputs, self.dt, self.config.ee_radius)
        human = self.reachable.capsules(measurement, intervals[:, 0], intervals[:, 1])
        clearance = robot[:, None].clearance(human)
        moving = ~(np.all(velocities[:-1] == 0, axis=1) & np.all(inputs == 0, axis=1))
        clearance = np.where(moving[:, None], clearance, np.inf)
        verified = bool(np.all(clearance > 0))
        return PlanCheck(
            verified, inputs, positions, velocities, intervals, robot, human, clearance
        )

    def warmup(self) -> None:
        """Compile (or load from the on-disk cache) the kernel now rather than on first use."""
        nj = len(self._none_rows)
        pos = np.zeros((nj, 3))
        _verify_kernel(
            np.zeros(3), np.full(3, 0.1), np.zeros(3), pos, pos, np.arange(nj, dtype=np.int64),
            self._acc, self._pj, self._infl, self._prm, 0.0, 1.0,
        )  # fmt: skip
