"""The people of the scene: who they are (a scenario's draw, a placed recording, a given
motion), their collision bodies and the sensor that measures them, per episode."""

from __future__ import annotations

import numpy as np

from safeshield_env.contracts import MotionSource, RobotView
from safeshield_env.envs.config import EnvConfig
from safeshield_env.errors import SafeShieldError
from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import ARM, HumanMotion, place
from safeshield_env.human.scenario import Scenario
from safeshield_env.human.sensor import Measurement, Sensor
from safeshield_env.sim.human_body import HumanBody
from safeshield_env.sim.simulation import Simulation


class People:
    """The people sharing the workspace (none, one, or a scenario's several).

    Parameters
    ----------
    cfg : EnvConfig
        Its ``human`` section says where they come from: ``scenario`` (drawn per reset from
        its pool), else ``motion`` placed at ``placement`` (re-placed per reset with
        ``jitter``).
    motion : MotionSource, optional
        A world-frame human used instead (tests and adversaries script humans this way).
    """

    def __init__(self, cfg: EnvConfig, motion: MotionSource | None = None):
        self.cfg = cfg.human
        cfg = self.cfg
        self.motion: MotionSource | None = motion
        #: The loaded motion before placement (re-placed at every reset with ``human_jitter``).
        self._raw_motion: HumanMotion | None = None
        #: The scenario the people of every episode are drawn from (``scenario=``).
        self.scenario: Scenario | None = None
        if motion is None and cfg.scenario is not None:
            self.scenario = Scenario(cfg.scenario, cfg.pool, cleaning=cfg.filter)
            self.motion = self.scenario.first()
        elif motion is None and cfg.motion is not None:
            self._raw_motion = load_motion(cfg.motion, cleaning=cfg.filter)
            self.motion = place(self._raw_motion, cfg.placement)
        self._check()
        #: The collision bodies (``build``), the sensor and its latest measurement.
        self.body: HumanBody | None = None
        self.sensor: Sensor | None = None
        self.measurement: Measurement | None = None

    def _check(self) -> None:
        cfg = self.cfg
        if cfg.jitter is not None and (
            self._raw_motion is None or cfg.placement is None or self.scenario
        ):
            raise SafeShieldError(
                "human_jitter needs a human_motion with a human_placement (it shifts the "
                "placement); a motion given as an object or in world coordinates has none, and "
                "a scenario jitters its own people"
            )
        if self.motion is not None:
            missing = [n for n in ARM if n not in self.motion.names]
            if missing:
                raise SafeShieldError(
                    f"human_motion {self.motion.source!r} lacks the tracked-arm keypoints "
                    f"{missing} (has {list(self.motion.names)})"
                )

    def build(self, sim: Simulation, robot_body: int) -> None:
        """Their collision bodies in the scene (none without people)."""
        if self.motion is not None:
            self.body = HumanBody(sim, self.motion, robot_body)

    @property
    def present(self) -> bool:
        """Whether anybody shares the workspace."""
        return self.motion is not None

    def reset(self, robot: RobotView, np_random: np.random.Generator) -> None:
        """This episode's people (drawn or re-placed with ``np_random``), posed at time 0 and
        measured."""
        if self.motion is None:
            self.measurement = None
            return
        if self.scenario is not None:
            self._set_motion(self.scenario.draw(np_random))
        elif self.cfg.jitter is not None:
            placement = self.cfg.jitter.apply(self.cfg.placement, np_random)
            self._set_motion(place(self._raw_motion, placement))
        self.motion.on_env_reset(robot, np_random)
        if self.sensor is None:
            self.sensor = Sensor(self.motion, self.cfg.sensor, np_random)
        else:
            self.sensor.reset(np_random)
        self.body.update(0.0)
        self.measurement = self.sensor.latest

    def _set_motion(self, motion: MotionSource) -> None:
        """This episode's people (the same keypoint names as before: the body's capsules, the
        sensor and the shield were built for them)."""
        self.motion = motion
        self.body.motion = motion
        if self.sensor is not None:
            self.sensor.motion = motion

    def advance(self, time: float) -> None:
        """The sensor's latest measurement at env ``time``."""
        if self.sensor is not None:
            self.measurement = self.sensor.advance(time)
