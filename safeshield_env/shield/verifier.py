"""Formal verification of one short-term plan (paper Sec. II, III-B): the hot path of the shield.

The short-term plan from the commanded EE state ``(x, v)`` (and, for the whole robot, the joints
``q``) at env time ``now`` is the proposed constant acceleration ``u`` for one control step, then
the fail-safe stop (``safeshield_env.robot.reach.stop.fail_safe_stop``) from the resulting
state.
Step ``k`` of the plan (``k = 0`` the proposal) is one interval; counted from the measurement's
stamp it is ``[now - stamp + k dt, now - stamp + (k + 1) dt]``. The plan is verified iff, for
every step, every protected body part and every robot capsule of the step, the capsule misses
the part's capsule of the same interval under at least one of the part's human models (each
model's set holds the part, so missing one of them is missing the part). After the stop the
robot is at rest, which is safe by definition (Def. 2), so nothing after it is checked; a plan
that never moves (``v = 0``, ``u = 0``) is verified without looking at the human.

Robot capsules (``ShieldConfig.robot_reach``): ``links`` (the default) predicts the joints with
the env's own controller and encloses every link over each step's joint path
(``safeshield_env.robot.reach.swept``); ``ee`` is the paper's Prop. 1 capsule of a ball around
the end effector, which does not protect against contact by the upper links.

[`Verifier.verify`][safeshield_env.shield.verifier.Verifier.verify] runs one compiled kernel
(``safeshield_env.shield.verifier_kernels``; plain Python where numba is missing) that mirrors the
numpy reference [`Verifier.explain`][safeshield_env.shield.verifier.Verifier.explain]; the tests
check that both agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from safeshield_env.geometry import PARALLEL_EPS, POINT_EPS2, Capsule
from safeshield_env.human.sensor import Measurement
from safeshield_env.robot.model import RobotModel
from safeshield_env.robot.reach.stop import MAX_STOP_STEPS, fail_safe_stop, plan_capsules, rollout
from safeshield_env.robot.tracking import inflated
from safeshield_env.shield.config import HUMAN_MODELS, ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.verifier_kernels import (
    BIG,
    OK,
    P_BRAKE,
    P_DT,
    P_EE_R,
    P_EPS2,
    P_EXACT,
    P_MAXSTEPS,
    P_PAR,
    P_ROBOT,
    P_SETTLE,
    P_ULIM,
    REASONS,
    ROBOT_CODES,
    human_params,
    pack_human,
    pack_robot,
    robot_work,
    verify_kernel,
)

__all__ = ["REASONS", "PlanCheck", "Verdict", "Verifier"]

_EMPTY = np.zeros((0, 3))
_EMPTY.flags.writeable = False


@dataclass(slots=True, eq=False)
class Verdict:
    """Result of [`Verifier.verify`][safeshield_env.shield.verifier.Verifier.verify].
    ``bool(verdict)`` is ``verdict.verified``.

    Attributes
    ----------
    verified : bool
        Whether the plan (proposal, then its stop) is formally safe.
    stop_inputs : ndarray, shape (m, 3)
        The plan's fail-safe stop, to execute after the proposal, one row per control step
        (empty when the plan ends at rest, or when not verified because of bad input).
    clearance : float
        Smallest gap (m) between a robot capsule and a human capsule over the checked steps
        (for a part with several models, its largest gap among them): ``> 0`` iff verified by
        geometry; ``inf`` when nothing moves; ``-inf`` for an unknown human or an invalid input.
        Diagnostics only; never above the true smallest gap: exact for ``robot_reach: ee`` and
        for plans not verified, a lower bound for verified ``links`` plans (the kernel stops
        looking at a part once one model avoids it).
    reason : str
        One of ``REASONS``: ``verified``, ``collision`` (capsules not disjoint),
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
    """Everything [`Verifier.explain`][safeshield_env.shield.verifier.Verifier.explain] computed for
    one plan (numpy reference, diagnostics).

    Attributes
    ----------
    verified : bool
        Same decision as [`Verifier.verify`][safeshield_env.shield.verifier.Verifier.verify].
    inputs : ndarray, shape (K, 3)
        The proposal followed by the stop inputs.
    positions, velocities : ndarray, shape (K + 1, 3)
        Plan states at the step boundaries.
    intervals : ndarray, shape (K, 2) or (K + 1, 2)
        Each step's ``[ta, tb]``, counted from the measurement's stamp; with a settle time,
        the settle interval last.
    joints : ndarray, shape (K, n) or None
        The joints the controller reaches after each step (``robot_reach: links``).
    robot : Capsule
        Robot capsules, batch (K, L) (K + 1 with a settle time: the rest pose last): the EE
        ball's (L = 1) or every link's.
    human : dict of str to Capsule
        Human part capsules per model used, batch (K, P) (parts in ``Verifier.parts`` order).
    clearance : ndarray, shape (K, P)
        Gap per step and part: the smallest over the robot capsules of the largest gap over the
        part's models (``inf`` for steps where the robot is at rest).
    """

    verified: bool
    inputs: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    intervals: np.ndarray
    joints: np.ndarray | None
    robot: Capsule
    human: dict[str, Capsule]
    clearance: np.ndarray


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
        Human model (parts, models, bounds, inflations) and robot model (``links`` or ``ee``).
    dt : float
        Control period, s (> 0): the length of every plan step.
    a_brake : float
        Braking deceleration of the fail-safe stop, m/s^2 (> 0, at most ``a_max``).
    a_max : float, optional
        Largest admissible Euclidean norm of a proposal, m/s^2; larger ones (beyond a relative
        tolerance ``tol``) are not verified. Default: no limit. With a per-axis box limit
        ``a_lim`` pass ``sqrt(3) * a_lim``.
    robot : RobotModel, optional
        The arm whose controller and link capsules ``robot_reach: links`` predicts (required
        for it; the env's own, so that the prediction is what the env will execute).
    tol : float
        Relative tolerance on ``a_max`` (rounding in the caller's scaling).
    max_stop_steps : int
        Plans whose stop would take longer are not verified (``reason="no_stop"``).
    tracking_bound : float
        Bound (m) on every link's distance from its place on the predicted joint path
        ([RobotConfig.tracking()][safeshield_env.robot.config.RobotConfig.tracking];
        0 for kinematic control): every link capsule and the EE ball are inflated by it.
    settle_time : float
        How long (s) the arm may still move, within the bound, after the plan's stop has
        brought its path to rest: the rest pose is checked over one more interval of this
        length (0: none).

    Notes
    -----
    One [`verify`][safeshield_env.shield.verifier.Verifier.verify] per env step. The wrapper
    executes ``u`` when verified and keeps ``verdict.stop_inputs`` as the current fail-safe (row
    ``i`` is the input of the ``i``-th step after ``u``); otherwise it executes the next row of the
    fail-safe kept earlier. The verifier keeps no state between calls besides caches, so calls are
    independent.

    Why a verified plan is safe, given the models' assumptions (every measured keypoint within
    ``dy`` of the truth, its velocity within ``dv``, its acceleration and speed within the bounds
    of its class; the arm following the controller, which the env does by construction):

    1. at ``t`` s after the stamp each true keypoint lies in each model's set;
    2. over a step's interval it lies in each model's interval sphere (convexity and growth in
       time, see [`occupancy`][safeshield_env.shield.occupancy]);
    3. the segment between two true joints lies in the convex hull of their spheres, inside the
       part capsule of every model; inflated, the part's surface stays inside it;
    4. every robot link stays inside its step's enclosure (``safeshield_env.robot.reach.swept``;
       the EE ball inside its Prop.-1 capsule for ``robot_reach: ee``), grown by
       ``tracking_bound`` when the real arm is only within that of the predicted path
       (``control: dynamic``, the bound checked online by the env);
    5. so a robot capsule that misses one model's part capsule misses the part, and the plan
       ends at rest (Def. 2), or, with ``settle_time``, moves after its stop only within the
       bound of its rest pose for that long, which is checked too: no contact while moving.

    So the wrapper must verify the input the env will actually execute (after any saturation),
    from the env's current joints, pass ``now`` and the stamps on one clock, and keep ``dy`` at
    least the sensor's noise radius. Distances are exact to rounding (~1e-15 of the lengths).
    """

    def __init__(
        self,
        config: ShieldConfig,
        dt: float,
        a_brake: float,
        a_max: float | None = None,
        *,
        robot: RobotModel | None = None,
        tol: float = 1e-6,
        max_stop_steps: int = MAX_STOP_STEPS,
        tracking_bound: float = 0.0,
        settle_time: float = 0.0,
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
        if config.robot_reach == "links" and robot is None:
            raise ValueError(
                "robot_reach 'links' needs the robot (Verifier(..., robot=RobotModel.load(name)))"
            )
        for name, value in (("tracking_bound", tracking_bound), ("settle_time", settle_time)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.tracking_bound = float(tracking_bound)
        self.settle_time = float(settle_time)
        #: Radius (m) the EE ball grows by for the tracking bound (``robot_reach: ee``).
        self.ee_inflation = self.tracking_bound
        self.config = config
        self.dt = float(dt)
        self.a_brake = float(a_brake)
        self.a_max = lim
        self.tol = float(tol)
        self.max_stop_steps = int(max_stop_steps)
        #: The robot model the plans are predicted with, its capsules inflated by the bound.
        self.robot = inflated(robot, tracking_bound) if config.robot_reach == "links" else None
        self.reachable = HumanOccupancy(config, "reachable")
        self.expected = HumanOccupancy(config, "expected")
        #: Names of the protected body parts, the order of the parts axis of occupancies.
        self.parts: tuple[str, ...] = tuple(p.name for p in config.parts)
        occ = self.reachable
        self._hf, self._hi, self._hw = pack_human(occ)
        self._prm = human_params(occ)  # the human's entries; the robot's below
        self._prm[[P_DT, P_BRAKE, P_EE_R, P_ULIM, P_MAXSTEPS, P_EPS2, P_PAR, P_ROBOT, P_EXACT]] = (
            self.dt, self.a_brake, config.ee_radius + self.ee_inflation, lim * (1.0 + self.tol),
            float(self.max_stop_steps), POINT_EPS2, PARALLEL_EPS,
            float(ROBOT_CODES[config.robot_reach]),
            # exact clearances for the EE ball (one capsule: cheap); the links' lower bound
            float(config.robot_reach == "ee"),
        )  # fmt: skip
        self._prm[P_SETTLE] = self.settle_time
        if self.robot is not None:
            self._rf, self._ri = pack_robot(self.robot)
            self._work = robot_work(self.robot)
            self._q_none = np.zeros(self.robot.dof)
        else:
            self._rf, self._ri = np.zeros(1), np.zeros(17, dtype=np.int64)
            self._work = np.zeros(1)
            self._q_none = np.zeros(1)
        nj = len(occ.joints)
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
        q: Any = None,
    ) -> Verdict:
        """Verify the plan "``u`` for one step from ``(x, v)`` at ``now``, then the fail-safe stop".

        Parameters
        ----------
        x, v : array_like, shape (3,)
            Commanded EE position (m) and velocity (m/s) at env time ``now`` (for
            ``robot_reach: ee``, the centre of the robot ball).
        u : array_like, shape (3,)
            Proposed EE acceleration (m/s^2), constant over the next ``dt``.
        measurement : Measurement or None
            Latest human measurement (None: human unknown).
        now : float
            Env time, s; the measurement's age is ``now - measurement.stamp``.
        q : array_like, shape (n,), optional
            The arm's joints now (required for ``robot_reach: links``).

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
            if self.robot is None:
                qa = self._q_none
            else:
                qa = _f64(q).reshape(len(self._q_none))
        except (TypeError, ValueError, AttributeError):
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
        status, clearance, stop = verify_kernel(
            xa, va, ua, qa, pos, vel, rows, self._hf, self._hi, self._hw, self._rf, self._ri,
            self._work, self._prm, age, diff_dt,
        )  # fmt: skip
        return Verdict(status == OK, stop, clearance, REASONS[status])

    # ---------------------------------------------------------------- occupancy access

    def reachable_occupancy(
        self, measurement: Measurement, ta: Any, tb: Any, model: str | None = None
    ) -> Capsule:
        """Reachable body-part capsules over ``[ta, tb]`` s after ``measurement.stamp``.

        ``ta``, ``tb`` broadcast to a batch shape ``S``; the result has batch ``S + (P,)`` with the
        parts in ``parts`` order. ``model``: one of the used human models (default: the
        first the config lists). Unknown (NaN) keypoints give radius ``inf`` everywhere.
        """
        return self.reachable.capsules(measurement, ta, tb, model or self.config.used_models()[0])

    def expected_occupancy(self, measurement: Measurement, ta: Any, tb: Any) -> Capsule:
        """Expected body-part capsules (expected accelerations) for planning around the human.

        Same conventions as
        [`reachable_occupancy`][safeshield_env.shield.verifier.Verifier.reachable_occupancy]: times
        counted from the measurement's stamp (for env times ``t0 <= t1`` pass ``ta = t0 - stamp``,
        ``tb = t1 - stamp``), batch ``S + (P,)``. ``dv: auto`` uses the expected accelerations in
        the velocity-error bound.
        """
        return self.expected.capsules(measurement, ta, tb)

    # ---------------------------------------------------------------- reference / diagnostics

    def plan_inputs(self, x: Any, v: Any, u: Any) -> np.ndarray:
        """The plan's inputs (K, 3): ``u`` then ``fail_safe_stop`` from the state after it."""
        va = _vec3(v)
        ua = _vec3(u)
        v1 = va + ua * self.dt
        stop = fail_safe_stop(v1, self.a_brake, self.dt, self.max_stop_steps)
        return np.vstack([ua[None, :], stop])

    def explain(
        self, x: Any, v: Any, u: Any, measurement: Measurement, now: float, q: Any = None
    ) -> PlanCheck:
        """The whole verification in plain numpy (slow): plan, capsules and gaps per step and part.

        Meant for debugging, plotting and testing
        [`verify`][safeshield_env.shield.verifier.Verifier.verify], which reaches the same decision.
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
        joints = None
        ee_r = self.config.ee_radius + self.ee_inflation
        if self.robot is None:
            robot = plan_capsules(xa, va, inputs, self.dt, ee_r)[:, None]
        else:
            if q is None:
                raise ValueError("robot_reach 'links' needs the joints q")
            joints, robot = self.robot.predict_plan(np.asarray(q, dtype=float), positions[1:])
        moving = ~(np.all(velocities[:-1] == 0, axis=1) & np.all(inputs == 0, axis=1))
        if self.settle_time > 0:  # the settle interval: the rest pose, after the stop
            end = age + len(inputs) * self.dt
            intervals = np.vstack([intervals, [end, end + self.settle_time]])
            if self.robot is None:
                end_ball = positions[-1][None]
                rest = Capsule(end_ball, end_ball, np.array([ee_r]))
            else:
                rest = self.robot.capsules_at(joints[-1])
            robot = Capsule(
                np.concatenate([robot.a, rest.a[None]]),
                np.concatenate([robot.b, rest.b[None]]),
                np.concatenate([robot.radius, rest.radius[None]]),
            )
            moving = np.append(moving, bool(np.any(moving)))
        human = self.reachable.model_capsules(measurement, intervals[:, 0], intervals[:, 1])
        # (K, L, P): per robot capsule and part, the largest gap over the part's models (a
        # capsule that misses one model's set of a part misses the part); then the smallest
        # over the robot capsules
        best = np.full(robot.radius.shape + (len(self.parts),), -np.inf)
        for i, name in enumerate(HUMAN_MODELS):
            if name in human:
                gap = robot[:, :, None].clearance(human[name][:, None, :])
                use = self.reachable.part_models[:, i]
                best = np.where(use[None, None, :], np.maximum(best, gap), best)
        clearance = best.min(axis=1)
        clearance = np.where(moving[:, None], clearance, np.inf)
        verified = bool(np.all(clearance > 0))
        return PlanCheck(
            verified, inputs, positions, velocities, intervals, joints, robot, human, clearance
        )

    def warmup(self) -> None:
        """Compile (or load from the on-disk cache) the kernel now rather than on first use."""
        nj = len(self._none_rows)
        pos = np.zeros((nj, 3))
        q = self.robot.home.copy() if self.robot is not None else self._q_none
        x = self.robot.kinematics.ee_pose(q)[0] if self.robot is not None else np.zeros(3)
        verify_kernel(
            np.asarray(x, dtype=float), np.full(3, 0.1), np.zeros(3), q, pos, pos,
            np.arange(nj, dtype=np.int64), self._hf, self._hi, self._hw, self._rf, self._ri,
            self._work, self._prm, 0.0, 1.0,
        )  # fmt: skip
