"""The one door to PyBullet: ``Simulation`` owns a physics client and everything done with it.

No module outside ``safeshield_env.sim`` imports ``pybullet``; the env, the arm, the human's
capsules, the DeepMimic loader's forward kinematics and the tests go through this class. Its
methods take and return numpy arrays and plain Python values, and the ones on the env's hot path
(joint and base resets, contact queries) bind the PyBullet functions once, because
``pybullet_utils.bullet_client.BulletClient`` builds a ``functools.partial`` (with an ``inspect``
call) on every attribute access, which costs more than the physics step.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from safeshield_env.assets import DATA_DIR
from safeshield_env.errors import SafeShieldError
from safeshield_env.sim.camera import Camera

Vec3 = Sequence[float]


@dataclass(frozen=True)
class JointInfo:
    """What the URDF says about one joint (SI units)."""

    index: int
    name: str
    link_name: str
    lower: float
    upper: float
    max_force: float
    max_velocity: float
    movable: bool = True
    damping: float = 0.0


@dataclass(frozen=True)
class ContactPoint:
    """One closest-point pair between two bodies (``distance < 0``: penetration)."""

    link_a: int
    link_b: int
    distance: float


def check_display() -> None:
    """Raise ``SafeShieldError`` unless a GUI can open (``p.connect(p.GUI)`` without a
    display kills the whole process instead of raising)."""
    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
        raise SafeShieldError(
            "render_mode='human' needs a display (DISPLAY is not set); use "
            "render_mode='rgb_array' for headless rendering"
        )


@contextlib.contextmanager
def quiet_stdout(fds: tuple[int, ...] = (1,)) -> Iterator[None]:
    """Silence PyBullet's C-level messages, written straight to file descriptors ``fds``
    (default: 1, standard output)."""
    saved: list[tuple[int, int]] = []
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [(fd, os.dup(fd)) for fd in fds]
    except (OSError, ValueError):  # no real stdout (e.g. embedded): nothing to silence
        for _, copy in saved:
            os.close(copy)
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            for fd, _ in saved:
                os.dup2(null.fileno(), fd)
        yield
    finally:
        _flush_c_stdout()  # C's buffered output goes to /dev/null, not to the restored fd
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


def _flush_c_stdout() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered we can reach
        pass


def _import_pybullet():
    """``import pybullet`` without its build banner ("pybullet build time: ..."), which it
    prints to file descriptor 1 on import: every command would start with it."""
    with quiet_stdout((1, 2)):
        import pybullet
    return pybullet


pybullet = _import_pybullet()


class Simulation:
    """A PyBullet physics client with the operations the project needs.

    Parameters
    ----------
    gui : bool
        Open PyBullet's GUI (needs a display; checked first) instead of the headless ``DIRECT``.
    time_step : float
        Physics step (s).
    gravity : (x, y, z)
        m/s^2.
    solver_iterations : int
        Constraint solver iterations per physics step.
    """

    def __init__(
        self,
        *,
        gui: bool = False,
        time_step: float = 1.0 / 240.0,
        gravity: Vec3 = (0.0, 0.0, -9.81),
        solver_iterations: int = 20,
    ):
        if gui:
            check_display()
        self._id = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
        if self._id < 0:
            raise SafeShieldError("could not connect to the PyBullet physics server")
        #: Physics step (s).
        self.time_step = float(time_step)
        #: Deferred updates (``defer``): key -> (bodies they set, the update).
        self._pending: dict[object, tuple[frozenset[int], Callable[[], None]]] = {}
        cid = self._id
        # Hot-path functions with the client bound once (see the module notes).
        self._reset_joint = functools.partial(pybullet.resetJointState, physicsClientId=cid)
        self._reset_joints = functools.partial(
            pybullet.resetJointStatesMultiDof, physicsClientId=cid
        )
        self._reset_base = functools.partial(
            pybullet.resetBasePositionAndOrientation, physicsClientId=cid
        )
        self._closest = functools.partial(pybullet.getClosestPoints, physicsClientId=cid)
        self._link_state = functools.partial(pybullet.getLinkState, physicsClientId=cid)
        self._link_states = functools.partial(pybullet.getLinkStates, physicsClientId=cid)
        self._step = functools.partial(pybullet.stepSimulation, physicsClientId=cid)
        self._joint_states = functools.partial(pybullet.getJointStates, physicsClientId=cid)
        self._motor_array = functools.partial(
            pybullet.setJointMotorControlArray, physicsClientId=cid
        )
        self._inverse_dynamics = functools.partial(
            pybullet.calculateInverseDynamics, physicsClientId=cid
        )
        pybullet.setGravity(*gravity, physicsClientId=cid)
        pybullet.setTimeStep(time_step, physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(
            numSolverIterations=solver_iterations, physicsClientId=cid
        )
        pybullet.setAdditionalSearchPath(str(DATA_DIR), physicsClientId=cid)

    # -- connection -------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """Whether the client is still open."""
        return self._id >= 0

    def close(self) -> None:
        """Disconnect (idempotent)."""
        if self._id >= 0:
            with contextlib.suppress(pybullet.error):  # server already gone
                pybullet.disconnect(physicsClientId=self._id)
            self._id = -1

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- deferred updates -------------------------------------------------------------------
    def defer(self, key: object, bodies: Sequence[int], update: Callable[[], None]) -> None:
        """Set ``bodies`` by calling ``update`` only when something next touches one of
        them: any method of this class given one of those bodies, a method over the whole
        world (``step``, ``render``, ``snapshot``, ``restore``, the contact
        queries), or ``flush``. A later ``defer`` with the same ``key`` replaces the
        update (only the newest pose of a thing matters). The env poses the scene this way at
        the end of every control step, where usually nothing looks at it (the observation does
        not: it reads the physics and the sensor), ~40 us a step."""
        self._pending[key] = (frozenset(bodies), update)

    def cancel(self, key: object) -> None:
        """Drop ``key``'s deferred update (its owner is about to set the bodies itself)."""
        self._pending.pop(key, None)

    def flush(self, key: object = None) -> None:
        """Apply the deferred updates now: all, or ``key``'s."""
        if key is not None:
            entry = self._pending.pop(key, None)
            if entry is not None:
                entry[1]()
            return
        while self._pending:
            _, (_, update) = self._pending.popitem()
            update()

    def _flush_body(self, body: int) -> None:
        """Apply the deferred updates that set ``body`` (before anything touches it)."""
        for key in [k for k, (bodies, _) in self._pending.items() if body in bodies]:
            self._pending.pop(key)[1]()

    # -- bodies -----------------------------------------------------------------------------
    def load_urdf(
        self,
        path: str | Path,
        *,
        position: Vec3 = (0.0, 0.0, 0.0),
        fixed_base: bool = True,
        scale: float = 1.0,
        keep_link_order: bool = False,
        quiet: bool = False,
    ) -> int:
        """Load a URDF (a path, or relative to ``DATA_DIR``); returns the body id."""
        flags = pybullet.URDF_MAINTAIN_LINK_ORDER if keep_link_order else 0
        with quiet_stdout() if quiet else contextlib.nullcontext():
            try:
                return pybullet.loadURDF(
                    str(path),
                    list(position),
                    useFixedBase=fixed_base,
                    globalScaling=scale,
                    flags=flags,
                    physicsClientId=self._id,
                )
            except pybullet.error as exc:
                raise SafeShieldError(f"cannot load URDF {path}: {exc}") from None

    def _shape(
        self, kind: str, radius: float, length: float, rgba: Sequence[float]
    ) -> tuple[int, int]:
        """Collision and visual shape ids of a ``"sphere"`` or a ``"capsule"`` along local z."""
        cid = self._id
        if kind == "sphere":
            geom, size, vsize = pybullet.GEOM_SPHERE, {"radius": radius}, {"radius": radius}
        elif kind == "capsule":
            geom = pybullet.GEOM_CAPSULE
            size, vsize = {"radius": radius, "height": length}, {"radius": radius, "length": length}
        else:
            raise ValueError(f"shape kind must be 'sphere' or 'capsule', got {kind!r}")
        col = pybullet.createCollisionShape(geom, physicsClientId=cid, **size)
        vis = pybullet.createVisualShape(geom, rgbaColor=list(rgba), physicsClientId=cid, **vsize)
        return col, vis

    def add_shape(
        self,
        kind: str,
        radius: float,
        length: float = 0.0,
        rgba: Sequence[float] = (0.9, 0.3, 0.3, 1.0),
        collide: bool = True,
    ) -> int:
        """A static (mass 0) ``"sphere"`` or ``"capsule"`` (axis along its local z), placed
        out of the way; move it with ``set_base_poses``."""
        col, vis = self._shape(kind, radius, length, rgba)
        cid = self._id
        body = pybullet.createMultiBody(
            0.0, col if collide else -1, vis, basePosition=[0.0, 0.0, -5.0], physicsClientId=cid
        )
        self._never_simulate(body)
        return body

    def add_visual(
        self,
        kind: str,
        size: Sequence[float],
        position: Sequence[float],
        rgba: Sequence[float],
        orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
    ) -> int:
        """A static shape that is only seen, never touched (no collision shape: physics and the
        contact monitor ignore it): ``"box"`` (``size`` = half extents) or ``"capsule"``
        (``size`` = radius, length; axis along its local z)."""
        cid = self._id
        if kind == "box":
            vis = pybullet.createVisualShape(
                pybullet.GEOM_BOX, halfExtents=list(size), rgbaColor=list(rgba),
                physicsClientId=cid,
            )  # fmt: skip
        elif kind == "capsule":
            vis = pybullet.createVisualShape(
                pybullet.GEOM_CAPSULE, radius=float(size[0]), length=float(size[1]),
                rgbaColor=list(rgba), physicsClientId=cid,
            )  # fmt: skip
        else:
            raise ValueError(f"visual kind must be 'box' or 'capsule', got {kind!r}")
        return pybullet.createMultiBody(
            0.0, -1, vis, basePosition=list(position), baseOrientation=list(orientation),
            physicsClientId=cid,
        )  # fmt: skip

    def add_shape_pair(
        self,
        kind: str,
        radius: float,
        length: float = 0.0,
        rgba: Sequence[float] = (0.9, 0.3, 0.3, 1.0),
    ) -> int:
        """Two equal static shapes (``"sphere"`` or ``"capsule"`` along the local z) in one body:
        the base, and a link that slides along the base's z axis (a prismatic joint, moved with
        ``place_pair``), so one closest-point query covers both; placed out of the way."""
        col, vis = zip(*(self._shape(kind, radius, length, rgba) for _ in "ab"))
        cid = self._id
        body = pybullet.createMultiBody(
            0.0,
            col[0],
            vis[0],
            basePosition=[0.0, 0.0, -5.0],
            linkMasses=[0.0],
            linkCollisionShapeIndices=[col[1]],
            linkVisualShapeIndices=[vis[1]],
            linkPositions=[[0.0, 0.0, 0.0]],
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]],
            linkInertialFramePositions=[[0.0, 0.0, 0.0]],
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]],
            linkParentIndices=[0],
            linkJointTypes=[pybullet.JOINT_PRISMATIC],
            linkJointAxis=[[0.0, 0.0, 1.0]],
            physicsClientId=cid,
        )
        self._never_simulate(body)
        return body

    def _never_simulate(self, body: int) -> None:
        """Put a static shape body to sleep for good: the physics step skips it (moved only by
        resets, it has no dynamics to solve). An awake pair body (a multibody with a prismatic
        link) cost the solver ~4 us per physics step each, ~0.2 ms for the ladder of one
        person, 4x the arm's own step; asleep, resets still move it and closest-point queries
        still see it where it was put."""
        for state in (
            pybullet.ACTIVATION_STATE_ENABLE_SLEEPING,
            pybullet.ACTIVATION_STATE_SLEEP,
            pybullet.ACTIVATION_STATE_DISABLE_WAKEUP,
        ):
            pybullet.changeDynamics(body, -1, activationState=state, physicsClientId=self._id)

    def place(self, body: int, position: list, quat: list) -> None:
        """Move one body's base (``position``: 3 floats, ``quat``: ``x, y, z, w``)."""
        if self._pending:
            self._flush_body(body)
        self._reset_base(body, position, quat)

    def place_pair(self, body: int, position: list, quat: list, slide: float) -> None:
        """Place an ``add_shape_pair`` body: its base at ``position`` with orientation
        ``quat`` (``x, y, z, w``), the second shape ``slide`` m further along the base's z."""
        if self._pending:
            self._flush_body(body)
        self._reset_base(body, position, quat)
        self._reset_joint(body, 0, slide, 0.0)

    def disable_collisions(self, body_a: int, body_b: int) -> None:
        """No dynamic collision between any link of ``body_a`` and any of ``body_b`` (contacts
        are *measured* with closest-point queries instead)."""
        if self._pending:
            self.flush()
        for link in range(-1, self.num_joints(body_a)):
            for link_b in range(-1, self.num_joints(body_b)):
                pybullet.setCollisionFilterPair(
                    body_a, body_b, link, link_b, 0, physicsClientId=self._id
                )

    def num_joints(self, body: int) -> int:
        """Number of joints (= links besides the base) of ``body``."""
        return pybullet.getNumJoints(body, physicsClientId=self._id)

    def joint_info(self, body: int, joint: int) -> JointInfo:
        """Name, limits and child link of one joint."""
        i = pybullet.getJointInfo(body, joint, physicsClientId=self._id)
        return JointInfo(
            joint, i[1].decode(), i[12].decode(), i[8], i[9], i[10], i[11],
            i[2] != pybullet.JOINT_FIXED, i[6],
        )  # fmt: skip

    def joint_indices(self, body: int) -> dict[str, int]:
        """Joint index by the name of the link it moves."""
        return {self.joint_info(body, j).link_name: j for j in range(self.num_joints(body))}

    # -- state ------------------------------------------------------------------------------
    def reset_joints(
        self, body: int, joints: Sequence[int], q: Sequence[float], qdot: Sequence[float] | None
    ) -> None:
        """Set joint angles (and velocities, default 0) exactly, without dynamics (one call
        for all joints: a call per joint costs ~20 us each, the env's largest cost)."""
        if self._pending:
            self._flush_body(body)
        targets = [[float(qj)] for qj in q]
        vels = [[0.0]] * len(targets) if qdot is None else [[float(vj)] for vj in qdot]
        self._reset_joints(body, list(joints), targets, vels)

    def reset_multidof_joints(
        self, body: int, joints: Sequence[int], targets: Sequence[Sequence[float]]
    ) -> None:
        """Set spherical (quaternion ``x, y, z, w``) and revolute (``[angle]``) joints at once."""
        if self._pending:
            self._flush_body(body)
        pybullet.resetJointStatesMultiDof(body, list(joints), targets, physicsClientId=self._id)

    def position_control(
        self,
        body: int,
        joints: Sequence[int],
        q: Sequence[float],
        qdot: Sequence[float] | None = None,
        forces: Sequence[float] | None = None,
        gains: Sequence[float] | None = None,
    ) -> None:
        """Joint position-control targets (the motors act during ``step``)."""
        if self._pending:
            self._flush_body(body)
        kwargs: dict = {"targetPositions": list(q)}
        if qdot is not None:
            kwargs["targetVelocities"] = list(qdot)
        if forces is not None:
            kwargs["forces"] = list(forces)
        if gains is not None:
            kwargs["positionGains"] = list(gains)
        pybullet.setJointMotorControlArray(
            body, list(joints), pybullet.POSITION_CONTROL, physicsClientId=self._id, **kwargs
        )

    def disable_motors(self, body: int, joints: Sequence[int]) -> None:
        """Switch off PyBullet's default joint velocity motors (they brake every joint with
        a large force until disabled), so that ``torque_control`` alone drives them."""
        if self._pending:
            self._flush_body(body)
        self._motor_array(body, list(joints), pybullet.VELOCITY_CONTROL, forces=[0.0] * len(joints))

    def torque_control(self, body: int, joints: Sequence[int], torques: Sequence[float]) -> None:
        """Joint torques (N m) applied during the next ``step`` (motors disabled first,
        ``disable_motors``)."""
        if self._pending:
            self._flush_body(body)
        self._motor_array(body, joints, pybullet.TORQUE_CONTROL, forces=torques)

    def inverse_dynamics(
        self, body: int, q: list[float], qdot: list[float], qddot: list[float]
    ) -> list[float]:
        """Joint torques ``M(q) qddot + C(q, qdot) qdot + g(q)`` of PyBullet's own model of
        the body (every movable joint, in joint order), from its URDF's inertias (lists in and
        out: the per-physics-step path of ``control: dynamic``, without numpy's conversions)."""
        if self._pending:
            self._flush_body(body)
        return self._inverse_dynamics(body, q, qdot, qddot)

    def joint_states(self, body: int, joints: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (rad) and velocities (rad/s) of ``joints``."""
        q, qdot = self.joint_state_lists(body, joints)
        return np.array(q, dtype=float), np.array(qdot, dtype=float)

    def joint_state_lists(self, body: int, joints: Sequence[int]) -> tuple[list, list]:
        """``joint_states`` as two lists of floats (no numpy)."""
        if self._pending:
            self._flush_body(body)
        q, qdot, *_ = zip(*self._joint_states(body, joints))
        return list(q), list(qdot)

    def set_base_poses(
        self, bodies: Sequence[int], positions: np.ndarray, quats: np.ndarray | None = None
    ) -> None:
        """Move bodies' bases (positions ``(n, 3)``, quaternions ``(n, 4)`` ``x, y, z, w``)."""
        if self._pending:
            self.flush()
        reset = self._reset_base
        rows = quats.tolist() if quats is not None else [[0.0, 0.0, 0.0, 1.0]] * len(bodies)
        for body, c, q in zip(bodies, positions.tolist(), rows):
            reset(body, c, q)

    def joint_velocities(self, body: int, joints: Sequence[int]) -> np.ndarray:
        """Joint velocities (rad/s)."""
        if self._pending:
            self._flush_body(body)
        states = pybullet.getJointStates(body, list(joints), physicsClientId=self._id)
        return np.array([s[1] for s in states], dtype=float)

    def base_pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """World position and quaternion (``x, y, z, w``) of a body's base."""
        if self._pending:
            self._flush_body(body)
        pos, quat = pybullet.getBasePositionAndOrientation(body, physicsClientId=self._id)
        return np.asarray(pos), np.asarray(quat)

    def link_state(self, body: int, link: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World position and quaternion of a link's URDF frame and its linear velocity."""
        if self._pending:
            self._flush_body(body)
        s = self._link_state(body, link, computeLinkVelocity=1, computeForwardKinematics=1)
        return np.asarray(s[4]), np.asarray(s[5]), np.asarray(s[6])

    def link_frames(self, body: int, links: Sequence[int]) -> np.ndarray:
        """World poses ``(n, 7)`` (position, quaternion ``x, y, z, w``) of links' URDF frames,
        from the joints as they are now (one call)."""
        if self._pending:
            self._flush_body(body)
        if not links:
            return np.zeros((0, 7))
        states = self._link_states(body, links, computeForwardKinematics=1)
        return np.array([s[4] + s[5] for s in states], dtype=float)

    def link_bounding_spheres(self, body: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Spheres that hold each link's collision shapes whatever the joints: per link (joint
        order) the centre in the link's URDF frame ``(n, 3)`` and the radius ``(n,)`` (m), and
        the base's sphere in the world ``(4,)`` (centre, radius; the base must be fixed). Each
        is the sphere around PyBullet's own bounding box of the shapes (margins included) in
        the pose they have now, carried along rigidly with its link."""
        n = self.num_joints(body)
        frames = self.link_frames(body, list(range(n)))
        centres, radii = np.zeros((n, 3)), np.zeros(n)
        for link in range(n):
            lo, hi = self._aabb(body, link)
            pos, quat = frames[link, :3], frames[link, 3:]
            rot = np.asarray(pybullet.getMatrixFromQuaternion(quat.tolist())).reshape(3, 3)
            centres[link] = rot.T @ (0.5 * (lo + hi) - pos)
            radii[link] = 0.5 * float(np.linalg.norm(hi - lo))
        lo, hi = self._aabb(body, -1)
        base = np.append(0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo)))
        return centres, radii, base

    def _aabb(self, body: int, link: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = pybullet.getAABB(body, link, physicsClientId=self._id)
        return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)

    def link_positions(
        self, body: int, links: Sequence[int], centre_of_mass: bool = False
    ) -> np.ndarray:
        """World positions ``(n, 3)`` of links' URDF frames (or centres of mass)."""
        if self._pending:
            self._flush_body(body)
        states = pybullet.getLinkStates(
            body, list(links), computeForwardKinematics=True, physicsClientId=self._id
        )
        k = 0 if centre_of_mass else 4
        return np.array([s[k] for s in states], dtype=float)

    def link_boxes(self, body: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """Axis-aligned bounding boxes ``(low, high)`` of the base (first) and every link."""
        if self._pending:
            self._flush_body(body)
        return [self._aabb(body, link) for link in range(-1, self.num_joints(body))]

    def snapshot(self) -> int:
        """Save the whole physics state in memory (solver warm starts included)."""
        if self._pending:
            self.flush()
        return pybullet.saveState(physicsClientId=self._id)

    def restore(self, state: int) -> None:
        """Restore a ``snapshot`` bit-identically."""
        if self._pending:
            self.flush()
        pybullet.restoreState(state, physicsClientId=self._id)

    def step(self) -> None:
        """One physics step (motors, gravity, contacts)."""
        if self._pending:
            self.flush()
        self._step()

    # -- contacts ---------------------------------------------------------------------------
    def closest_points(self, body_a: int, body_b: int, max_distance: float) -> list[ContactPoint]:
        """Closest-point pairs between two bodies within ``max_distance`` (m)."""
        if self._pending:
            self.flush()
        return [ContactPoint(p[3], p[4], p[8]) for p in self._closest(body_a, body_b, max_distance)]

    def touching(self, body: int, others: Sequence[int]) -> bool:
        """Whether ``body`` touches (distance <= 0) any of ``others``."""
        if self._pending:
            self.flush()
        closest = self._closest
        return any(closest(body, other, 0.0) for other in others)

    def min_distance(self, body: int, others: Sequence[int], max_distance: float) -> float:
        """Smallest distance (m) from ``body`` to any of ``others``, capped at ``max_distance``."""
        if self._pending:
            self.flush()
        best = max_distance
        closest = self._closest
        for other in others:
            for p in closest(body, other, max_distance):
                best = min(best, p[8])
        return best

    # -- rendering --------------------------------------------------------------------------
    def render(self, camera: Camera) -> np.ndarray:
        """An RGB image ``(camera.height, camera.width, 3)`` uint8 (CPU renderer, headless)."""
        if self._pending:
            self.flush()
        img = pybullet.getCameraImage(
            camera.width,
            camera.height,
            camera.view_matrix(),
            camera.projection_matrix(),
            renderer=pybullet.ER_TINY_RENDERER,
            physicsClientId=self._id,
        )
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (camera.height, camera.width, 4))
        return rgba[:, :, :3].copy()
