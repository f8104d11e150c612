"""The ground-truth contact monitor: whether a robot link touches a person's collision capsules
while the robot moves, at every physics substep (PyBullet closest points). This is the figure
that says whether safety held; neither the policies nor the shield ever read it."""

from __future__ import annotations

import numpy as np

from safeshield_env.sim.human_body import HumanBody
from safeshield_env.sim.robot import SimRobot


class ContactMonitor:
    """Contacts between the robot and the people's bodies over each control step.

    The scene (the body and, under dynamic control, the arm's copy) is posed only where
    something looks at it: this monitor's query at a substep, and the step's end
    (observations, rendering, distances). Neither takes part in the physics, so skipping the
    intermediate poses changes nothing but the time.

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
    """

    def __init__(
        self, robot: SimRobot, body: HumanBody | None, substeps: int, defer_scene: bool = True
    ):
        self.robot, self.body = robot, body
        self.substeps = int(substeps)
        self.defer_scene = defer_scene
        #: Whether the current (last) control step had a contact while moving.
        self.contact = False
        self._poses = None

    def begin_step(self, time: float, dt: float) -> None:
        """A control step from env ``time`` starts: the bodies' poses at its substeps."""
        self.contact = False
        if self.body is not None:
            h = dt / self.substeps
            self._poses = self.body.poses(time + h * np.arange(1, self.substeps + 1))

    def substep(self, i: int, moving: bool) -> None:
        """After substep ``i`` (1 to n): query the parts some link can reach, while moving."""
        body = self.body
        check = body is not None and moving and not self.contact
        near = None
        if check:
            # only the parts some link could reach are queried; none: no contact possible
            near = body.near(self.robot.arm.link_frames(), self._poses, i - 1)
            check = bool(np.count_nonzero(near))
        if check or i == self.substeps:
            # a query needs the scene now; the step's end only when something looks
            later = not check and self.defer_scene
            self.robot.show(defer=later)
            if body is not None:
                body.set_pose(self._poses, i - 1, defer=later)
        if check and body.in_contact(near):
            self.contact = True
