"""Configuration of the DrawLetter env: ``configs/env/default.yaml`` overridden by kwargs."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from safeshield_env.config import config_path, from_mapping, load_yaml, merge, require
from safeshield_env.errors import ConfigError
from safeshield_env.human.loaders.cleaning import HumanFilterConfig
from safeshield_env.human.motion import HumanPlacement, PlacementJitter
from safeshield_env.human.sensor import SensorConfig
from safeshield_env.robot.config import RobotConfig
from safeshield_env.task.letters import Demos, LetterTaskConfig, make_demos
from safeshield_env.task.reach import ReachConfig

#: Env API versions: 0 the ``-v0`` ids (unchanged), 1 the ``-v1`` ids, 2 ``DrawLetter-v2`` (the
#: letter's reference waits for the robot, the observation carries the progress).
VERSIONS = (0, 1, 2)
#: The tasks (``task``).
TASK_KINDS = ("draw_letter", "reach")
#: Episode length (s) of a v1 env when ``max_episode_time`` is not given: 600 steps at 60 Hz.
V1_EPISODE_TIME = 10.0
#: v1 ``DrawLetter`` success bound on the drawing error (m), chosen from measured figures
#: (see ``drawing_tolerance``).
DRAWING_TOLERANCE = 0.04


@dataclass(frozen=True)
class RewardConfig:
    """Reward ``-(|x - x_ref| / pos_scale)^2 * w_pos - w_vel |v - v_ref|^2 - w_input |action|^2``,
    scaled by ``dt`` so that an episode's return does not depend on the control rate, plus
    ``success_bonus`` on the step that ends the episode with success, and, once the reference is
    over, ``-w_rest |v_cmd|`` (also scaled by ``dt``). Every term is per second (times ``dt``
    per step) except the success bonus, which is paid once per episode (success ends it), so
    it does not change with the control rate either. (The ``Reach`` task uses ``w_pos``,
    ``pos_scale``, ``w_vel`` and ``success_bonus``, on the commanded EE state.)

    Attributes
    ----------
    w_pos, pos_scale : float
        Weight and length scale (m) of the position tracking term.
    w_vel : float
        Weight of the velocity tracking term (per (m/s)^2).
    w_input : float
        Weight of the input cost (per normalised action squared).
    success_bonus : float
        Reward added once, on the successful final step (default 0). Shaping that keeps the
        task: success is defined as before, the bonus only makes coming to rest at the letter's
        end worth more than the tracking terms' last few milli-units (what off-policy agents
        otherwise learn too weakly to stop reliably).
    w_rest : float
        Weight (per m/s) of the rest term: after the reference has ended (it ends at rest at the
        letter's end point), the commanded EE speed ``|v_cmd|`` that the success test reads
        (default 0, off). Shaping that keeps the task: success is unchanged; the term makes the
        speed left at the end cost what it costs the task. Linear, not quadratic, so that the
        push to rest does not vanish near the success test's 0.01 m/s (with ``w_rest`` 10, a
        0.1 m/s drift costs 25 times 1 cm of position error; with ``w_vel``'s 0.5, 8 times less).
        During the letter it is zero, so braking for the shield costs what it did.
    collision_penalty : float
        Penalty per second of contact while moving (default 0): ``dt * collision_penalty`` is
        subtracted on every step whose ``info["cost"]`` is 1, so a policy cannot gain by ending
        an episode early in a collision. The same figure as ``info["cost"]``, in the reward.
    """

    w_pos: float = 1.0
    pos_scale: float = 0.05
    w_vel: float = 0.5
    w_input: float = 0.01
    success_bonus: float = 0.0
    w_rest: float = 0.0
    collision_penalty: float = 0.0

    def __post_init__(self) -> None:
        for name in ("w_pos", "w_vel", "w_input", "success_bonus", "w_rest", "collision_penalty"):
            require(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        require(self.pos_scale > 0, "pos_scale", f"must be > 0, got {self.pos_scale}")


@dataclass(frozen=True)
class HumanConfig:
    """Who shares the workspace and how they are measured (the ``human`` section).

    Attributes
    ----------
    motion : str or None
        Motion spec for [`safeshield_env.human.load_motion`][]; ``None``: no human (C0).
        (Shorthand: ``human_motion``.)
    placement : HumanPlacement or None
        Where the motion is played back; ``None`` takes the motion as world coordinates.
        (``human_placement``.)
    jitter : PlacementJitter or None
        Re-place the human at every reset: ``placement`` shifted in x and y and started later in
        the clip by a draw from the env's ``np_random`` (so a reset seed fixes it), e.g.
        ``{"offset_xy": 0.05, "time_offset": 2.0}``. ``None`` (default): the placement as
        configured at every reset, so with the noise-free default sensor every episode of a
        deterministic policy is the same. Needs a placed ``motion``. (``human_jitter``.)
    filter : HumanFilterConfig or None
        Cleaning of recorded (Vicon, BVH) motions: glitch rejection and zero-phase low-pass
        (``safeshield_env.human.loaders.cleaning``). ``true``: the defaults;
        ``null``/``false``: as recorded. DeepMimic clips and ``.npz`` files are never changed.
        (``human_filter``.)
    scenario : str or None
        Who shares the workspace: a scenario under ``configs/scenarios`` (``beside``,
        ``reaching``, ``placed``, ``two_people``) or a YAML path
        (``safeshield_env.human.scenario``). Every reset draws the people from ``pool`` with
        ``np_random``; ``motion``, ``placement`` and ``jitter`` are then not used. ``None``
        (default): the one human of ``motion``. (``scenario``.)
    pool : str
        The scenario's pool to draw from: ``train`` (default), ``test`` (people a policy never
        trained beside) or ``all``. (``scenario_pool``.)
    sensor : SensorConfig
        The sensor that measures them (rate, noise, latency, dropout). (``sensor``.)
    observe : bool
        Whether the observation holds the human's measurement (slots ``6:24``; default true).
        False: those slots are zeros, as without a human, while the human is still there, is
        still measured and a shield still reads the measurement: a policy blind to the person,
        whose only protection is the shield (an RL ablation). (``observe_human``.)
    """

    motion: str | None = "embedded:cmu_62_07"
    placement: HumanPlacement | None = None
    jitter: PlacementJitter | None = None
    filter: HumanFilterConfig | bool | None = field(default_factory=HumanFilterConfig)
    scenario: str | None = None
    pool: str = "train"
    sensor: SensorConfig = field(default_factory=SensorConfig)
    observe: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.filter, bool):  # true: the defaults, false: off
            object.__setattr__(self, "filter", HumanFilterConfig() if self.filter else None)


@dataclass(frozen=True)
class TaskConfig:
    """What the robot has to do (the ``task`` section).

    Attributes
    ----------
    kind : {"draw_letter", "reach"}
        The task (``safeshield_env.task``); ``reach`` needs version 1. (Shorthand: ``task``
        given as a string.)
    letter : str
        ``"S"``, ``"M"`` or ``"C"`` (generated demonstrations); with ``demos``, any letter the
        file holds. (``letter``.)
    drawing : LetterTaskConfig
        Where and how the letters are drawn (plane, size, speed, demonstration noise).
    demos : str or None
        Path of an ``.npz`` file of demonstrations to use instead of the generator (e.g. the
        shared ``data/letters/pbdlib_2Dletters_SMC.npz``); formats in
        [`safeshield_env.task.letters.load_demo_file`][]. (``demos``.)
    demo_seed : int
        Seed of the demonstration generator (the reference is their mean). (``demo_seed``.)
    success_tolerance : float
        Distance (m) to the letter's end point within which, at rest, the letter counts as done.
    drawing_tolerance : float
        v1 ``DrawLetter`` success also needs the drawing error (mean distance, m, from the
        reference's samples to the nearest point the EE visited) below this. Default 0.04 m:
        above every PD-tracker and HSMM-MPC episode measured on S, M and C with and without
        the default shield (at most 2.8 cm, S under the shield), below the policy that goes
        straight to the end point and waits (4.9 cm on S, 12.6 cm on M).
    reach : ReachConfig
        Parameters of the ``reach`` task.
    """

    kind: str = "draw_letter"
    letter: str = "M"
    drawing: LetterTaskConfig = field(default_factory=LetterTaskConfig)
    demos: str | None = None
    demo_seed: int = 0
    success_tolerance: float = 0.03
    drawing_tolerance: float = DRAWING_TOLERANCE
    reach: ReachConfig = field(default_factory=ReachConfig)

    def __post_init__(self) -> None:
        require(self.kind in TASK_KINDS, "kind", f"must be one of {TASK_KINDS}, got {self.kind!r}")
        for name in ("success_tolerance", "drawing_tolerance"):
            value = getattr(self, name)
            require(value > 0, name, f"must be > 0, got {value}")


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines one env, in sections: ``robot``, ``human``, ``task``,
    ``reward``, and the API's own fields.

    Attributes
    ----------
    version : int
        Env API: 0 (the ``-v0`` ids, unchanged: 32-slot observation, only ``draw_letter``) or
        1 (the ``-v1`` ids: the Markov observation of ``safeshield_env.envs.layout.V1``,
        the drawing test in ``DrawLetter``'s success, episodes of ``max_episode_time``) or 2
        (``DrawLetter-v2``: v1 whose reference clock waits for the robot, with the progress
        in the observation, ``safeshield_env.envs.layout.V2``; ``draw_letter`` only).
    control_rate_hz : float
        Control rate (dt = 1 / rate; the paper's 60 Hz).
    max_episode_time : float or None
        Episode length (s): the env truncates itself when it is used up (so every wrapper,
        the shield included, sees the truncation) and the v1 observation's ``time_left``
        counts down to it. None: v0 never truncates (its registration's ``TimeLimit`` does),
        v1 and v2 use 10 s.
    goal_observation : bool
        A ``Dict`` observation (``observation``, ``achieved_goal``, ``desired_goal``) for
        goal-conditioned tasks (``reach``), as HER expects; default false (the flat ``Box``).
    terminate_on_collision : bool or None
        End the episode on a contact while moving. None (default): true in v0, false in v1
        (Safety-Gymnasium's convention: a cost, not an end) and v2.
    robot : RobotConfig
        The robot, its limits and control mode.
    human : HumanConfig
        The people and their sensor.
    task : TaskConfig
        The task.
    reward : RewardConfig
        The reward's weights.
    """

    version: int = 0
    control_rate_hz: float = 60.0
    max_episode_time: float | None = None
    goal_observation: bool = False
    terminate_on_collision: bool | None = None
    robot: RobotConfig = field(default_factory=RobotConfig)
    human: HumanConfig = field(default_factory=HumanConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        for ok, name, why in self._rules():
            require(ok, name, why)
        if self.terminate_on_collision is None:
            object.__setattr__(self, "terminate_on_collision", self.version == 0)

    def _rules(self) -> list[tuple[bool, str, str]]:
        """(holds, field, message) of every check across sections."""
        t, rate, kind = self.max_episode_time, self.control_rate_hz, self.task.kind
        return [
            (rate > 0, "control_rate_hz", f"must be > 0, got {rate}"),
            (self.version in VERSIONS, "version", f"must be one of {VERSIONS}, got {self.version}"),
            (
                self.version == 1 or kind == "draw_letter",
                "task",
                f"{kind!r} needs version 1 (the -v1 ids; v2 is DrawLetter's)",
            ),
            (
                not self.goal_observation or kind == "reach",
                "goal_observation",
                f"needs a goal-conditioned task (reach), not {kind!r}",
            ),
            (t is None or t > 0, "max_episode_time", f"must be > 0, got {t}"),
        ]

    @property
    def episode_time(self) -> float | None:
        """Episode length (s) after which the env truncates itself (None: never)."""
        if self.max_episode_time is not None:
            return float(self.max_episode_time)
        return V1_EPISODE_TIME if self.version >= 1 else None

    @property
    def dt(self) -> float:
        """Control period (s)."""
        return 1.0 / self.control_rate_hz

    def make_demos(self) -> Demos:
        """The task's demonstrations (generated, or from ``task.demos``) at the control period:
        what the env tracks and what the nominal policy is fitted on."""
        t = self.task
        drawing = dataclasses.replace(t.drawing, dt=self.dt)
        return make_demos(t.letter, drawing, source=t.demos, seed=t.demo_seed)


#: Flat shorthands for fields of the sections (``gym.make(id, letter="S", scenario="reaching")``):
#: name -> (section, field). The YAML files and keyword overrides take either spelling.
SHORTHANDS: dict[str, tuple[str, str]] = {
    "letter": ("task", "letter"),
    "drawing": ("task", "drawing"),
    "demos": ("task", "demos"),
    "demo_seed": ("task", "demo_seed"),
    "success_tolerance": ("task", "success_tolerance"),
    "drawing_tolerance": ("task", "drawing_tolerance"),
    "reach": ("task", "reach"),
    "human_motion": ("human", "motion"),
    "human_placement": ("human", "placement"),
    "human_jitter": ("human", "jitter"),
    "human_filter": ("human", "filter"),
    "scenario": ("human", "scenario"),
    "scenario_pool": ("human", "pool"),
    "sensor": ("human", "sensor"),
    "observe_human": ("human", "observe"),
}


def nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """``flat`` with every shorthand moved into its section (``task="reach"``, a string, is
    ``task={"kind": "reach"}``; ``robot="iiwa"`` is ``robot={"name": "iiwa"}``)."""
    out: dict[str, Any] = {}
    moved: dict[str, dict[str, Any]] = {}
    for key, value in flat.items():
        if key in SHORTHANDS:
            section, name = SHORTHANDS[key]
            moved.setdefault(section, {})[name] = value
        elif key == "task" and isinstance(value, str):
            moved.setdefault("task", {})["kind"] = value
        elif key == "robot" and isinstance(value, str):
            out["robot"] = {"name": value}
        else:
            out[key] = value
    for section, fields in moved.items():
        given = out.get(section, {})
        if not isinstance(given, Mapping):
            raise ConfigError(f"env.{section}: expected a mapping, got {given!r}")
        out[section] = {**given, **fields}
    return out


def make_config(config: str | None = None, **overrides: Any) -> EnvConfig:
    """Build an ``EnvConfig`` from a YAML file (name under ``configs/env`` or a path; default
    ``default``) and keyword overrides, which win over the file. Both take the sections
    (``human={"scenario": "reaching"}``) or their flat shorthands (``SHORTHANDS``:
    ``scenario="reaching"``, ``letter="S"``).

    ``robot="iiwa"`` is shorthand for ``robot={"name": "iiwa"}``. A ``human_motion`` ``.npz``
    given without ``human_placement`` is taken as world coordinates. Errors name the field.
    """
    data = nest(load_yaml(config_path("env", config or "default")))
    given = nest(overrides)
    known = {f.name for f in dataclasses.fields(EnvConfig)}
    for key in sorted(set(data) - known) + sorted(set(given) - known):
        raise ConfigError(
            f"unknown config key env.{key!r}; known keys: {sorted(known)}, and the shorthands "
            f"{sorted(SHORTHANDS)}"
        )
    human = given.get("human", {})
    motion = human.get("motion") if isinstance(human, Mapping) else None
    if isinstance(motion, str) and motion.endswith(".npz") and "placement" not in human:
        # An .npz without an explicit placement is world coordinates (docs: Scenarios): the file's
        # default placement belongs to the default clip, not to a scripted human.
        given["human"] = {**human, "placement": None}
    return from_mapping(EnvConfig, merge(data, given), "env")
