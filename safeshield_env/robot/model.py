"""``RobotModel.load("panda" | "iiwa")``: kinematics, link capsules, controller and the packed
arrays the kernels take, for one arm from ``pybullet_data``."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from safeshield_env.assets import DATA_DIR
from safeshield_env.errors import ConfigError
from safeshield_env.geometry import Capsule
from safeshield_env.robot.capsules import PYBULLET_MARGIN, LinkCapsule, link_capsule
from safeshield_env.robot.controller import Controller, ControllerConfig
from safeshield_env.robot.kinematics import ChainArrays, Kinematics
from safeshield_env.robot.reach.predict import plan_scratch, predict_plan
from safeshield_env.robot.reach.swept import (
    CapsuleArrays,
    motion_bounds,
    swept_capsules,
    swept_scratch,
)
from safeshield_env.robot.urdf import Chain, parse_urdf, serial_chain


@dataclass(frozen=True)
class RobotSpec:
    """What [`RobotModel.load`][safeshield_env.robot.model.RobotModel.load] builds an arm from.

    Attributes
    ----------
    urdf : str
        URDF path inside ``pybullet_data``.
    ee_link : str
        End-effector link (the pen tip).
    home : tuple of float
        Home (rest) joint angles: the reset posture and the controller's posture target.
    capsules : tuple of (str, tuple of str)
        One capsule per entry: label and the links it encloses (all on one chain frame).
    frozen : tuple of (str, float)
        Joints held at a value (the Panda's fingers, closed).
    controller : ControllerConfig
        The controller's default settings for this arm.
    workspace : ((x, y, z), (x, y, z))
        Box (m) the commanded EE is kept in ([`saturate`][safeshield_env.robot.saturate]): the
        controller tracks every point inside it to within a millimetre.
    ball_offset, ball_radius : (x, y, z), float
        The paper's robot model (``robot_reach: ee``): a ball of this radius centred at the EE
        point plus this offset (world frame) encloses ``ball_links``. With the EE orientation
        held fixed, those links only translate with the EE or turn about the last joint's axis,
        which is fixed relative to the EE, so one ball with a fixed offset encloses them
        (probed at 11 poses across the workspace; the radius adds margin).
    ball_links : tuple of str
        The links the ball encloses; the links above them are not in that model.
    """

    urdf: str
    ee_link: str
    home: tuple[float, ...]
    capsules: tuple[tuple[str, tuple[str, ...]], ...]
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]]
    ball_offset: tuple[float, float, float]
    ball_radius: float
    ball_links: tuple[str, ...]
    frozen: tuple[tuple[str, float], ...] = ()
    controller: ControllerConfig = ControllerConfig()


def _one_each(*names: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    return tuple((n, (n,)) for n in names)


#: The arms. Panda: EE ``panda_grasptarget`` (between the fingertips; PyBullet link 11), fingers
#: closed at 0 (a pen, not a gripper); the fingers share one capsule, the hand and link 7 have
#: their own (grouping hand, fingers and link 7 into one would take 4.1 l instead of 2.8 l).
#: Its joint speed limits are 2.5 times the URDF's: with the pen held vertical, the URDF's
#: (2.175 rad/s on joints 1-4) cannot carry the EE at the env's 1 m/s in every direction anywhere
#: in reach (the worst direction needs at least 1.55 times them, 2-3 times at the top of the
#: workspace box; in a 20,000-step random run joint 4 needs up to 5.0 rad/s), and the simulated
#: arm is driven kinematically; at 2.5 the limit still bounds ``|q_next - q|`` but does not bind
#: in the box. iiwa: EE ``lbr_iiwa_link_7`` (PyBullet link 6), no tool; its URDF's 10 rad/s
#: never bind (3.6 rad/s at most in the same run).
ROBOT_SPECS: dict[str, RobotSpec] = {
    "panda": RobotSpec(
        urdf="franka_panda/panda.urdf",
        ee_link="panda_grasptarget",
        home=(0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785),
        capsules=_one_each(*(f"panda_link{i}" for i in range(8)), "panda_hand")
        + (("panda_fingers", ("panda_leftfinger", "panda_rightfinger")),),
        frozen=(("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0)),
        controller=ControllerConfig(velocity_scale=2.5),
        workspace=((0.36, -0.28, 0.22), (0.56, 0.28, 0.60)),
        # probed: centre (-0.034, -0.004, 0.143), radius 0.147; +0.04 m margin
        ball_offset=(-0.034, -0.004, 0.143),
        ball_radius=0.19,
        ball_links=(
            "panda_link6",
            "panda_link7",
            "panda_link8",
            "panda_hand",
            "panda_leftfinger",
            "panda_rightfinger",
            "panda_grasptarget",
        ),  # fmt: skip
    ),
    "iiwa": RobotSpec(
        urdf="kuka_iiwa/model.urdf",
        ee_link="lbr_iiwa_link_7",
        home=(0.0, 0.6, 0.0, -1.4, 0.0, 1.0, 0.0),
        capsules=_one_each(*(f"lbr_iiwa_link_{i}" for i in range(8))),
        workspace=((0.42, -0.30, 0.15), (0.62, 0.30, 0.62)),
        # probed: centre (-0.004, 0.009, 0.059), radius 0.108; +0.04 m margin
        ball_offset=(-0.004, 0.009, 0.059),
        ball_radius=0.15,
        ball_links=("lbr_iiwa_link_6", "lbr_iiwa_link_7"),
    ),
}


@dataclass(frozen=True, eq=False)
class RobotModel:
    """One arm in numpy: chain, kinematics, link capsules, controller, packed arrays.

    Build it with [`load`][safeshield_env.robot.model.RobotModel.load]. The kernels take
    ``model.chain_arrays`` (``jp, jr, ja, ee``), ``model.capsule_arrays`` and
    ``model.controller.params`` (see ``safeshield_env.robot``).

    Attributes
    ----------
    name : str
        ``"panda"`` or ``"iiwa"``.
    spec : RobotSpec
        Its definition.
    chain : Chain
        Parsed serial chain.
    kinematics : Kinematics
        FK and Jacobian.
    capsules : tuple of LinkCapsule
        The link capsules.
    controller : Controller
        The task-space controller (EE orientation held at the home pose's).
    home : ndarray, shape (n,)
        Home joint angles.
    ee_rotation : ndarray, shape (3, 3)
        EE orientation at home (held fixed while drawing).
    velocity_limits : ndarray, shape (n,)
        URDF joint velocity limits (rad/s) before the controller's scale.
    chain_arrays : ChainArrays
        The chain as the kernels take it.
    capsule_arrays : CapsuleArrays
        The link capsules as the kernels take them.
    """

    name: str
    spec: RobotSpec
    chain: Chain
    kinematics: Kinematics
    capsules: tuple[LinkCapsule, ...]
    controller: Controller
    home: np.ndarray
    ee_rotation: np.ndarray
    velocity_limits: np.ndarray
    chain_arrays: ChainArrays
    capsule_arrays: CapsuleArrays

    @staticmethod
    def load(
        name: str, controller: ControllerConfig | None = None, dt: float | None = None
    ) -> RobotModel:
        """The model of a known arm (cached per name and controller config; the arm's own
        default config, ``ROBOT_SPECS[name].controller``, when ``controller`` is None).

        ``dt`` (s), when given, is the controller's step (the env's control period): the joint
        speed limits bound the change per step by ``qdot_max dt``, so it must be the period the
        controller is actually stepped at, whatever the control rate.

        Raises
        ------
        ConfigError
            Unknown ``name`` (the message lists the known ones).
        """
        if name not in ROBOT_SPECS:
            raise ConfigError(f"unknown robot {name!r}; known: {sorted(ROBOT_SPECS)}")
        config = controller or ROBOT_SPECS[name].controller
        if dt is not None and dt != config.dt:
            config = replace(config, dt=float(dt))
        return _load(name, config)

    @property
    def ee_link(self) -> str:
        """End-effector link name."""
        return self.chain.ee_link

    @property
    def dof(self) -> int:
        """Number of arm joints."""
        return self.chain.dof

    def capsules_at(self, q: np.ndarray) -> Capsule:
        """World link capsules (batch (m,)) at joint angles ``q``."""
        return self.swept(q, q)

    def swept(self, q_a: np.ndarray, q_b: np.ndarray) -> Capsule:
        """Capsules (batch (m,)) enclosing each link over the straight joint path ``q_a -> q_b``
        (``safeshield_env.robot.reach.swept.swept_capsules``)."""
        m = len(self.capsules)
        out_a, out_b, out_r = np.empty((m, 3)), np.empty((m, 3)), np.empty(m)
        swept_capsules(
            np.ascontiguousarray(q_a, dtype=float),
            np.ascontiguousarray(q_b, dtype=float),
            self.chain_arrays.jp,
            self.chain_arrays.jr,
            self.capsule_arrays,
            swept_scratch(self.dof),
            out_a,
            out_b,
            out_r,
        )
        return Capsule(out_a, out_b, out_r)

    def predict_plan(self, q0: np.ndarray, x_cmds: np.ndarray) -> tuple[np.ndarray, Capsule]:
        """Joints (K, n) after each commanded EE position ``x_cmds`` (K, 3) from ``q0`` and
        the link enclosures (batch (K, m)) of each interval
        (``safeshield_env.robot.reach.predict.predict_plan``)."""
        x = np.ascontiguousarray(x_cmds, dtype=float).reshape(-1, 3)
        k, m = len(x), len(self.capsules)
        qs = np.empty((k, self.dof))
        out_a, out_b, out_r = np.empty((k, m, 3)), np.empty((k, m, 3)), np.empty((k, m))
        predict_plan(
            np.ascontiguousarray(q0, dtype=float),
            x,
            self.controller.params,
            self.capsule_arrays,
            plan_scratch(self.dof),
            qs,
            out_a,
            out_b,
            out_r,
        )
        return qs, Capsule(out_a, out_b, out_r)


@lru_cache(maxsize=8)
def _load(name: str, config: ControllerConfig) -> RobotModel:
    spec = ROBOT_SPECS[name]
    chain = serial_chain(parse_urdf(DATA_DIR / spec.urdf), spec.ee_link,
                         dict(spec.frozen))  # fmt: skip
    kin = Kinematics(chain)
    capsules = tuple(link_capsule(chain, links, label, PYBULLET_MARGIN)
                     for label, links in spec.capsules)  # fmt: skip
    home = np.array(spec.home, dtype=float)
    home.flags.writeable = False
    _, ee_rot = kin.ee_pose(home)
    ee_rot.flags.writeable = False
    rho, lever = motion_bounds(kin.arrays, capsules)
    caps = CapsuleArrays(
        frame=np.array([c.frame for c in capsules], dtype=np.int64),
        a=np.array([c.a for c in capsules]),
        b=np.array([c.b for c in capsules]),
        radius=np.array([c.radius for c in capsules]),
        rho=rho,
        lever=lever,
    )
    for arr in caps:
        arr.flags.writeable = False
    ctl = Controller(kin.arrays, chain.lower, chain.upper, chain.velocity, home, ee_rot, config)
    return RobotModel(
        name=name,
        spec=spec,
        chain=chain,
        kinematics=kin,
        capsules=capsules,
        controller=ctl,
        home=home,
        ee_rotation=ee_rot,
        velocity_limits=chain.velocity.copy(),
        chain_arrays=kin.arrays,
        capsule_arrays=caps,
    )
