"""safeshield_env: a PyBullet arm drawing letters beside a motion-captured human.

Importing this package registers the Gymnasium ids (Gymnasium 1.x has no plugin entry points,
so ``--gym-packages safeshield_env`` style imports are how other tools find them):

- ``SafeShield/DrawLetter-v0``: the env, no shield (the shipped agents' API, unchanged).
- ``SafeShield/DrawLetterShielded-v0``: the same env inside
  [`ShieldWrapper`][safeshield_env.shield.ShieldWrapper].
- ``SafeShield/DrawLetter-v1``, ``SafeShield/DrawLetterShielded-v1``: the v1 API (Markov
  observation, drawing test in the success, a contact costs but does not end the episode,
  10 s episodes that the env itself truncates).
- ``SafeShield/Reach-v1``, ``SafeShield/ReachShielded-v1``: reach a random target in the
  shared workspace and rest there (goal-conditioned; ``goal_observation=True`` gives the
  ``Dict`` observation HER needs).

The v0 ids carry the episode limit ``MAX_EPISODE_STEPS`` (``env.spec``); the v1 ids none
(the env's ``max_episode_time``, 10 s by default). Every shielded id is assembled by
[`safeshield_env.envs.make`][] (the shield outermost, around Gymnasium's wrappers).

What the docs use is importable from here (``from safeshield_env import make_env, Shield``);
the names are loaded on first use, so ``import safeshield_env`` stays light (no PyBullet).
"""

from gymnasium.envs.registration import WrapperSpec, register, registry

from safeshield_env.lazy import lazy_exports

#: The one version of the project (pyproject.toml reads it: `[tool.setuptools.dynamic]`).
__version__ = "0.2.0"

ENV_ID = "SafeShield/DrawLetter-v0"
SHIELDED_ENV_ID = "SafeShield/DrawLetterShielded-v0"
DRAW_LETTER_V1_ID = "SafeShield/DrawLetter-v1"
DRAW_LETTER_SHIELDED_V1_ID = "SafeShield/DrawLetterShielded-v1"
DRAW_LETTER_V2_ID = "SafeShield/DrawLetter-v2"
DRAW_LETTER_SHIELDED_V2_ID = "SafeShield/DrawLetterShielded-v2"
REACH_V1_ID = "SafeShield/Reach-v1"
REACH_SHIELDED_V1_ID = "SafeShield/ReachShielded-v1"
#: Unshielded id -> its shielded twin.
SHIELDED_IDS: dict[str, str] = {
    ENV_ID: SHIELDED_ENV_ID,
    DRAW_LETTER_V1_ID: DRAW_LETTER_SHIELDED_V1_ID,
    DRAW_LETTER_V2_ID: DRAW_LETTER_SHIELDED_V2_ID,
    REACH_V1_ID: REACH_SHIELDED_V1_ID,
}
#: Every v1 id.
V1_IDS: tuple[str, ...] = (
    DRAW_LETTER_V1_ID,
    DRAW_LETTER_SHIELDED_V1_ID,
    REACH_V1_ID,
    REACH_SHIELDED_V1_ID,
)
#: Every v2 id (DrawLetter only: its reference waits for the robot).
V2_IDS: tuple[str, ...] = (DRAW_LETTER_V2_ID, DRAW_LETTER_SHIELDED_V2_ID)
#: Episode limit of the v0 ids: 10 s at 60 Hz, more than twice the longest built-in letter's
#: reference (M, 4.0 s) plus 2 s to finish; ``gym.make(..., max_episode_steps=N)`` overrides it.
MAX_EPISODE_STEPS = 600

_ENV_V0 = "safeshield_env.envs.draw_letter:DrawLetterEnv"
_ENV_V1 = "safeshield_env.envs.make:make_task_env"
_SHIELD = (WrapperSpec("ShieldWrapper", "safeshield_env.envs.make:apply_shield", {}),)
_IDS = (
    # id, shielded, env kwargs, max_episode_steps
    (ENV_ID, False, {}, MAX_EPISODE_STEPS),
    (SHIELDED_ENV_ID, True, {}, MAX_EPISODE_STEPS),
    (DRAW_LETTER_V1_ID, False, {"version": 1}, None),
    (DRAW_LETTER_SHIELDED_V1_ID, True, {"version": 1}, None),
    (DRAW_LETTER_V2_ID, False, {"version": 2}, None),
    (DRAW_LETTER_SHIELDED_V2_ID, True, {"version": 2}, None),
    (REACH_V1_ID, False, {"version": 1, "task": "reach"}, None),
    (REACH_SHIELDED_V1_ID, True, {"version": 1, "task": "reach"}, None),
)
for _id, _shielded, _kwargs, _steps in _IDS:
    if _id not in registry:
        register(
            id=_id,
            entry_point=(
                "safeshield_env.envs.make:make_base"
                if _shielded
                else (_ENV_V1 if _kwargs else _ENV_V0)
            ),
            max_episode_steps=_steps,
            kwargs=dict(_kwargs),
            additional_wrappers=_SHIELD if _shielded else (),
        )

#: The import surface: name -> the module that defines it (loaded on first use).
_EXPORTS: dict[str, str] = {
    # building envs
    "make_env": "safeshield_env.envs.make",
    "shield_options": "safeshield_env.envs.make",
    "SafeShieldEnv": "safeshield_env.envs.core",
    "DrawLetterEnv": "safeshield_env.envs.draw_letter",
    "ReachEnv": "safeshield_env.envs.reach",
    "EnvConfig": "safeshield_env.envs.config",
    "make_config": "safeshield_env.envs.config",
    "OBS": "safeshield_env.envs.layout",
    "Layout": "safeshield_env.envs.layout",
    "V1": "safeshield_env.envs.layout",
    "V2": "safeshield_env.envs.layout",
    "SafetyGymnasiumStep": "safeshield_env.envs.safety",
    # the shield
    "Shield": "safeshield_env.shield.shield",
    "ShieldConfig": "safeshield_env.shield.config",
    "ShieldWrapper": "safeshield_env.shield.wrapper",
    "Verifier": "safeshield_env.shield.verifier",
    "shield_of": "safeshield_env.shield.wrapper",
    "UnprotectedWarning": "safeshield_env.shield.coverage",
    # people, robot, contracts
    "HumanMotion": "safeshield_env.human.motion",
    "load_motion": "safeshield_env.human.loaders",
    "Scenario": "safeshield_env.human.scenario",
    "Measurement": "safeshield_env.human.sensor",
    "SensorConfig": "safeshield_env.human.sensor",
    "RobotConfig": "safeshield_env.robot.config",
    "ActionMap": "safeshield_env.robot.command",
    "ExactInput": "safeshield_env.robot.command",
    "PlanState": "safeshield_env.shield.shield",
    "Decision": "safeshield_env.shield.shield",
    "RobotModel": "safeshield_env.robot.model",
    "TrackingBoundExceeded": "safeshield_env.robot.tracking",
    "MotionSource": "safeshield_env.contracts",
    "RobotView": "safeshield_env.contracts",
    "ShieldableEnv": "safeshield_env.contracts",
    # running episodes, errors
    "run_episodes": "safeshield_env.rollout",
    "SafeShieldError": "safeshield_env.errors",
    "ConfigError": "safeshield_env.errors",
}


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())


__all__ = [
    *sorted(_EXPORTS),
    "DRAW_LETTER_SHIELDED_V1_ID",
    "DRAW_LETTER_V1_ID",
    "DRAW_LETTER_SHIELDED_V2_ID",
    "DRAW_LETTER_V2_ID",
    "ENV_ID",
    "MAX_EPISODE_STEPS",
    "REACH_SHIELDED_V1_ID",
    "REACH_V1_ID",
    "SHIELDED_ENV_ID",
    "SHIELDED_IDS",
    "V1_IDS",
    "V2_IDS",
    "__version__",
]
