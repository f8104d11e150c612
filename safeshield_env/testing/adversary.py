"""Reactive adversarial humans that stay within a human model's bounds (paper Sec. III-A).

[`ChasingHuman`][safeshield_env.testing.adversary.ChasingHuman] is a world-frame
[`MotionSource`][safeshield_env.contracts.MotionSource] for ``DrawLetterEnv(motion=...)``: it reads
the robot's EE at every control step and attacks it, while every keypoint's acceleration magnitude
stays at or below the bound of its class (hand, elbow, shoulder, trunk, head), given per class (e.g.
a shield preset's reachable accelerations, ``ShieldConfig.load("default").reachable.by_class()``).
It is what the end-to-end Monte-Carlo test of the shield
(``tests/shield/test_soundness_montecarlo.py``, ``benchmarks/shield_montecarlo.py``) runs against.

Exactness. The motion is integrated with an acceleration that is constant over fixed
sub-intervals of length ``h`` (the physics substep, 1/240 s by default), so every keypoint moves
on an exact piecewise quadratic with ``|a| <= a_max`` everywhere: the sensor's finite-difference
velocity error is then within
[`velocity_error_bound`][safeshield_env.human.sensor.velocity_error_bound] and the true keypoint
stays in its reachable ball, which is what the shield assumes. Before ``t = 0`` (the sensor
pre-samples there) every keypoint moves at its initial velocity, without acceleration.

Causality. The acceleration of the sub-interval starting at ``t_i`` is decided from the latest
robot observation taken at an env time ``<= t_i - reaction_delay``; observations are taken only
when the env queries the motion, so the adversary never sees the robot's future. The integrated
trajectory is cached: a time gives the same position however often and in whatever order it is
asked for.

Body. The tracked shoulder, the trunk (pelvis, neck), the head and the other arm form a rigid
"root" that only translates (no rotation: rotations are not piecewise quadratic), with the
smallest bound among those keypoints. The tracked elbow and wrist move on their own, each with
its own bound: the elbow tracks a two-bone inverse kinematics of the shoulder and the wrist, and
the wrist, whose bound is the larger, follows the elbow at the forearm's length first and uses
what its bound leaves for its own goal. So the arm keeps a plausible shape (the lengths vary a
little under saturation, which the human model allows: it has no kinematic constraints). The
env's ``safeshield_env.sim.human_body.HumanBody`` is posed from the keypoints of each
instant, so a varying forearm stays inside the model whatever its length;
``ChasingHuman.keypoints`` is a nominal pose (forearm ``FOREARM_SLACK`` shorter than the
controlled one, from when the body's capsules were sized from it).

Strategies (``STRATEGIES``, one per episode, drawn from the env's ``np_random`` or fixed):

``chase``
    Bang-bang at the bound, straight at the EE's current position, braking at the bound to a
    speed cap; the wrist leads and the body follows to keep the EE within the arm's reach.
``lead``
    The same, aimed at where the EE will be (lead pursuit: EE + EE velocity x time to go).
``random``
    The body (arm included, rigidly) takes piecewise-constant accelerations at its bound in
    random directions biased to bring the wrist to the EE, held for random durations; braking at
    the bound above the speed cap; it stays on its side of the EE, at the stand-off or further.
``feint``
    Sudden reversals: hover at a random stand-off, lunge at the bound (at a random time, or at
    once when the robot is seen moving again), reverse at the bound mid-lunge, repeat.
``sweep``
    The elbow goes beside the EE and the forearm sweeps sideways across it (the wrist rotates
    about the elbow within its own bound; the elbow and the body move within theirs).
``lunge``
    The whole body translates rigidly at the bound, chest first, into the EE: the torso, the head
    and the other arm can touch the robot. Only the whole-body shield model protects these parts.

``elbow`` (not among ``STRATEGIES``)
    ``chase`` aimed at the centre of a robot link's bounding box (``target_link``, the Panda's
    elbow by default) instead of the EE: the shield models only the ball around the hand, so
    this probes the links it does not cover.

The first five attack with the tracked arm only (``ARM_STRATEGIES``): the body keeps a
stand-off from the EE, and the trunk, the head and the other arm keep ``KEEP_OUT`` off the
robot links' bounding boxes (observed like the EE), so the arm-only model ("paper") is the
relevant one for them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from safeshield_env.contracts import MotionSource, RobotView
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.motion import KEYPOINT_CLASS, KEYPOINTS

#: Acceleration bounds (m/s^2) per keypoint class by default: the paper's Table I (hand 189,
#: elbow 163), the elbow's for the shoulder, trunk and head, as the shield's presets assume.
TABLE_I: dict[str, float] = {
    "hand": 189.0, "elbow": 163.0, "shoulder": 163.0, "trunk": 163.0, "head": 163.0
}  # fmt: skip

#: Every strategy, in a fixed order.
STRATEGIES: tuple[str, ...] = ("chase", "lead", "random", "feint", "sweep", "lunge")
#: Not drawn by default: ``elbow`` chases a robot link other than the EE (``target_link``),
#: which the shield's robot ball does not cover; it measures that limitation.
EXTRA_STRATEGIES: tuple[str, ...] = ("elbow",)
#: Strategies that attack with the tracked arm only (the trunk and other arm keep off).
ARM_STRATEGIES: tuple[str, ...] = ("chase", "lead", "random", "feint", "sweep")

#: Upper arm (shoulder-elbow) and forearm (elbow-wrist) lengths the arm is controlled to, m.
UPPER_ARM = 0.30
FOREARM = 0.27
#: The capsules' forearm is this much shorter than the controlled one (see the module notes).
FOREARM_SLACK = 0.025
#: Range of the tracked shoulder's height, m (kneeling to standing tall).
SHOULDER_Z = (0.8, 1.5)
#: Fraction of the bound used for braking in the arrival profile, so that targets are reached
#: without overshoot despite the discrete sub-intervals.
BRAKE_FRACTION = 0.8
#: Range of the fraction of the body's bound it uses in the arm attacks (drawn per episode):
#: below 1 the elbow (whose bound is the same) has room to follow the body and shape the arm.
BODY_FRACTION = (0.75, 1.0)
#: Largest wrist acceleration relative to the body's in the arm attacks (m/s^2): body plus this
#: reaches the hand's bound when both point the same way, and the elbow can follow.
WRIST_RELATIVE = 70.0
#: Largest elbow acceleration relative to the body's in the forearm sweep (m/s^2).
ELBOW_RELATIVE = 40.0
#: Range (m) of the feint's hovering distance of the wrist from the EE: near enough to strike,
#: at times far enough for the shield to let the robot move.
FEINT_HOVER = (0.3, 0.8)
#: The feint lunges when it sees the EE faster than this (m/s), after hovering this long (s).
FEINT_TRIGGER_SPEED = 0.02
FEINT_MIN_HOVER = 0.05
#: Farthest (m, horizontal) the random walk's shoulder goes from the EE before it turns back.
RANDOM_RANGE = 1.3
#: Gap (m) the trunk, head and other arm keep from the robot's link boxes in the arm attacks.
KEEP_OUT = 0.1
#: Time (s) over which the forearm sweep's amplitude ramps up.
SWEEP_RAMP = 0.2
#: Closest the wrist is aimed to the shoulder, m (the hand does not go through the chest).
MIN_REACH = 0.4
#: Gains (1/s^2, 1/s) of the relative PD that keeps the arm's shape; critically damped.
SHAPE_KP, SHAPE_KD = 1600.0, 80.0
#: Gains (1/s^2, 1/s) keeping the forearm's length: stiffer, critically damped.
LENGTH_KP, LENGTH_KD = 10000.0, 200.0
#: Time (s) two queries may differ by and still count as the same knot.
TIME_EPS = 1e-9

_Z = np.array([0.0, 0.0, 1.0])
# Row order of the keypoints (the sensor's and the capsules' order).
_IS, _IE, _IW = 0, 1, 2
_ROOT = np.array([i for i, n in enumerate(KEYPOINTS) if n not in ("elbow", "wrist")])

RobotState = Callable[[], tuple[float, np.ndarray, np.ndarray]]


def _class_bounds(bounds: Mapping[str, float], what: str = "bounds") -> dict[str, float]:
    """Bounds of every keypoint class; classes not given take the elbow's."""
    unknown = sorted(set(bounds) - set(TABLE_I))
    if unknown or "hand" not in bounds or "elbow" not in bounds:
        raise SafeShieldError(
            f"{what} need 'hand' and 'elbow' and take only {sorted(TABLE_I)}; got {dict(bounds)}"
        )
    out = {k: float(bounds.get(k, bounds["elbow"])) for k in TABLE_I}
    bad = {k: v for k, v in out.items() if not (math.isfinite(v) and v > 0)}
    if bad:
        raise SafeShieldError(f"{what} must be finite and > 0, got {bad}")
    return out


def _keep_speed(v: np.ndarray, a: np.ndarray, v_max: float, h: float) -> np.ndarray:
    """``a`` scaled by the largest ``c`` in [0, 1] with ``|v + c a h| <= v_max`` (``|v| <=
    v_max``): the speed stays within the bound over the whole sub-interval (it is convex in
    time along a constant acceleration)."""
    if not math.isfinite(v_max):
        return a
    end = v + a * h
    if float(end @ end) <= v_max * v_max:
        return a
    qa, qb, qc = float(a @ a) * h * h, 2.0 * float(v @ a) * h, float(v @ v) - v_max * v_max
    c = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa) if qa > 0 else 0.0
    c = min(max(c, 0.0), 1.0) * (1.0 - 1e-12)
    if float(np.sum((v + c * a * h) ** 2)) > v_max * v_max:
        lo, hi = 0.0, c  # rounding left the end a hair above the bound: bisect below it
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if float(np.sum((v + mid * a * h) ** 2)) <= v_max**2 else (lo, mid)
        c = lo
    return a * c


def _unit(v: np.ndarray, fallback: np.ndarray = _Z) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else fallback.copy()


def _clip_norm(a: np.ndarray, bound: float) -> np.ndarray:
    n = float(np.linalg.norm(a))
    return a * (bound / n) if n > bound else a


def steer(
    x: np.ndarray,
    v: np.ndarray,
    target: np.ndarray,
    v_target: np.ndarray,
    a_max: float,
    v_cap: float,
    h: float,
) -> np.ndarray:
    """Bang-bang acceleration (``|a| <= a_max``) that brings a point to a moving target.

    The desired velocity is the target's plus ``min(v_cap, sqrt(2 b a_max d))`` towards it
    (``d`` the distance, ``b`` = ``BRAKE_FRACTION``): accelerate at the bound, cruise at the
    cap, brake at the bound to arrive. The acceleration is ``a_max`` along the velocity error,
    or exactly the error over ``h`` when that is smaller (no chatter at the goal).
    """
    e = target - x
    d = float(np.linalg.norm(e))
    speed = min(v_cap, math.sqrt(2.0 * BRAKE_FRACTION * a_max * d))
    v_des = v_target + (e * (speed / d) if d > 1e-12 else 0.0)
    dv = v_des - v
    m = float(np.linalg.norm(dv))
    if m >= a_max * h:
        return dv * (a_max / m)
    return dv / h


def standing_pose(shoulder: np.ndarray, facing: np.ndarray, hanging: bool = True) -> np.ndarray:
    """Keypoints (9, 3), in ``safeshield_env.human.motion.KEYPOINTS`` order, of an upright
    body whose tracked (right) shoulder is at ``shoulder``, facing the horizontal part of
    ``facing``: neck 0.2 m to its left and 0.05 m up, pelvis 0.5 m below the neck, head 0.2 m
    above it, the other arm hanging. ``hanging``: the tracked arm hangs too (upper arm
    ``UPPER_ARM``, forearm ``FOREARM``); otherwise its elbow and wrist are left at 0
    for the caller to set."""
    f = _unit(np.array([facing[0], facing[1], 0.0]), np.array([1.0, 0.0, 0.0]))
    left = np.cross(_Z, f)
    p = np.zeros((len(KEYPOINTS), 3))
    p[_IS] = shoulder
    neck = shoulder + 0.2 * left + 0.05 * _Z
    p[KEYPOINTS.index("neck")] = neck
    p[KEYPOINTS.index("pelvis")] = neck - 0.5 * _Z
    p[KEYPOINTS.index("head")] = neck + 0.2 * _Z
    os_ = shoulder + 0.4 * left
    oe = os_ - 0.29 * _Z + 0.05 * f
    p[KEYPOINTS.index("other_shoulder")] = os_
    p[KEYPOINTS.index("other_elbow")] = oe
    p[KEYPOINTS.index("other_wrist")] = oe - 0.25 * _Z + 0.08 * f
    if hanging:
        p[_IE] = shoulder - 0.29 * _Z + 0.05 * f - 0.05 * left
        p[_IW] = p[_IE] - 0.2 * _Z + 0.18 * f
        p[_IE] = shoulder + UPPER_ARM * _unit(p[_IE] - shoulder)
        p[_IW] = p[_IE] + FOREARM * _unit(p[_IW] - p[_IE])
    return p


def two_bone(
    shoulder: np.ndarray, target: np.ndarray, pole: np.ndarray, l1: float, l2: float
) -> tuple[np.ndarray, np.ndarray]:
    """Elbow and wrist of an arm reaching for ``target`` (clamped to the reach), elbow towards
    ``pole``."""
    d_vec = target - shoulder
    u = _unit(d_vec, -_Z)
    d = min(max(float(np.linalg.norm(d_vec)), abs(l1 - l2) + 1e-3), 0.95 * (l1 + l2))
    cos_a = (l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d)
    sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))
    w = _unit(pole - (pole @ u) * u, _unit(np.cross(u, _Z), np.array([1.0, 0.0, 0.0])))
    elbow = shoulder + l1 * (cos_a * u + sin_a * w)
    return elbow, shoulder + d * u


class ChasingHuman(MotionSource):
    """Reactive adversarial human within acceleration bounds (see the module notes).

    Parameters
    ----------
    bounds : mapping of str to float, optional
        Acceleration bound (m/s^2) per keypoint class (``hand``, ``elbow``, ``shoulder``,
        ``trunk``, ``head``); classes not given take the elbow's. Default ``TABLE_I``.
    speed_bounds : mapping of str to float, optional
        Speed bound (m/s) per keypoint class, the same way (default: none). Every keypoint's
        speed then stays within its bound at all times: a sub-interval's acceleration is scaled
        down where its end speed would exceed it (the speed along a sub-interval of constant
        acceleration is convex in time, so the ends bound it), and the strategies' speed cap is
        at most the smallest bound.
    strategies : str or sequence of str
        One strategy for every episode, or several to draw one from per episode (uniformly, from
        the env's ``np_random``). Default: all of ``STRATEGIES``.
    bound_scale : float
        Fraction in (0, 1] of each bound the adversary uses (1: at the bound).
    speed_cap : (float, float)
        Range (m/s) of the per-episode speed cap; speeds are capped by braking at the bound.
    start_distance : (float, float)
        Range (m) of the horizontal distance of the tracked shoulder from the EE at ``t = 0``.
    reaction_delay : float
        Age (s) the robot observation must have before it is acted upon (0: react at once).
    substep : float, optional
        Length (s) of the constant-acceleration sub-intervals; default the env's physics step.
    target_link : int
        PyBullet link index the ``elbow`` strategy attacks (default 3: the Panda's
        ``panda_link4``, its elbow); its box is entry ``target_link + 1`` of ``robot_boxes``.

    Attributes
    ----------
    names : tuple of str
        ``safeshield_env.human.motion.KEYPOINTS``, the row order of the positions.
    keypoints : dict of str to ndarray, shape (2, 3)
        A nominal pose, used by the env only for the capsule lengths.
    a_max : ndarray, shape (9,)
        The acceleration bound per keypoint (bound_scale included), m/s^2.
    strategies : tuple of str
        The strategies episodes draw from; may be reassigned between episodes.
    strategy : str or None
        This episode's strategy (None before the first reset).
    v_cap, standoff, body_fraction : float
        This episode's speed cap (m/s), shoulder stand-off (m) and fraction of the body's bound.
    """

    source = "adversary:ChasingHuman"
    loop = False

    def __init__(
        self,
        bounds: Mapping[str, float] | None = None,
        speed_bounds: Mapping[str, float] | None = None,
        strategies: str | Sequence[str] = STRATEGIES,
        *,
        bound_scale: float = 1.0,
        speed_cap: tuple[float, float] = (1.5, 4.0),
        start_distance: tuple[float, float] = (0.75, 1.3),
        reaction_delay: float = 0.0,
        substep: float | None = None,
        target_link: int = 3,
    ):
        acc = _class_bounds(TABLE_I if bounds is None else bounds)
        self.strategies: tuple[str, ...] = (
            (strategies,) if isinstance(strategies, str) else tuple(strategies)
        )
        known = STRATEGIES + EXTRA_STRATEGIES
        unknown = [s for s in self.strategies if s not in known]
        if not self.strategies or unknown:
            raise SafeShieldError(f"strategies must be among {list(known)}, got {unknown}")
        if not 0.0 < bound_scale <= 1.0:
            raise SafeShieldError(f"bound_scale must be in (0, 1], got {bound_scale}")
        if not 0.0 < speed_cap[0] <= speed_cap[1]:
            raise SafeShieldError(f"speed_cap must be 0 < lo <= hi, got {speed_cap}")
        if not 0.0 < start_distance[0] <= start_distance[1]:
            raise SafeShieldError(f"start_distance must be 0 < lo <= hi, got {start_distance}")
        if not reaction_delay >= 0.0:
            raise SafeShieldError(f"reaction_delay must be >= 0, got {reaction_delay}")
        if substep is not None and not substep > 0.0:
            raise SafeShieldError(f"substep must be > 0, got {substep}")
        self.names: tuple[str, ...] = KEYPOINTS
        self.a_max = np.array([bound_scale * acc[KEYPOINT_CLASS[n]] for n in KEYPOINTS])
        #: Speed bound per keypoint (m/s; ``inf``: none).
        self.v_max = np.full(len(KEYPOINTS), np.inf)
        if speed_bounds is not None:
            spd = _class_bounds(speed_bounds, "speed_bounds")
            self.v_max = np.array([spd[KEYPOINT_CLASS[n]] for n in KEYPOINTS])
        self._a_root = float(self.a_max[_ROOT].min())
        self.speed_cap = (float(speed_cap[0]), float(speed_cap[1]))
        self.start_distance = (float(start_distance[0]), float(start_distance[1]))
        self.reaction_delay = float(reaction_delay)
        self.target_link = int(target_link)
        self.substep = substep
        pose = standing_pose(np.array([1.5, 0.0, 1.3]), np.array([-1.0, 0.0, 0.0]), hanging=True)
        pose[_IW] = pose[_IE] + (FOREARM - FOREARM_SLACK) * _unit(pose[_IW] - pose[_IE])
        self.keypoints: dict[str, np.ndarray] = {
            n: np.repeat(pose[i][None], 2, axis=0) for i, n in enumerate(KEYPOINTS)
        }
        self.strategy: str | None = None
        self._ready = False

    # -- reset ------------------------------------------------------------------------------
    def on_env_reset(self, robot: RobotView, rng: np.random.Generator) -> None:
        """Start a new episode (called by the env's ``reset``).

        Draws the episode's seed from ``rng`` (the env's ``np_random``, so episodes follow the
        env's seed), reads the robot's EE and its links' bounding boxes from ``robot`` from then
        on, and keeps the start pose clear of the boxes.
        """

        def robot_state() -> tuple[float, np.ndarray, np.ndarray]:
            x, v = robot.ee_state()
            return robot.time(), x, v

        h = self.substep if self.substep is not None else robot.substep
        seed = int(rng.integers(2**63 - 1))
        self.reset(
            np.random.default_rng(seed), robot_state, h, robot.link_boxes(), robot.link_boxes
        )

    def reset(
        self,
        rng: np.random.Generator,
        robot_state: RobotState,
        h: float,
        obstacles: Sequence[tuple[np.ndarray, np.ndarray]] = (),
        robot_boxes: Callable[[], list[tuple[np.ndarray, np.ndarray]]] | None = None,
    ) -> None:
        """Start a new episode (the env-independent form of
        [`on_env_reset`][safeshield_env.testing.adversary.ChasingHuman.on_env_reset]).

        Parameters
        ----------
        rng : numpy.random.Generator
            The episode's only random source.
        robot_state : callable
            ``() -> (time, ee_position, ee_velocity)``: the robot now, on the env's clock.
        h : float
            Length (s) of the constant-acceleration sub-intervals.
        obstacles : sequence of (lo, hi)
            Axis-aligned boxes (robot links) the start pose keeps clear of.
        robot_boxes : callable, optional
            ``() -> [(lo, hi), ...]``: the robot links' boxes now. Read with every robot
            observation; in the attacks with the arm only, the trunk, the head and the other arm
            keep ``KEEP_OUT`` off them (braking at the bound), so that only the tracked arm
            can touch the robot.
        """
        if not h > 0:
            raise SafeShieldError(f"substep h must be > 0, got {h}")
        self.rng = rng
        self.h = float(h)
        self._robot_state = robot_state
        self._robot_boxes = robot_boxes
        self.strategy = self.strategies[int(rng.integers(len(self.strategies)))]
        t0, ee, ee_v = robot_state()
        self._obs_t = [float(t0)]
        self._obs_x = [np.array(ee, dtype=float)]
        self._obs_v = [np.array(ee_v, dtype=float)]
        self._obs_boxes = [robot_boxes() if robot_boxes is not None else list(obstacles)]
        self.v_cap = min(float(rng.uniform(*self.speed_cap)), float(self.v_max.min()))
        # Stand-off of the shoulder from the EE (horizontal, vertical) while attacking with the
        # arm: the arm (0.57 m plus the 0.19 m hand) reaches the EE, the trunk (0.13 m radius,
        # 0.2 m beside the shoulder) stays > 0.3 m off it.
        self.standoff = float(rng.uniform(0.42, 0.5))
        self.rise = float(rng.uniform(0.15, 0.35))
        self.body_fraction = float(rng.uniform(*BODY_FRACTION))
        pose, n = self._start_pose(rng, ee, obstacles)
        self.facing = -n
        self._pole_side = np.cross(self.facing, _Z)  # the right (tracked) arm's outer side
        speed = float(rng.uniform(0.0, 1.0))
        v0 = speed * _unit(rng.normal(size=3))
        self._X = [pose]
        self._V = [np.repeat(v0[None], len(KEYPOINTS), axis=0)]
        self._A: list[np.ndarray] = []
        self._init_strategy(rng)
        self._ready = True

    def _start_pose(
        self, rng: np.random.Generator, ee: np.ndarray, obstacles: Sequence
    ) -> tuple[np.ndarray, np.ndarray]:
        """A random start pose clear of the obstacles, and the unit vector EE -> human."""
        for attempt in range(200):
            az = rng.uniform(-np.deg2rad(100.0), np.deg2rad(100.0))
            n = np.array([math.cos(az), math.sin(az), 0.0])
            dist = rng.uniform(*self.start_distance) + 0.002 * attempt  # widen if crowded
            z = rng.uniform(max(SHOULDER_Z[0], 1.0), SHOULDER_Z[1] - 0.05)
            shoulder = np.array([ee[0] + dist * n[0], ee[1] + dist * n[1], z])
            pose = standing_pose(shoulder, -n, hanging=self.strategy == "lunge")
            if self.strategy != "lunge":  # arm raised towards the EE, as on guard
                pole = -_Z + 0.5 * np.cross(-n, _Z)
                pose[_IE], pose[_IW] = two_bone(shoulder, ee, pole, UPPER_ARM, FOREARM)
            if self.strategy == "sweep":  # the forearm pointing at the EE (the sweep's start)
                pose[_IW] = pose[_IE] + FOREARM * _unit(ee - pose[_IE])
            if _clearance(pose, obstacles) > 0.25:
                return pose, n
        return pose, n

    def _init_strategy(self, rng: np.random.Generator) -> None:
        s = self.strategy
        self._hold_until = -1.0  # random: end of the current piecewise-constant draw
        self._a_hold = np.zeros(3)
        self._bias = float(rng.uniform(0.5, 1.5))
        if s == "feint":
            self._phase = "approach"
            self._phase_end = float(rng.uniform(0.1, 0.5))
            self._hover = float(rng.uniform(*FEINT_HOVER))
            self._hover_since = 0.0
        if s == "sweep":
            self._side = 1.0 if rng.random() < 0.5 else -1.0  # plane tilt of the sweep
            self._amp = float(rng.uniform(0.6, 1.2))
            # The wrist's acceleration relative to the elbow, L (amp w^2 + amp^2 w^2), <= 60 m/s^2
            # leaves the elbow most of the hand's bound.
            self._omega = math.sqrt(60.0 / (FOREARM * self._amp * (1.0 + self._amp)))
        if s == "lunge":
            self._lunge_at = float(rng.uniform(0.0, 0.4))

    # -- motion interface -------------------------------------------------------------------
    def positions(self, time: float, names: tuple[str, ...] | None = None) -> np.ndarray:
        """Positions ``(len(names), 3)`` at env ``time`` (all keypoints when ``names`` is None)."""
        p = self.positions_many(np.array([float(time)]))[0]
        if names is None or tuple(names) == self.names:
            return p
        return p[[self.names.index(n) for n in names]]

    def positions_many(self, times: np.ndarray) -> np.ndarray:
        """Positions ``(len(times), 9, 3)`` at env ``times``, integrating further when needed."""
        return self._evaluate(np.asarray(times, dtype=float).reshape(-1), 0)

    def state(self, time: float) -> tuple[np.ndarray, np.ndarray]:
        """True positions and velocities ``(9, 3)`` at env ``time`` (for tests and diagnostics)."""
        t = np.array([float(time)])
        return self._evaluate(t, 0)[0], self._evaluate(t, 1)[0]

    def trajectory(self) -> dict[str, np.ndarray]:
        """The integrated trajectory so far: knot times ``t`` (N + 1,), positions and velocities
        ``pos``, ``vel`` (N + 1, 9, 3) at the knots, accelerations ``acc`` (N, 9, 3) per
        sub-interval."""
        self._check_ready()
        n = len(self._A)
        return {
            "t": np.arange(n + 1) * self.h,
            "pos": np.array(self._X),
            "vel": np.array(self._V),
            "acc": np.array(self._A).reshape(n, len(KEYPOINTS), 3),
        }

    # -- integration ------------------------------------------------------------------------
    def _check_ready(self) -> None:
        if not self._ready:
            raise SafeShieldError("ChasingHuman: call on_env_reset(env) or reset() first")

    def _evaluate(self, times: np.ndarray, order: int) -> np.ndarray:
        self._check_ready()
        if not np.all(np.isfinite(times)):
            raise SafeShieldError(f"motion times must be finite, got {times}")
        h = self.h
        q = times / h
        knot = np.rint(q)
        at_knot = np.abs(q - knot) * h <= TIME_EPS
        seg = np.where(at_knot, knot, np.floor(q)).astype(np.int64)
        need = int(max(np.max(np.where(at_knot, seg, seg + 1)), 0))
        self._extend(need)
        out = np.empty((times.size, len(KEYPOINTS), 3))
        for j, (t, k, is_knot) in enumerate(zip(times, seg, at_knot)):
            if k < 0:  # before the start: constant velocity, no acceleration
                tau = t  # counted from knot 0 (negative)
                x0, v0 = self._X[0], self._V[0]
                out[j] = x0 + v0 * tau if order == 0 else v0
            elif is_knot:
                out[j] = self._X[k] if order == 0 else self._V[k]
            else:
                tau = t - k * h
                x0, v0, a = self._X[k], self._V[k], self._A[k]
                out[j] = x0 + v0 * tau + 0.5 * a * tau * tau if order == 0 else v0 + a * tau
        return out

    def _observe(self) -> None:
        t, x, v = self._robot_state()
        if t > self._obs_t[-1] + TIME_EPS:
            self._obs_t.append(float(t))
            self._obs_x.append(np.array(x, dtype=float))
            self._obs_v.append(np.array(v, dtype=float))
            self._obs_boxes.append(
                self._robot_boxes() if self._robot_boxes is not None else self._obs_boxes[-1]
            )

    def _extend(self, n_knots: int) -> None:
        """Integrate until knot ``n_knots`` exists."""
        if len(self._X) > n_knots:
            return
        self._observe()
        h = self.h
        while len(self._X) <= n_knots:
            i = len(self._A)
            t_i = i * h
            # The latest observation old enough: never one taken after t_i.
            j = int(np.searchsorted(self._obs_t, t_i - self.reaction_delay + TIME_EPS)) - 1
            j = max(j, 0)
            age = t_i - self._obs_t[j]
            ee = self._obs_x[j] + self._obs_v[j] * max(age, 0.0)  # extrapolated from the past
            self._boxes = self._obs_boxes[j]
            a = self._decide(t_i, self._X[i], self._V[i], ee, self._obs_v[j])
            self._A.append(a)
            self._X.append(self._X[i] + self._V[i] * h + 0.5 * a * h * h)
            self._V.append(self._V[i] + a * h)

    # -- decisions --------------------------------------------------------------------------
    def _decide(
        self, t: float, x: np.ndarray, v: np.ndarray, ee: np.ndarray, ee_v: np.ndarray
    ) -> np.ndarray:
        """Accelerations (9, 3) of the sub-interval starting at ``t``, each within its bound."""
        s = self.strategy
        if s == "elbow" and self._boxes:
            # Chase the centre of a robot link's box (as last observed) instead of the EE.
            lo, hi = self._boxes[self.target_link + 1]
            ee, ee_v = 0.5 * (lo + hi), np.zeros(3)
        if s in ("lunge", "random"):
            if s == "lunge":
                a_root = self._lunge(t, x, v, ee, ee_v)
            else:
                a_root = self._keep_out(x, v, self._random(t, x, v, ee))
            a = np.repeat(a_root[None], len(KEYPOINTS), axis=0)  # rigid, arm included
        else:
            a_root = self._keep_out(x, v, self._root(t, x, v, ee, ee_v))
            if s == "sweep":
                a_e, a_w = self._sweep(t, x, v, a_root, ee, ee_v)
            else:
                a_w = self._wrist(t, x, v, a_root, ee, ee_v)
                a_e = self._elbow(x, v, a_root, a_w)
                if float(np.linalg.norm(a_e)) > self.a_max[_IE]:
                    # The elbow cannot follow: slow the wrist (relative to the body) until it can,
                    # rather than let the arm lose its shape.
                    lo, hi = 0.0, 1.0
                    for _ in range(8):
                        mid = 0.5 * (lo + hi)
                        a_mid = a_root + mid * (a_w - a_root)
                        ok = np.linalg.norm(self._elbow(x, v, a_root, a_mid)) <= self.a_max[_IE]
                        lo, hi = (mid, hi) if ok else (lo, mid)
                    a_w = a_root + lo * (a_w - a_root)
                    a_e = self._elbow(x, v, a_root, a_w)
                a_e = _clip_norm(a_e, self.a_max[_IE])
                a_w = self._rigid_forearm(x, v, a_e, a_w - a_e)
            a = np.empty((len(KEYPOINTS), 3))
            a[_ROOT] = a_root
            a[_IE], a[_IW] = a_e, a_w
        # The bounds are enforced here whatever the strategy computed.
        for k in range(len(KEYPOINTS)):
            a[k] = _keep_speed(v[k], _clip_norm(a[k], self.a_max[k]), self.v_max[k], self.h)
        return a

    def _keep_out(self, x: np.ndarray, v: np.ndarray, a_root: np.ndarray) -> np.ndarray:
        """``a_root``, unless the trunk, head or other arm would come within ``KEEP_OUT`` of
        the robot's boxes (braking at the bound included): then away from them at the bound."""
        if not self._boxes:
            return a_root
        gap, away = _nearest_box(x, self._boxes, arm=False)
        closing = max(-float(v[_IS] @ away), 0.0)
        brake = closing * closing / (2.0 * BRAKE_FRACTION * self._a_root)
        if gap - brake >= KEEP_OUT:
            return a_root
        return self._a_root * away

    def _shoulder_goal(self, x: np.ndarray, ee: np.ndarray, extra: float = 0.0) -> np.ndarray:
        """Where the shoulder stands to reach the EE: the stand-off on the human's own side."""
        side = x[_IS] - ee
        n = _unit(np.array([side[0], side[1], 0.0]), -self.facing)
        goal = ee + (self.standoff + extra) * n
        goal[2] = min(max(ee[2] + self.rise, SHOULDER_Z[0]), SHOULDER_Z[1])
        return goal

    def _root(
        self, t: float, x: np.ndarray, v: np.ndarray, ee: np.ndarray, ee_v: np.ndarray
    ) -> np.ndarray:
        extra = 0.0
        if self.strategy == "feint":
            self._feint_phase(t, ee_v)
            extra = {"approach": self._hover, "lunge": 0.0, "retreat": 0.5}[self._phase]
        goal = self._shoulder_goal(x, ee, extra)
        # Below the bound of the elbow, which must follow the body and still shape the arm.
        a_lim = self.body_fraction * self._a_root
        return steer(x[_IS], v[_IS], goal, ee_v, a_lim, self.v_cap, self.h)

    def _reach(self, x: np.ndarray, target: np.ndarray) -> np.ndarray:
        """``target`` clamped to the arm's reach (an annulus about the current shoulder)."""
        d = target - x[_IS]
        lo, hi = MIN_REACH, 0.9 * (UPPER_ARM + FOREARM)
        n = float(np.linalg.norm(d))
        if lo <= n <= hi:
            return target
        return x[_IS] + _unit(d, -self.facing) * min(max(n, lo), hi)

    def _wrist(
        self, t: float, x: np.ndarray, v: np.ndarray, a_root: np.ndarray, ee: np.ndarray,
        ee_v: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """The wrist leads: bang-bang at its bound at the EE (or its lead point), limited relative
        to the body so that the elbow can follow."""
        s, h, a_w, cap = self.strategy, self.h, float(self.a_max[_IW]), self.v_cap
        w, vw = x[_IW], v[_IW]
        if s == "lead":
            to_go = min(float(np.linalg.norm(ee - w)) / max(float(np.linalg.norm(vw)), cap), 0.4)
            goal = ee + ee_v * to_go
        elif s == "feint":
            away = _unit(w - ee, -self.facing)
            goal = ee + {"approach": self._hover, "lunge": 0.0, "retreat": 0.8}[self._phase] * away
        else:
            goal = ee
        reach = self._reach(x, goal)
        a = steer(w, vw, reach, v[_IS] if reach is not goal else ee_v, a_w, cap, h)
        return a_root + _clip_norm(a - a_root, WRIST_RELATIVE)

    def _feint_phase(self, t: float, ee_v: np.ndarray) -> None:
        """Advance the feint's phases: approach and hover, lunge, reverse, ... The hover ends
        early, in a lunge, as soon as the robot is seen moving (an ambush)."""
        ambush = (
            self._phase == "approach"
            and t - self._hover_since >= FEINT_MIN_HOVER
            and float(np.linalg.norm(ee_v)) > FEINT_TRIGGER_SPEED
        )
        if t >= self._phase_end or ambush:
            rng = self.rng
            nxt = {"approach": "lunge", "lunge": "retreat", "retreat": "approach"}[self._phase]
            self._phase = nxt
            lo, hi = {"approach": (0.1, 0.4), "lunge": (0.05, 0.3), "retreat": (0.05, 0.25)}[nxt]
            self._phase_end = t + float(rng.uniform(lo, hi))
            self._hover = float(rng.uniform(*FEINT_HOVER))
            self._hover_since = t

    def _random(self, t: float, x: np.ndarray, v: np.ndarray, ee: np.ndarray) -> np.ndarray:
        """Rigid body, piecewise-constant accelerations at the bound in random directions biased
        to bring the wrist to the EE; braking at the bound above the speed cap. The body keeps to
        its side of the EE, at the stand-off or further (an attack with the arm only): outside
        that region it steers back at the bound."""
        a_lim, s_ = self._a_root, x[_IS]
        side = np.array([s_[0] - ee[0], s_[1] - ee[1], 0.0])
        dist = float(np.linalg.norm(side))
        along = float(side @ -self.facing)  # towards the side the human came from
        off = (
            dist < self.standoff or along < 0.5 * self.standoff or dist > RANDOM_RANGE
            or not SHOULDER_Z[0] <= s_[2] <= SHOULDER_Z[1]
        )  # fmt: skip
        if off:
            self._hold_until = t  # a fresh random draw once back
            goal = self._shoulder_goal(x, ee, 0.1)
            return steer(s_, v[_IS], goal, np.zeros(3), a_lim, self.v_cap, self.h)
        if float(np.linalg.norm(v[_IS])) > self.v_cap:
            return -a_lim * _unit(v[_IS])
        if t >= self._hold_until:
            g = _unit(self.rng.normal(size=3))
            goal = ee + (s_ - x[_IW])  # the shoulder where the wrist would be at the EE
            goal[2] = min(max(goal[2], SHOULDER_Z[0]), SHOULDER_Z[1])
            self._a_hold = a_lim * _unit(g + self._bias * _unit(goal - s_))
            self._hold_until = t + float(self.rng.uniform(0.02, 0.12))
        return self._a_hold.copy()

    def _elbow(
        self, x: np.ndarray, v: np.ndarray, a_root: np.ndarray, a_w: np.ndarray
    ) -> np.ndarray:
        """Track the two-bone elbow of the current shoulder and wrist: PD plus the feedforward
        of the elbow's motion over the sub-interval (the shoulder and wrist accelerations known)."""
        pole = -_Z + 0.5 * self._pole_side
        h = self.h

        def elbow_at(tau: float) -> np.ndarray:
            s = x[_IS] + v[_IS] * tau + 0.5 * a_root * tau * tau
            w = x[_IW] + v[_IW] * tau + 0.5 * a_w * tau * tau
            return two_bone(s, w, pole, UPPER_ARM, FOREARM)[0]

        e_m, e_0, e_p = elbow_at(-h), elbow_at(0.0), elbow_at(h)
        e_dot = (e_p - e_m) / (2.0 * h)
        e_ddot = (e_p - 2.0 * e_0 + e_m) / (h * h)
        return e_ddot + SHAPE_KP * (e_0 - x[_IE]) + SHAPE_KD * (e_dot - v[_IE])

    def _sweep(
        self, t: float, x: np.ndarray, v: np.ndarray, a_root: np.ndarray, ee: np.ndarray,
        ee_v: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Elbow beside the EE; the forearm swings about it, through the EE, side to side."""
        toward = _unit(np.array([ee[0] - x[_IS][0], ee[1] - x[_IS][1], 0.0]), self.facing)
        lateral = np.cross(_Z, toward)  # horizontal, across the line human -> EE
        e_goal = self._reach_elbow(x, ee - 0.15 * toward + 0.12 * self._pole_side)
        a_e = steer(x[_IE], v[_IE], e_goal, ee_v, float(self.a_max[_IE]), self.v_cap, self.h)
        a_e = a_root + _clip_norm(a_e - a_root, ELBOW_RELATIVE)
        # Forearm direction: theta(t) in the sweep plane (u1, u2), u1 pointing at the EE.
        u1 = _unit(ee - x[_IE], toward)
        u2 = _unit(lateral + self._side * 0.3 * _Z - (lateral @ u1) * u1, lateral)
        # The amplitude ramps up over SWEEP_RAMP s from a forearm pointing at the EE, the pose
        # of the start, so that the arm keeps its shape from the first sub-interval on.
        om, ramp = self._omega, min(t / SWEEP_RAMP, 1.0)
        amp, amp_d = self._amp * ramp, (self._amp / SWEEP_RAMP if t < SWEEP_RAMP else 0.0)
        sn, cs = math.sin(om * t), math.cos(om * t)
        th = amp * sn
        th_d = amp_d * sn + amp * om * cs
        th_dd = 2.0 * amp_d * om * cs - amp * om * om * sn
        c, s_ = math.cos(th), math.sin(th)
        d = FOREARM * (c * u1 + s_ * u2)
        d_dot = FOREARM * th_d * (-s_ * u1 + c * u2)
        d_ddot = FOREARM * (th_dd * (-s_ * u1 + c * u2) - th_d * th_d * (c * u1 + s_ * u2))
        rel, rel_v = x[_IW] - x[_IE], v[_IW] - v[_IE]
        a_e = _clip_norm(a_e, self.a_max[_IE])
        swing = d_ddot + SHAPE_KP * (d - rel) + SHAPE_KD * (d_dot - rel_v)
        return a_e, self._rigid_forearm(x, v, a_e, swing)

    def _rigid_forearm(
        self, x: np.ndarray, v: np.ndarray, a_e: np.ndarray, swing: np.ndarray
    ) -> np.ndarray:
        """Wrist acceleration: the elbow's, plus what keeps the forearm's length (first), plus
        as much of the desired swing about the elbow as the hand's bound leaves.

        The hand's bound exceeds the elbow's, so the wrist can always follow the elbow: the
        forearm (hence the physical hand) keeps its length whatever the elbow does.
        """
        r, r_v = x[_IW] - x[_IE], v[_IW] - v[_IE]
        length = float(np.linalg.norm(r))
        u = _unit(r)
        rate = float(r_v @ u)
        # Radial: centripetal term of the rotation plus a stiff PD on the length.
        tangential_sq = max(float(r_v @ r_v) - rate * rate, 0.0)
        radial = -tangential_sq / max(length, 1e-6) + LENGTH_KP * (FOREARM - length)
        radial -= LENGTH_KD * rate
        a = _clip_norm(a_e + radial * u, float(self.a_max[_IW]))
        free = swing - (swing @ u) * u  # only rotations: the length is the radial part's job
        return a + _scale_into_ball(a, free, float(self.a_max[_IW])) * free

    def _reach_elbow(self, x: np.ndarray, target: np.ndarray) -> np.ndarray:
        """``target`` clamped to within the upper arm's length of the shoulder."""
        d = target - x[_IS]
        n = float(np.linalg.norm(d))
        return target if n <= UPPER_ARM else x[_IS] + d * (UPPER_ARM / n)

    def _lunge(
        self, t: float, x: np.ndarray, v: np.ndarray, ee: np.ndarray, ee_v: np.ndarray
    ) -> np.ndarray:
        """Rigid charge, chest first: the torso's middle goes to the EE after a short wait."""
        if t < self._lunge_at:
            # on guard: brake to a standstill before the charge
            return steer(x[_IS], v[_IS], x[_IS], np.zeros(3), self._a_root, self.v_cap, self.h)
        mid = 0.5 * (x[KEYPOINTS.index("neck")] + x[KEYPOINTS.index("pelvis")])
        goal = ee.copy()
        # the shoulder (hence the pelvis) stays in its height range: a crouch, not a dive
        shoulder_z = goal[2] + x[_IS][2] - mid[2]
        goal[2] += min(max(shoulder_z, SHOULDER_Z[0]), SHOULDER_Z[1]) - shoulder_z
        return steer(mid, v[_IS], goal, ee_v, self._a_root, self.v_cap, self.h)


def _scale_into_ball(a: np.ndarray, d: np.ndarray, bound: float) -> float:
    """Largest ``s`` in [0, 1] with ``|a + s d| <= bound`` (``|a| <= bound`` given)."""
    dd = float(d @ d)
    if dd == 0.0:
        return 0.0
    ad = float(a @ d)
    c = float(a @ a) - bound * bound
    s = (-ad + math.sqrt(max(ad * ad - dd * c, 0.0))) / dd
    return min(max(s, 0.0), 1.0)


#: Body segments (keypoint a, keypoint b, radius m, extension beyond b m), as the env's capsules;
#: the first two are the tracked arm.
_SEGMENTS: tuple[tuple[str, str, float, float], ...] = (
    ("shoulder", "elbow", 0.05, 0.0),
    ("elbow", "wrist", 0.04, 0.15),
    ("other_shoulder", "other_elbow", 0.05, 0.0),
    ("other_elbow", "other_wrist", 0.04, 0.15),
    ("pelvis", "neck", 0.13, 0.0),
    ("head", "head", 0.10, 0.0),
)


def _sample_body(pose: np.ndarray, arm: bool) -> tuple[np.ndarray, np.ndarray]:
    """Points (M, 3) along the body's segments (the tracked arm's only if ``arm``) and their
    radii (M,)."""
    s = np.linspace(0.0, 1.0, 7)[:, None]
    pts, rad = [], []
    for a, b, r, ext in _SEGMENTS if arm else _SEGMENTS[2:]:
        pa, pb = pose[KEYPOINTS.index(a)], pose[KEYPOINTS.index(b)]
        pb = pb + ext * _unit(pb - pa, np.zeros(3))
        pts.append(pa + s * (pb - pa))
        rad.append(np.full(len(s), r))
    return np.concatenate(pts), np.concatenate(rad)


def _clearance(
    pose: np.ndarray, boxes: Sequence[tuple[np.ndarray, np.ndarray]], arm: bool = True
) -> float:
    """Smallest gap (m) between the body's capsules (sampled) and the boxes (inf: no boxes)."""
    return _nearest_box(pose, boxes, arm)[0]


def _nearest_box(
    pose: np.ndarray, boxes: Sequence[tuple[np.ndarray, np.ndarray]], arm: bool
) -> tuple[float, np.ndarray]:
    """Smallest gap between the body and the boxes, and the unit vector from the box to the body
    there (horizontal away from the box centre when the point is inside it)."""
    p, r = _sample_body(pose, arm)
    best, away = math.inf, np.zeros(3)
    for lo, hi in boxes:
        q = np.minimum(np.maximum(p, lo), hi)  # nearest box points
        d = np.linalg.norm(p - q, axis=1) - r
        k = int(np.argmin(d))
        if d[k] < best:
            best = float(d[k])
            fallback = p[k] - 0.5 * (lo + hi)
            fallback[2] = 0.0
            away = _unit(p[k] - q[k], _unit(fallback, np.array([1.0, 0.0, 0.0])))
    return best, away
