"""The ground-truth contact monitor: whether a robot link touches a person's collision capsules
while the robot moves, at every physics substep and between them (PyBullet closest points).
This is the figure that says whether safety held; neither the policies nor the shield ever
read it.

Between samples. The physics runs at the substep instants only, but a fast hand can
pass through a link between two of them. The monitor therefore also checks every substep's
interval ``(t_{i-1}, t_i]`` by conservative advancement, sound under these bounds:

- *The robot* moves on a straight line in joint space over the interval: exact under
  ``control: kinematic`` (the joints are set on the step's path, linear in time); under
  ``control: dynamic`` the line between the physics states at the two samples, which is what
  PyBullet's semi-implicit integrator does over a step (constant joint velocity
  ``(q_i - q_{i-1}) / h``; the frozen fingers are held where the sample has them). Every
  point of the link collision shapes (inside ``HumanBody.link_spheres``) then moves by at most
  ``R = sum_k |dq_k| lever_k`` (``_joint_levers``: per joint, the largest distance from its
  axis to a point of a sphere it moves, whatever the joints).
- *The person*: every keypoint stays within ``acc h^2 / 8 + jump h / 4`` of the chord between
  its two samples, with the motion source's acceleration bound ``acc`` and velocity jumps
  ``jump`` (``safeshield_env.sim.human_body.motion_deviation_bounds``: exact for recordings,
  whose cubic spline has piecewise linear acceleration; the stated ``HUMAN_ACCEL_BOUND`` where a
  source gives none); ``HumanBody.sweep_bounds`` turns that into per-part ``lin, dev`` (every
  capsule point within ``lin s / h + dev`` of its place at either end).

Distances change no faster than the points move, so with the distances ``d_a``, ``d_b`` of a
part at the two ends the part cannot touch the robot in between if
``d_a + d_b > R + lin + 2 dev`` (or ``d_b > R + lin + dev`` from one end). Where the test
cannot clear a part the interval is bisected (robot on its line, the person at the
intermediate time from the motion source), each midpoint checked for contact as a sample is,
down to ``MIN_DEPTH`` (so every 1/16 of the substep is checked exactly there) and further
while a contact deeper than ``DEPTH_TOL`` could hide, at most ``MAX_DEPTH`` levels. So: every
contact at a sample or at an ``h / 2^MIN_DEPTH`` instant is counted, and between them every
contact deeper than ``DEPTH_TOL`` (or the ``MAX_DEPTH`` leaf's bound; ``unresolved`` counts
the leaves that reached it). Beside a person out of reach nothing changes: the pruning by
bounding spheres (``HumanBody.near_within``, grown by these displacements) rules every part out
and no query is made (under ``control: kinematic`` one such test at the first substep covers
the whole step, whose joint line is known from it).

What is left: a contact between two checked instants at most ``DEPTH_TOL`` deep (or the
``MAX_DEPTH`` leaf's bound), and whatever a motion source does beyond its stated bound.
``ResampledContactMonitor`` (brute-force resampling, no bound) is the reference the checks
compare with (``benchmarks/contact_resampling.py``, ``tests/sim/test_contact_monitor_sampling.py``).
"""

from __future__ import annotations

import numpy as np

from safeshield_env.sim.human_body import BodyPoses, HumanBody
from safeshield_env.sim.robot import SimRobot
from safeshield_env.sim.simulation import pybullet

#: Bisection levels always reached in an interval the bound cannot clear (2^4 = 16 checked
#: instants per substep there).
MIN_DEPTH = 4
#: Largest bisection depth (2^8 = 256 instants per substep).
MAX_DEPTH = 8
#: Penetration (m) a contact between two checked instants may hide below once ``MIN_DEPTH`` is
#: reached: shallower than this, the interval is not split further.
DEPTH_TOL = 1e-4
#: Added (m) to the distance queries' caps, so that a capped distance is above the test's need.
CAP_SLACK = 1e-3


def _joint_levers(robot: SimRobot, body: HumanBody) -> np.ndarray:
    """Per arm joint (``model`` order): an upper bound (m) on the distance from its axis to any
    point of the bounding spheres of the links it moves, whatever the joints (a prismatic
    joint: 1, its points move as fast as it does). Along the tree from the joint's link to a
    descendant, the distance between a link's frame origin and its parent's is fixed for
    revolute and fixed joints (a joint's axis runs through its child's frame origin); a
    prismatic joint on the way adds its range."""
    arm = robot.arm
    sim, uid = arm.sim, arm.body
    n = sim.num_joints(uid)
    info = [pybullet.getJointInfo(uid, j, physicsClientId=sim._id) for j in range(n)]
    parent = [int(i[16]) for i in info]
    prismatic = [i[2] == pybullet.JOINT_PRISMATIC for i in info]
    ranges = [abs(float(i[9]) - float(i[8])) for i in info]
    origin = sim.link_frames(uid, list(range(n)))[:, :3]
    centres, radii, _ = body.link_spheres
    # from a link's origin to its sphere's far side
    extent = np.linalg.norm(centres, axis=1) + radii
    step = np.zeros(n)
    for j in range(n):
        if parent[j] >= 0:
            step[j] = float(np.linalg.norm(origin[j] - origin[parent[j]]))
            step[j] += ranges[j] if prismatic[j] else 0.0
    levers = []
    for k in arm.joints:
        if prismatic[k]:
            levers.append(1.0)
            continue
        best = 0.0
        for j in range(n):
            # path length from link k's origin down to link j's (None: j is not below k)
            length, m = 0.0, j
            while m != k and m >= 0:
                length += step[m]
                m = parent[m]
            if m != k:
                continue
            best = max(best, length + float(extent[j]))
        levers.append(best)
    return np.array(levers) * (1.0 + 1e-9) + 1e-9


class ContactMonitor:
    """Contacts between the robot and the people's bodies over each control step.

    The scene (the body and, under dynamic control, the arm's copy) is posed only where
    something looks at it: this monitor's query at a substep, and the step's end
    (observations, rendering, distances). Neither takes part in the physics, so skipping the
    intermediate poses changes nothing but the time. Where the check between samples (module
    notes) poses the scene at other instants, it is put back to the substep's pose exactly.

    Parameters
    ----------
    robot : SimRobot
        The robot.
    body : HumanBody or None
        The people's collision capsules (None: nobody to touch).
    substeps : int
        Physics substeps per control step.
    defer_scene : bool
        Pose the scene at the step's end only when something looks (False in the GUI, which
        shows it all the time).
    between : bool
        Also check between the samples (module notes); False: at the samples only (the
        monitor as it was before the check between them; for comparisons).

    Attributes
    ----------
    contact : bool
        Whether the current (last) control step had a contact while moving.
    stats : dict of str to int
        Work of the check between samples: ``intervals`` (substeps whose sweep some part
        could reach), ``queried`` (those needing distance queries), ``midpoints`` (instants
        checked between samples), ``found`` (contacts found between samples only),
        ``unresolved`` (``MAX_DEPTH`` leaves left uncleared).
    """

    def __init__(
        self,
        robot: SimRobot,
        body: HumanBody | None,
        substeps: int,
        defer_scene: bool = True,
        between: bool = True,
    ):
        self.robot, self.body = robot, body
        self.substeps = int(substeps)
        self.defer_scene = defer_scene
        self.between = between
        self.contact = False
        self._poses: BodyPoses | None = None
        self._kinematic = robot.config.control == "kinematic"
        self._levers = _joint_levers(robot, body) if body is not None else None
        self._time, self._h = 0.0, 0.0
        self._next_start: float | None = None  # where the step after this one starts
        self._q_last: np.ndarray | None = None  # the joints at the last sample
        self._q_prev: np.ndarray | None = None
        #: (time, per-part distance lower bounds) at the last sample where some were queried
        self._cache: tuple[float, np.ndarray] | None = None
        self._lin = self._dev = self._grow = self._grow_step = None
        self._step_clear = False
        self._times = self._poses_kp = self._kp_start = None
        self._start: BodyPoses | None = None
        self.stats = dict.fromkeys(("intervals", "queried", "midpoints", "found", "unresolved"), 0)

    def begin_step(self, time: float, dt: float) -> None:
        """A control step from env ``time`` starts: the bodies' poses at its substeps."""
        self.contact = False
        n = self.substeps
        h = dt / n
        continuing = self._next_start is not None and time == self._next_start
        self._time, self._h, self._next_start = time, h, time + dt
        # the joints at the step's start: where the last step left them, else (a reset) the
        # arm's own (the physics was reset to them)
        if not continuing or self._q_last is None:
            self._q_last = np.array(self.robot.arm.q, dtype=float)
            self._cache = None
        if self.body is not None:
            times = time + h * np.arange(1, n + 1)
            last = None if self._poses is None else self._times[-1]
            self._poses = self.body.poses(times)
            self._start = None  # the body at the step's start (made when needed)
            if self.between:
                if continuing and last == time:
                    start = self._poses_kp[-1]
                else:
                    self._start = self.body.poses_between(np.array([time]))
                    start = self._start.keypoints[0]
                self._kp_start, self._poses_kp = start, self._poses.keypoints
                # (_grow_step: how far a part can get from its place at any sample over the
                # whole step)
                self._lin, self._dev, self._grow, self._grow_step = self.body.sweep_bounds(
                    start, self._poses_kp, h, time
                )
                self._step_clear = False
            self._times = times

    def substep(self, i: int, moving: bool, q: np.ndarray | None = None) -> None:
        """After substep ``i`` (1 to n) with the arm's joints at ``q``: query the parts some
        link can reach, while moving, at the sample and (``between``) since the last one."""
        body = self.body
        q_prev = self._q_last
        if q is not None:
            # (the robot's arrays are fresh every substep and never written to: no copy)
            self._q_prev, self._q_last = q_prev, q
        check = body is not None and moving and not self.contact
        near = swept = None
        reach = 0.0
        if check:
            frames = self.robot.arm.link_frames()
            # only the parts some link could reach are queried; none: no contact possible
            near = body.near(frames, self._poses, i - 1)
            if self.between and q is not None and not self._step_clear:
                if i == 1 and self._kinematic and self.substeps > 1:
                    # Kinematic: the whole step's line is n times this substep's, so one test
                    # from this sample (every link point within the step's sweep of here,
                    # every part within its intervals' bounds summed) usually clears it all.
                    whole, _ = body.near_within(
                        frames, self._poses, 0, self._grow_step, q, q_prev, self._levers,
                        self.substeps,
                    )  # fmt: skip
                    self._step_clear = not np.count_nonzero(whole)
                if not self._step_clear:
                    # the parts some link could reach since the last sample; none: clear
                    swept, reach = body.near_within(
                        frames, self._poses, i - 1, self._grow[i - 1], q, q_prev, self._levers
                    )
                    if not np.count_nonzero(swept):
                        swept = None
            check = bool(np.count_nonzero(near))
        if check or i == self.substeps:
            # a query needs the scene now; the step's end only when something looks
            later = not check and self.defer_scene
            self.robot.show(defer=later)
            if body is not None:
                body.set_pose(self._poses, i - 1, defer=later)
        if check and body.in_contact(near):
            self.contact = True
        elif swept is not None and self._between(i, swept, reach):
            self.contact = True
            self.stats["found"] += 1

    def _sample_time(self, i: int) -> float:
        """Env time of sample ``i`` (0: the step's start)."""
        return self._time if i == 0 else float(self._times[i - 1])

    def _sample(self, i: int) -> tuple[BodyPoses, int]:
        """The body's poses and row at sample ``i`` (0: the step's start)."""
        if i > 0:
            return self._poses, i - 1
        if self._start is None:
            self._start = self.body.poses_between(np.array([self._time]))
        return self._start, 0

    # -- between the samples -------------------------------------------------------------------
    def _between(self, i: int, parts: np.ndarray, reach: float) -> bool:
        """Whether a part of ``parts`` touches the robot strictly between samples ``i - 1``
        and ``i`` (module notes); the scene is left at sample ``i``."""
        body, stats = self.body, self.stats
        stats["intervals"] += 1
        lin, dev = self._lin[i - 1], self._dev[i - 1]
        # the scene at sample i (the sample's own check may not have posed it)
        self.robot.show(defer=False)
        body.set_pose(self._poses, i - 1)
        one_sided = reach + lin + dev
        d_b = body.distances(parts, one_sided + CAP_SLACK)
        t_b = self._sample_time(i)
        cached = self._cache
        self._cache = (t_b, d_b)
        left = parts & ~(d_b > one_sided)
        if not np.count_nonzero(left):
            return False
        stats["queried"] += 1
        saved = self._save_robot()
        try:
            t_a = self._sample_time(i - 1)
            d_a = None
            if cached is not None and cached[0] == t_a:
                d_a = cached[1]
                if np.isnan(d_a[left]).any():
                    d_a = None
            if d_a is None:
                self._pose_at(i, 0.0, *self._sample(i - 1))
                d_a = body.distances(left, reach + lin + 2.0 * dev + CAP_SLACK)
            kp_a = self._kp_start if i == 1 else self._poses_kp[i - 2]
            kp_b = self._poses_kp[i - 1]
            return self._bisect(i, left, 0.0, 1.0, kp_a, kp_b, d_a, d_b, 1, reach)
        finally:
            self._restore_robot(saved)
            body.set_pose(self._poses, i - 1)

    def _bisect(self, i, parts, sa, sb, kp_a, kp_b, d_a, d_b, depth, reach) -> bool:
        """Conservative advancement on the fractions ``[sa, sb]`` of substep ``i``: True at a
        contact found at a midpoint."""
        body = self.body
        span = sb - sa
        lin, dev, _, _ = body.sweep_bounds(kp_a, kp_b[None], self._h * span, self.time_at(i, sa))
        need = reach * span + lin[0] + 2.0 * dev[0]
        left = parts & ~(d_a + d_b > need)
        if not np.count_nonzero(left):
            return False
        if depth > MIN_DEPTH:
            hidden = float(np.max(np.where(left, need - d_a - d_b, -np.inf))) / 2.0
            if hidden <= DEPTH_TOL:
                return False
            if depth > MAX_DEPTH:
                self.stats["unresolved"] += 1
                return False
        sm = 0.5 * (sa + sb)
        poses = self._pose_at(i, sm)
        self.stats["midpoints"] += 1
        if body.in_contact(left):
            return True
        d_m = body.distances(left, need + CAP_SLACK)
        kp_m = poses.keypoints[0]
        return self._bisect(i, left, sa, sm, kp_a, kp_m, d_a, d_m, depth + 1, reach) or (
            self._bisect(i, left, sm, sb, kp_m, kp_b, d_m, d_b, depth + 1, reach)
        )

    def time_at(self, i: int, s: float) -> float:
        """Env time at fraction ``s`` of substep ``i`` of the current step."""
        return self._time + self._h * (i - 1 + s)

    def joints_at(self, s: float) -> np.ndarray:
        """The joints at fraction ``s`` of the current substep (its straight line)."""
        return self._q_prev + (self._q_last - self._q_prev) * s

    def _pose_at(self, i: int, s: float, sample: BodyPoses | None = None, row: int = 0):
        """Pose the scene at fraction ``s`` of substep ``i`` (the arm on its line, the body
        from the motion at that time, or ``sample``'s row ``row``); returns the body poses."""
        arm = self.robot.arm
        arm.sim.reset_joints(arm.body, arm.joints, self.joints_at(s).tolist(), None)
        poses = sample
        if poses is None:
            poses = self.body.poses_between(np.array([self.time_at(i, s)]))
        self.body.set_pose(poses, row)
        return poses

    def _save_robot(self):
        """The scene's arm as it is (to put back exactly after posing it elsewhere)."""
        arm = self.robot.arm
        if not self._kinematic:
            return None  # the physics' state is the truth: ``show`` puts it back
        return arm.sim.joint_state_lists(arm.body, arm.dofs)

    def _restore_robot(self, saved) -> None:
        arm = self.robot.arm
        if saved is None:
            self.robot.show(defer=False)
        else:
            arm.sim.reset_joints(arm.body, arm.dofs, saved[0], saved[1])


class ResampledContactMonitor(ContactMonitor):
    """A brute-force reference for checks only (``benchmarks/contact_resampling.py``, the
    tests): at ``resample`` instants evenly spread over every substep (its sample the last),
    the scene posed there (the arm on its straight line, the body from the motion) and the
    parts its links' bounding spheres reach queried; no bound between them."""

    def __init__(self, robot, body, substeps, defer_scene=True, resample: int = 16):
        super().__init__(robot, body, substeps, defer_scene, between=False)
        self.resample = int(resample)

    def substep(self, i: int, moving: bool, q: np.ndarray | None = None) -> None:
        body = self.body
        if body is None or not moving or self.contact or q is None:
            super().substep(i, moving, q)
            return
        self._q_prev, self._q_last = self._q_last, q
        arm = self.robot.arm
        saved = self._save_robot()
        self.robot.show(defer=False)
        try:
            for j in range(1, self.resample + 1):
                if j < self.resample:
                    poses = self._pose_at(i, j / self.resample)
                    row = 0
                else:
                    self._restore_robot(saved)
                    body.set_pose(self._poses, i - 1)
                    poses, row = self._poses, i - 1
                frames = arm.sim.link_frames(arm.body, arm.links[1:])
                near = body.near(frames, poses, row)
                if np.count_nonzero(near) and body.in_contact(near):
                    self.contact = True
                    break
        finally:
            self._restore_robot(saved)
            body.set_pose(self._poses, i - 1)
