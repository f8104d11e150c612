"""Replanning around the human: the paper's via-points (C2) and ours (C3), which plan outside the
region the shield would reject.

C2 (paper Sec. III-A end, Alg. 1 lines 10-11)
    At horizon steps 10 and 20 the predicted EE ball is checked against the human's *expected*
    occupancy; where it meets it, the point is moved along the normal of the arm's plane until it
    is just outside, and the MPC is solved again with those via-points. The via-point weight is
    derived from the plan itself ([`via_weight`][policies.replanning.via_weight]): ``c_x = f / (1 -
    f) S`` with ``S`` the plan's measured stiffness at a via step, so that a via-point moves the
    plan by the fraction ``f`` of the way asked (0.9 by default) whatever the units; the paper's
    ``c_x = 2e-3`` is inert in SI units (README).

C3 (ours, [`ShieldAwareReplanner`][policies.replanning.ShieldAwareReplanner])
    The shield rejects a plan when the robot's capsules over its short plan (one step and a
    stop: about 30-70 ms) meet the human's *reachable* sets over the same time. C3 plans so that
    it is not rejected. Speed scaling: the proposal is offered to the env's own shield
    (``check``, [`would_verify`][safeshield_env.shield.ShieldWrapper.would_verify]); if the shield
    would not take it, its component along the letter plane's normal, then the proposal scaled by
    1/2, 1/4, 1/8, and otherwise braking (at rest: waiting; only then the HSMM pauses), as in
    speed-and-separation monitoring. Without a shield to ask, ``_accepts`` checks the robot's
    hand (the link capsules of the last two chain frames, which the fixed EE orientation carries
    along with the EE: a simplification for link 6, which also turns a little) against the
    shield's sets interval by interval instead. Detours, within ``detour_window`` of a wait: at
    every ``steps``-th horizon step the human is extrapolated at its measured velocity (for at
    most ``lookahead`` s) and the shield's own sets over the plan duration the robot would then
    need are built around it (every model the shield uses; per part the smallest, since the
    shield accepts a capsule that misses any one of them). Predicted EE positions whose hand is
    inside are moved out along the plane's normal, away from the human (the letter keeps its
    shape in the plane: the pen is lifted towards the robot), within the workspace box and at
    most ``max_detour``; the MPC then tracks these via-points. Without the shield to ask, after
    ``max_hold`` s of waiting the planner stands aside for ``yield_time`` s.

Both are planning aids, not safety: the shield verifies whatever they propose.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from policies.mpc import TrackingMPC
from safeshield_env.config import require
from safeshield_env.geometry import Capsule
from safeshield_env.human.sensor import Measurement
from safeshield_env.jit import jit
from safeshield_env.robot.model import RobotModel
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.sets import OccupancySets, segment_distance

#: Replanning modes: C1 none, C2 the paper's, C3 ours.
MODES: tuple[str, ...] = ("none", "paper", "shield")


def via_weight(
    mpc: TrackingMPC,
    xi: np.ndarray,
    seq: np.ndarray,
    steps: tuple[int, ...],
    fraction: float = 0.9,
    probe: float = 0.03,
) -> float:
    """Via-point weight ``c_x`` that moves the plan by ``fraction`` of a requested offset.

    The MPC is linear-quadratic, so a via-point of weight ``c`` at step ``h`` pulls the plan's
    position there by ``c / (c + S_h)`` of the offset asked, ``S_h`` being the plan's stiffness
    at ``h`` (how much the tracking cost of all the other steps, through the dynamics, resists a
    local deviation; the HSMM's precisions set it). One probe solve per step with a known
    weight measures it: ``S_h = c (1 - f_0) / f_0``; the weight is then
    ``fraction / (1 - fraction)`` times the median ``S_h``. The probe offset is taken across the
    plan's velocity, where the tracking cost resists most.
    """
    require(0.0 < fraction < 1.0, "fraction", f"must be in (0, 1), got {fraction}")
    _, base, _ = mpc.solve(xi, seq)
    c_probe = 1e6
    stiff = []
    saved = mpc.c_x
    try:
        mpc.c_x = c_probe
        for h in steps:
            v = base[h, 3:]
            e = np.cross(v, [0.0, 0.0, 1.0]) if np.linalg.norm(v) > 1e-6 else np.array([0, 1.0, 0])
            e = e / np.linalg.norm(e)
            target = base[h, :3] + probe * e
            _, moved, _ = mpc.solve(xi, seq, via_points={h: (target, None)})
            f0 = float((moved[h, :3] - base[h, :3]) @ e) / probe
            if 0.0 < f0 < 1.0:
                stiff.append(c_probe * (1.0 - f0) / f0)
    finally:
        mpc.c_x = saved
    if not stiff:
        return saved
    return fraction / (1.0 - fraction) * float(np.median(stiff))


@dataclass(frozen=True)
class ShieldAwareConfig:
    """Parameters of [`ShieldAwareReplanner`][policies.replanning.ShieldAwareReplanner] (C3).

    Attributes
    ----------
    steps : int
        Every ``steps``-th horizon step is checked (and may get a via-point).
    margin : float
        Clearance (m) kept between the EE ball and the region the shield would reject.
    max_detour : float
        Longest move (m) of a via-point off the letter's plane; farther means no detour.
    lookahead : float
        Longest time (s) the human is extrapolated at its measured velocity.
    sensor_period : float
        Age (s) a measurement may have when the shield uses it (one sensor period).
    max_hold : float
        Longest wait (s) for the region to clear; then the proposal is passed on unchanged for
        ``yield_time`` s and the shield alone handles the human (as in C1), so that a person
        who stays in the way does not stop the task for good. Only without the shield's own
        check (``check``): with it the planner already waits exactly while the shield would
        reject, and a proposal passed on would only be replaced.
    detour_window : float or None
        Via-points are planned only within this time (s) after the planner last held the robot
        back (the way ahead was blocked); None: always. Detours where the robot could have
        gone on slow it down (measured in the README).
    yield_time : float
        How long (s) the planner stands aside after a wait of ``max_hold``.
    """

    steps: int = 4
    margin: float = 0.01
    max_detour: float = 0.16
    lookahead: float = 0.15
    sensor_period: float = 1.0 / 60.0
    max_hold: float = 2.0
    yield_time: float = 0.5
    detour_window: float | None = 0.25

    def __post_init__(self) -> None:
        require(self.steps >= 1, "steps", f"must be >= 1, got {self.steps}")
        require(self.margin >= 0, "margin", f"must be >= 0, got {self.margin}")
        require(self.max_detour >= 0, "max_detour", f"must be >= 0, got {self.max_detour}")
        require(self.lookahead >= 0, "lookahead", f"must be >= 0, got {self.lookahead}")
        require(self.max_hold >= 0, "max_hold", f"must be >= 0, got {self.max_hold}")
        require(self.yield_time >= 0, "yield_time", f"must be >= 0, got {self.yield_time}")
        require(
            self.detour_window is None or self.detour_window >= 0,
            "detour_window",
            f"must be >= 0 or null, got {self.detour_window}",
        )


class ShieldAwareReplanner:
    """C3: via-points and speed scaling that keep the EE ball out of what the shield rejects.

    Parameters
    ----------
    shield : ShieldConfig
        The shield's human model (its tracked-arm parts are used: the observation holds them).
    dt, a_brake : float
        Control period (s) and the fail-safe's braking deceleration (m/s^2).
    hand : Capsule
        The robot capsules that move with the EE, relative to the EE point (batch (L,)):
        [`hand_capsules`][policies.replanning.hand_capsules].
    workspace : (ndarray, ndarray)
        Box the commanded EE stays in.
    plane_normal : ndarray (3,)
        Normal of the letter's drawing plane.
    config : ShieldAwareConfig
        Steps, margins.
    check : callable, optional
        ``check(u) -> bool``: whether the shield would execute the EE input ``u`` (m/s^2) at
        the current state, e.g. [`would_verify`][safeshield_env.shield.ShieldWrapper.would_verify]
        of the env's own shield ([`policies.hsmm_mpc.HSMMMPCPolicy.from_env`][] passes it).
        The speed scaling then asks the shield itself; without it, it checks the hand against
        the region (``_accepts``), a more conservative stand-in.
    """

    def __init__(
        self,
        shield: ShieldConfig,
        dt: float,
        a_brake: float,
        hand: Capsule,
        workspace: tuple[np.ndarray, np.ndarray],
        plane_normal: np.ndarray,
        config: ShieldAwareConfig | None = None,
        check: Callable[[np.ndarray], bool] | None = None,
    ):
        self.config = config or ShieldAwareConfig()
        self.check = check
        # It plans from the observation, which holds person 0's tracked arm; the shield it asks
        # (``check``) protects every person.
        self.occ = HumanOccupancy(
            dataclasses.replace(shield, model="arm", people=("",)), "reachable"
        )
        self.dt, self.a_brake = float(dt), float(a_brake)
        self._ha = np.ascontiguousarray(hand.a, dtype=float)
        self._hb = np.ascontiguousarray(hand.b, dtype=float)
        self._hr = np.ascontiguousarray(hand.radius, dtype=float)
        self._sets = OccupancySets(self.occ)
        self.lo, self.hi = (np.asarray(b, dtype=float) for b in workspace)
        n = np.asarray(plane_normal, dtype=float)
        self.normal = n / np.linalg.norm(n)
        #: Whether the last ``limit_speed`` held the robot back (the HSMM then pauses).
        self.holding = False
        #: Via-points of the last step: ``{h: (original, moved)}`` EE positions, for plotting.
        self.last_via_points: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        #: Non-causal reference only: ``oracle(t_ahead)`` gives the measurements the sensor
        #: will take ``t_ahead`` (s, array) from now, from the recorded person's true future
        #: (``true_future``); the detours then plan around the region the shield will
        #: reject at each step instead of the human extrapolated at its measured velocity.
        self.oracle: Callable[[np.ndarray], list[Measurement]] | None = None
        self._held = 0  # consecutive steps held back
        self._free = 0  # steps left standing aside after a wait of max_hold
        self._since_hold = math.inf  # steps since the planner last held the robot back

    def reset(self) -> None:
        """Start a new episode."""
        self.holding = False
        self._held = self._free = 0
        self._since_hold = math.inf

    # -- the region --------------------------------------------------------------------------
    def plan_time(self, speed: np.ndarray) -> np.ndarray:
        """Time (s) the shield's plan covers from EE ``speed`` (m/s): the measurement's age,
        one step, the stop (whole steps at ``a_brake``)."""
        stop = np.ceil(np.asarray(speed, dtype=float) / (self.a_brake * self.dt))
        return self.config.sensor_period + (1.0 + stop) * self.dt

    def region(
        self,
        meas: Measurement,
        t_ahead: np.ndarray,
        t_plan: np.ndarray,
        t_from: np.ndarray | None = None,
    ) -> Capsule | None:
        """The rejected region per part at ``t_ahead`` s from now (batch (H, P)): the shield's
        sets over ``[t_from, t_plan]`` (default ``t_from = 0``; its own kernel computes them)
        around the human extrapolated at its measured velocity, the smallest of the part's
        models. None if the human is unknown."""
        t_from = 0.0 if t_from is None else t_from
        t_ahead, t_plan, t_from = (
            np.ascontiguousarray(z, dtype=float)
            for z in np.broadcast_arrays(
                *(np.atleast_1d(np.asarray(z, float)) for z in (t_ahead, t_plan, t_from))
            )
        )
        shift = np.minimum(t_ahead, self.config.lookahead)
        rows = self.occ.rows(meas.names)
        return self._sets.capsules(meas.pos, meas.vel, rows, t_from, t_plan, meas.diff_dt, shift)

    def _future_region(self, t_ahead: np.ndarray, t_plan: np.ndarray) -> Capsule | None:
        """The region the shield will reject at each of ``t_ahead``, from ``oracle``'s
        measurements then (batch (H, P))."""
        caps = []
        for meas, tp in zip(self.oracle(t_ahead), t_plan):
            c = self.region(meas, 0.0, tp)
            if c is None:
                return None
            caps.append(c)
        return Capsule(
            np.ascontiguousarray(np.concatenate([c.a for c in caps])),
            np.ascontiguousarray(np.concatenate([c.b for c in caps])),
            np.ascontiguousarray(np.concatenate([c.radius for c in caps])),
        )

    def gaps(self, ee: np.ndarray, caps: Capsule) -> np.ndarray:
        """Smallest gap (m) between the hand placed at each EE point ``ee`` (N, 3) and the
        region ``caps`` (batch (N, P), or (P,) for all points): (N,)."""
        ee = np.ascontiguousarray(np.atleast_2d(ee), dtype=float)
        ca, cb, cr = caps.a, caps.b, caps.radius
        if cr.ndim == 1:
            ca, cb, cr = (np.broadcast_to(z, (len(ee),) + z.shape) for z in (ca, cb, cr))
        return _hand_gaps(
            ee, self._ha, self._hb, self._hr, np.ascontiguousarray(ca),
            np.ascontiguousarray(cb), np.ascontiguousarray(cr),
        )  # fmt: skip

    # -- via-points -----------------------------------------------------------------------
    def via_points(self, meas: Measurement | None, traj: np.ndarray) -> dict[int, np.ndarray]:
        """EE via-points moving the plan ``traj`` (N + 1, 6) out of the rejected region (only
        within ``detour_window`` of the last hold)."""
        self.last_via_points = {}
        window = self.config.detour_window
        if meas is None or (window is not None and self._since_hold * self.dt > window):
            return {}
        steps = np.arange(self.config.steps, len(traj), self.config.steps)
        speed = np.linalg.norm(traj[steps, 3:], axis=1)
        if self.oracle is None:
            caps = self.region(meas, steps * self.dt, self.plan_time(speed))
        else:
            caps = self._future_region(steps * self.dt, self.plan_time(speed))
        if caps is None:
            return {}
        ee = np.ascontiguousarray(traj[steps, :3])
        lam = np.linspace(0.0, self.config.max_detour, 25)[1:]
        moved = np.empty_like(ee)
        found = _detours(
            ee, self.normal, self.lo, self.hi, lam, self._ha, self._hb, self._hr,
            caps.a, caps.b, caps.radius, self.config.margin, moved,
        )  # fmt: skip
        out: dict[int, np.ndarray] = {}
        for j in np.flatnonzero(found):
            out[int(steps[j])] = moved[j]
            self.last_via_points[int(steps[j])] = (ee[j], moved[j])
        return out

    def warm_up(self, meas: Measurement, traj: np.ndarray) -> None:
        """Run the compiled detour search once as if just after a hold, keeping the planner's
        state: numba compiles a kernel at its first call (0.8 s here), which would otherwise
        land in a timed step of Table III. ``traj`` as for
        [`via_points`][policies.replanning.ShieldAwareReplanner.via_points]."""
        since = self._since_hold
        self._since_hold = 0.0
        try:
            self.via_points(meas, traj)
        finally:
            self._since_hold = since
            self.last_via_points = {}

    # -- speed and separation -------------------------------------------------------------
    def limit_speed(
        self, meas: Measurement | None, x: np.ndarray, v: np.ndarray, u: np.ndarray
    ) -> np.ndarray:
        """``u`` (m/s^2) if the shield would accept it, as far as the hand is concerned: the
        plan it starts (``u`` for one step, then the fail-safe stop) keeps the hand out of the
        human's sets of every interval, as the shield checks it; else the first such of ``u``
        without its component in the letter's plane (the detour alone), ``u`` scaled by 1/2,
        1/4, 1/8; else braking along the velocity, or 0 at rest (the robot waits). Sets
        ``holding`` when it brakes or waits (the HSMM then pauses; a slowed-down proposal
        lets it go on: pausing it too was measured slower). Without ``check``, after
        ``max_hold`` s of holding ``u`` passes unchanged for ``yield_time`` s (the shield then
        decides alone)."""
        self.holding = False
        if meas is None or self._free > 0:
            self._free = max(self._free - 1, 0)
            return u
        cand = self._limit(meas, x, v, u)
        self._held = self._held + 1 if self.holding else 0
        self._since_hold = 0 if self.holding else self._since_hold + 1
        # Standing aside only helps where the planner guesses the shield's verdict (no check):
        # passing the proposal to a shield it asked hands over one the shield rejects (on the
        # reaching co-workers: the same times and completions, 20-80 more interventions).
        if self.check is None and self._held * self.dt > self.config.max_hold:
            self._held, self._free = 0, int(round(self.config.yield_time / self.dt))
        return cand

    def _limit(self, meas: Measurement, x: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        s = float(np.linalg.norm(v))
        stop_u = -v / s * min(self.a_brake, s / self.dt) if s > 0.0 else np.zeros(3)
        normal_part = (u @ self.normal) * self.normal
        accepts = self._accepts if self.check is None else (lambda m, x_, v_, c: self.check(c))
        for cand in (u, normal_part, 0.5 * u, 0.25 * u, 0.125 * u):
            if accepts(meas, x, v, cand):
                return cand
        self.holding = True  # braking or waiting: the HSMM pauses (slowed down, it goes on)
        return stop_u

    def _accepts(self, meas: Measurement, x: np.ndarray, v: np.ndarray, u: np.ndarray) -> bool:
        """Whether the plan from ``(x, v)`` under ``u`` keeps the hand ``margin`` clear of the
        human's sets interval by interval (the shield's check, for the hand alone)."""
        dt = self.dt
        v1 = v + u * dt
        s1 = float(np.linalg.norm(v1))
        m = int(math.ceil(s1 / (self.a_brake * dt) * (1.0 - 1e-12))) if s1 > 0.0 else 0
        pts = [x, x + v * dt + 0.5 * u * dt * dt]
        vel = v1
        for _ in range(m):
            sp = float(np.linalg.norm(vel))
            brake = -vel / sp * min(self.a_brake, sp / dt) if sp > 0.0 else np.zeros(3)
            pts.append(pts[-1] + vel * dt + 0.5 * brake * dt * dt)
            vel = vel + brake * dt
        pts = np.asarray(pts)
        age = self.config.sensor_period
        ta = age + dt * np.arange(len(pts) - 1)
        caps = self.region(meas, np.zeros(len(ta)), ta + dt, ta)  # the verifier's intervals
        if caps is None:
            return True  # the human is unknown: the shield stops the robot anyway
        travel = 0.5 * np.linalg.norm(np.diff(pts, axis=0), axis=1)
        gap = np.minimum(self.gaps(pts[:-1], caps), self.gaps(pts[1:], caps)) - travel
        return bool(np.all(gap > self.config.margin))


@jit
def _hand_gap(ex, ey, ez, ha, hb, hr, ca, cb, cr):
    """The smallest gap between the hand capsules placed at the EE point ``(ex, ey, ez)`` and
    the region capsules ``(ca, cb, cr)`` (P,)."""
    g = np.inf
    for k in range(hr.shape[0]):
        ax, ay, az = ha[k, 0] + ex, ha[k, 1] + ey, ha[k, 2] + ez
        bx, by, bz = hb[k, 0] + ex, hb[k, 1] + ey, hb[k, 2] + ez
        for p in range(cr.shape[0]):
            d = segment_distance(
                ax, ay, az, bx, by, bz, ca[p, 0], ca[p, 1], ca[p, 2], cb[p, 0], cb[p, 1], cb[p, 2]
            )
            g = min(g, d - hr[k] - cr[p])
    return g


@jit
def _hand_gaps(ee, ha, hb, hr, ca, cb, cr):
    """Per EE point ``ee[n]``: ``_hand_gap`` against the region row ``(ca[n], cb[n],
    cr[n])`` (P,)."""
    out = np.empty(ee.shape[0])
    for n in range(ee.shape[0]):
        out[n] = _hand_gap(ee[n, 0], ee[n, 1], ee[n, 2], ha, hb, hr, ca[n], cb[n], cr[n])
    return out


@jit
def _detours(ee, normal, lo, hi, lam, ha, hb, hr, ca, cb, cr, margin, out):  # noqa: C901
    """[`ShieldAwareReplanner.via_points`][policies.replanning.ShieldAwareReplanner.via_points]'
    search, per horizon point ``ee[j]`` whose hand is within ``margin`` of its region row ``j``: the
    first ``ee[j] + lam d`` (``d`` the plane normal pointing away from the region's centre) inside
    the box ``[lo, hi]`` whose hand is ``margin`` clear, into ``out[j]``. Returns whether each point
    got one."""
    m, np_ = ee.shape[0], cr.shape[1]
    found = np.zeros(m, dtype=np.bool_)
    for j in range(m):
        ex, ey, ez = ee[j, 0], ee[j, 1], ee[j, 2]
        g0 = _hand_gap(ex, ey, ez, ha, hb, hr, ca[j], cb[j], cr[j])
        if not g0 < margin:
            continue
        towards = 0.0  # (mean of the parts' midpoints - ee) . normal
        for p in range(np_):
            for i in range(3):
                mid = 0.5 * (ca[j, p, i] + cb[j, p, i]) / np_
                towards += mid * normal[i]
        towards -= ex * normal[0] + ey * normal[1] + ez * normal[2]
        sign = -1.0 if towards > 0.0 else 1.0
        # The gap is 1-Lipschitz in the hand's translation (a minimum of distances between
        # rigidly translated segments), so with gap g < margin at lam, no lam' closer than
        # margin - g can be clear: those candidates are skipped (the first clear one is the same).
        skip_below = margin - g0  # from lam = 0
        for c in range(lam.shape[0]):
            if lam[c] < skip_below:
                continue
            px = ex + lam[c] * sign * normal[0]
            py = ey + lam[c] * sign * normal[1]
            pz = ez + lam[c] * sign * normal[2]
            inside = (
                lo[0] - 1e-9 <= px <= hi[0] + 1e-9
                and lo[1] - 1e-9 <= py <= hi[1] + 1e-9
                and lo[2] - 1e-9 <= pz <= hi[2] + 1e-9
            )
            if not inside:
                continue
            g = _hand_gap(px, py, pz, ha, hb, hr, ca[j], cb[j], cr[j])
            if g >= margin:
                out[j, 0], out[j, 1], out[j, 2] = px, py, pz
                found[j] = True
                break
            skip_below = lam[c] + (margin - g)
    return found


def hand_capsules(model: RobotModel, q: np.ndarray) -> Capsule:
    """The link capsules of the last two chain frames at joints ``q``, relative to the EE point:
    with the EE orientation held fixed they move with the EE (link 6 turns a little with the
    last joint; the planner ignores that, the shield does not)."""
    ee, _ = model.kinematics.ee_pose(np.asarray(q, dtype=float))
    caps = model.capsules_at(q)
    keep = np.array([c.frame >= model.dof - 1 for c in model.capsules])
    return Capsule(caps.a[keep] - ee, caps.b[keep] - ee, caps.radius[keep])


__all__ = [
    "MODES",
    "ShieldAwareConfig",
    "ShieldAwareReplanner",
    "hand_capsules",
    "via_weight",
]


def true_future(env, names: tuple[str, ...], period: float):
    """An ``ShieldAwareReplanner.oracle`` from the true future of ``env``'s (unwrapped)
    recorded people: at ``t_ahead`` from ``env.time``, the keypoints ``names`` of
    ``env.motion`` as the sensor (noise-free, at rate ``1 / period``) will measure them, with
    their backward-difference velocities. Non-causal: for the reference that anchors C3's
    figures, never for a deployable planner."""

    def oracle(t_ahead: np.ndarray) -> list[Measurement]:
        motion = env.motion
        # the sample the shield will hold at time + t: the last one taken by then
        stamps = np.floor((env.time + np.asarray(t_ahead, dtype=float)) / period + 1e-9) * period
        pos = motion.positions_many(np.concatenate([stamps - period, stamps]))
        idx = [motion.names.index(n) for n in names]
        prev, cur = pos[: len(stamps)][:, idx], pos[len(stamps) :][:, idx]
        return [
            Measurement(stamp=0.0, names=names, pos=c, vel=(c - p) / period, diff_dt=period)
            for p, c in zip(prev, cur)
        ]

    return oracle
