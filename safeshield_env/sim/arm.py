"""The robot arm in the simulation: a fixed-base URDF whose joints follow the shared controller.

``Arm`` places the arm and moves its joints along the joint path of the robot model's
task-space controller (``safeshield_env.robot.controller.Controller``, the same code the
shield predicts the arm with; PyBullet's own inverse kinematics is not used), either exactly
(``control: kinematic``, the default: the joints are set on the path, no dynamics) or through
PyBullet's physics (``control: dynamic``): joint torques at every physics step from computed
torque control, ``tau = ID(q, qdot, qdd_ref + Kp (q_ref - q) + Kd (qdot_ref - qdot)) + b qdot``
with ``ID`` PyBullet's inverse dynamics of the same URDF (``Simulation.inverse_dynamics``)
and ``b`` the URDF's joint damping, within the URDF's effort limits (where the law asks more,
its acceleration is scaled down as a whole, ``Arm.track``). The reference is the verified path
with each control step's velocity change spread over two control steps
(``safeshield_env.sim.robot.reference_ramp``; made in one physics step, as before, the change
needed up to 23 times the Panda's shoulder limit and saturated 17% of the physics steps of
``benchmarks/tracking_bound.py``, 1% now); where the path comes to rest the reference brings
the arm from its measured state to the path's end at rest when the path gets there
(``SimRobot._stop_at_end``, ``SimRobot._stop``: zero velocity and zero error, so it is still
when its path rests, not a settle of the law's). The arm then lags its path by a bounded tracking
error ([`safeshield_env.robot.tracking`][]), measured against the verified path itself, which
the shield inflates every link by.

Under ``control: dynamic`` the arm's physics runs in a PyBullet client of its own
(``Arm.physics``) that holds the arm alone, and the scene's arm (what contact queries,
observations and frames see) is set to the simulated joint state wherever it is looked at
(``Arm.show``). Nothing else in the scene takes part in the physics (the human's pieces
are moved by resets and never collide with the arm), so the arm's motion is the same as in a
shared client, while the physics step does not pay for the scene's ~50 other bodies (41-47 ->
~21 us per step, ``benchmarks/env_speed.py``).
"""

from __future__ import annotations

import numpy as np

from safeshield_env.errors import SafeShieldError
from safeshield_env.robot.config import RobotConfig
from safeshield_env.robot.model import RobotModel
from safeshield_env.sim.simulation import Simulation

#: Pole (per physics step) of the computed-torque loop's discrete error dynamics. The arm
#: integrates semi-implicitly (``qdot' = qdot + h qdd``, ``q' = q + h qdot'``), so the error
#: under ``qdd = -Kp e - Kd edot`` has the characteristic polynomial
#: ``z^2 - (2 - h^2 Kp - h Kd) z + (1 - h Kd)``; both roots at ``TRACKING_POLE`` give
#: ``Kp = (1 - p)^2 / h^2``, ``Kd = (1 - p^2) / h`` (``tracking_gains``). The continuous
#: design used before (w = 120 rad/s, critically damped: ``h^2 Kp = 0.25``, ``h Kd = 1`` at
#: 240 Hz) put one root at 0.75: the arm settled after a stop in 0.07-0.1 s, and that settle
#: time, checked against the human's growing occupancy, made the shield refuse nearly every
#: move of the Panda beside a person. At p = 0.3 it settles in 0.03-0.04 s, p = 0 (deadbeat)
#: in ~0.01 s (measured with ``benchmarks.tracking_bound``, with each control step's velocity
#: change made in one physics step; on the ramped reference, ``safeshield_env.sim.robot.
#: reference_ramp``, which stops on the path by itself, the settle time is the reference's at
#: every pole: Panda 0.025 s, iiwa 0.008 s; with the stop planned from the arm's measured state
#: to the path's end at rest, ``SimRobot._stop_at_end``, the feedback has no error left when the
#: path rests: Panda 0.0125 s, only where the torque falls short, iiwa 0). By the polynomial,
#: the roots stay inside the unit circle while the true acceleration per unit torque is up to
#: 1.73 times the model's at p = 0.3 (w = 120: 1.78, deadbeat: 1.33), so p = 0.3 keeps the old
#: law's tolerance of model error.
TRACKING_POLE = 0.3


def tracking_gains(h: float, pole: float = TRACKING_POLE) -> tuple[float, float]:
    """``(Kp, Kd)`` placing both roots of the discrete error dynamics at ``pole`` for the
    physics step ``h`` (s) (``TRACKING_POLE``)."""
    if not 0.0 <= pole < 1.0:
        raise ValueError(f"pole must be in [0, 1), got {pole}")
    return (1.0 - pole) ** 2 / h**2, (1.0 - pole**2) / h


class Arm:
    """A fixed-base arm in a ``Simulation``, driven by joint angles.

    Parameters
    ----------
    sim : Simulation
        The simulation.
    config : RobotConfig
        Which robot, limits.
    model : RobotModel
        Its kinematics, capsules and controller (``RobotModel.load(config.name)``).
    """

    def __init__(self, sim: Simulation, config: RobotConfig, model: RobotModel):
        self.sim = sim
        self.config = config
        self.model = model
        spec = model.spec
        self.body = sim.load_urdf(spec.urdf, fixed_base=True)
        infos = [sim.joint_info(self.body, j) for j in range(sim.num_joints(self.body))]
        index = {i.link_name: i.index for i in infos}  # link -> PyBullet link (= joint) index
        by_joint = {i.name: i.index for i in infos}
        self.ee_link: int = index[spec.ee_link]
        #: The paper's robot ball (``robot_reach: ee``): centre EE point + offset, radius.
        self.ball_offset = np.asarray(spec.ball_offset, dtype=float)
        self.ball_radius: float = float(spec.ball_radius)
        self.ball_links: tuple[int, ...] = tuple(index[n] for n in spec.ball_links)
        lo, hi = spec.workspace
        #: Box ``(low, high)`` the commanded EE is kept in (``safeshield_env.robot.saturate``).
        self.workspace = (np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
        self.joints = [by_joint[j.name] for j in model.chain.joints]
        self.home = model.home.copy()
        #: The URDF's effort limits (N m) of the arm joints, scaled by ``joint_force``.
        self.max_torque = np.array([infos[j].max_force * config.joint_force for j in self.joints])
        #: Every movable joint (PyBullet's inverse dynamics takes them all, in joint order):
        #: the arm's joints first (the Panda's fingers follow).
        self.dofs = [i.index for i in infos if i.movable]
        if self.dofs[: len(self.joints)] != self.joints:
            raise SafeShieldError(
                f"{spec.urdf}: the arm's joints {self.joints} must be its first movable joints "
                f"(movable: {self.dofs})"
            )
        #: The URDF's joint damping (N m s/rad), which PyBullet applies explicitly: the law
        #: cancels it (uncancelled it drives the iiwa's light wrist joints unstable).
        self.damping = np.array([infos[j].damping for j in self.joints])
        self.kp, self.kd = tracking_gains(sim.time_step)
        #: PyBullet link indices of the whole arm, the base (-1) first.
        self.links = list(range(-1, sim.num_joints(self.body)))
        self._all_links = self.links[1:]
        self._frozen = [by_joint[name] for name, _ in spec.frozen]
        self._frozen_values = [v for _, v in spec.frozen]
        self.q = self.home.copy()
        self._hold_frozen(sim, self.body)
        sim.reset_joints(self.body, self.joints, self.q, None)
        #: The client the arm's physics runs in (``control: dynamic``; module docstring), with
        #: the arm alone as ``physics_body``; None under ``kinematic``.
        self.physics: Simulation | None = None
        self.physics_body = -1
        if config.control == "dynamic":
            self.physics = Simulation(time_step=sim.time_step)
            self.physics_body = self.physics.load_urdf(spec.urdf, fixed_base=True)
            self._hold_frozen(self.physics, self.physics_body)
            self.physics.reset_joints(self.physics_body, self.joints, self.q, None)
            # torques only: PyBullet's velocity motors off
            self.physics.disable_motors(self.physics_body, self.joints)
            # every reset starts from bit-identical physics (solver warm starts included)
            self._physics_snapshot = self.physics.snapshot()
        #: Every movable joint's angles and velocities (lists, PyBullet's order) as
        #: ``joint_state`` last read them; None once a physics step or a reset made them
        #: stale (read anew then). ``track`` starts from them, ``show`` sets the
        #: scene's arm to them.
        self._state: tuple[list[float], list[float]] | None = None
        # the torque law's per-joint constants as plain lists: the law runs on Python floats
        # (the same IEEE operations as numpy's, in the same order; 7-9 joints cost less so
        # than numpy's per-call overhead at every physics step)
        self._n = len(self.joints)
        self._fingers = [0.0] * (len(self.dofs) - self._n)  # no acceleration asked of them
        self._damping = self.damping.tolist()
        self._tau_max = self.max_torque.tolist()
        #: Physics steps since the arm was built on which the law's torque exceeded an effort
        #: limit (``track``; ``benchmarks/tracking_bound.py`` reports their share).
        self.saturations = 0

    def _hold_frozen(self, sim: Simulation, body: int) -> None:
        """Hold the frozen joints at their values (the Panda's fingers, closed: a pen, not a
        gripper)."""
        if self._frozen:
            sim.reset_joints(body, self._frozen, self._frozen_values, None)
            sim.position_control(
                body, self._frozen, self._frozen_values, forces=[20.0] * len(self._frozen)
            )

    def reset(self, pos: np.ndarray) -> None:
        """Place the arm at rest with its EE at ``pos`` (the controller's converged pose from
        home)."""
        self.q = self.model.controller.solve(np.asarray(pos, dtype=float))
        self.sim.cancel(self)
        self.sim.reset_joints(self.body, self.joints, self.q, None)
        self._state = None
        if self.physics is not None:
            self.physics.restore(self._physics_snapshot)
            self.physics.reset_joints(self.physics_body, self.joints, self.q, None)
            # torques only, whatever the restore left
            self.physics.disable_motors(self.physics_body, self.joints)

    def drive(self, q: np.ndarray, qdot: np.ndarray) -> None:
        """Set the joint angles ``q`` and velocities ``qdot`` exactly (``control:
        kinematic``)."""
        self.sim.reset_joints(self.body, self.joints, q.tolist(), qdot.tolist())

    def track(self, q_ref: list[float], qdot_ref: list[float], qddot_ref: list[float]) -> None:
        """Joint torques of the computed-torque law (module docstring) toward the reference
        ``q_ref``, ``qdot_ref``, ``qddot_ref`` (the arm joints' values, as lists) at the arm's
        measured state, applied during the next physics step (``control: dynamic``).

        Where the law's torque exceeds an effort limit, its acceleration is scaled down as a
        whole (``tau = h + alpha (tau_law - h)``, ``h`` the torque at zero acceleration,
        ``alpha`` the largest in [0, 1] within every limit) rather than clipped per joint:
        the arm then falls behind along the acceleration's direction instead of turning off
        it (halves the worst link error of ``benchmarks/tracking_bound.py`` on the Panda)."""
        phys, body = self.physics, self.physics_body
        q_all, qd_all = self._current()
        kp, kd = self.kp, self.kd
        # (zip stops at the arm's joints: the fingers, the dofs after them, get no acceleration)
        qdd = [
            a + kp * (r - q) + kd * (v - qd)
            for a, r, q, v, qd in zip(qddot_ref, q_ref, q_all, qdot_ref, qd_all)
        ]
        damping, tau_max = self._damping, self._tau_max
        tau = [
            t + b * qd
            for t, b, qd in zip(
                phys.inverse_dynamics(body, q_all, qd_all, qdd + self._fingers), damping, qd_all
            )
        ]
        for t, m in zip(tau, tau_max):
            if t > m or t < -m:
                self.saturations += 1
                tau = self._scaled(tau, q_all, qd_all)
                break
        phys.torque_control(body, self.joints, [min(max(t, -m), m) for t, m in zip(tau, tau_max)])

    def _scaled(self, tau: list[float], q_all: list[float], qd_all: list[float]) -> list[float]:
        """``track``'s torque ``tau`` with its acceleration part scaled into the effort limits
        (the clip after it only acts where the zero-acceleration torque alone exceeds one)."""
        zero = [0.0] * len(q_all)
        tau0 = [
            t + b * qd
            for t, b, qd in zip(
                self.physics.inverse_dynamics(self.physics_body, q_all, qd_all, zero),
                self._damping,
                qd_all,
            )
        ]
        alpha = 1.0
        for t, t0, m in zip(tau, tau0, self._tau_max):
            d = t - t0
            if (t > m or t < -m) and d != 0.0:
                alpha = min(alpha, max(((m if d > 0.0 else -m) - t0) / d, 0.0))
        return [t0 + alpha * (t - t0) for t, t0 in zip(tau, tau0)]

    def within_limits(self, q, qdot, qddot, share: float = 1.0) -> bool:
        """Whether the torque of the arm joints' motion ``q``, ``qdot``, ``qddot`` (rows: states)
        under inverse dynamics (plus the cancelled damping) is within ``share`` of the effort
        limits at every row (the fingers at rest where they are)."""
        phys, body = self.physics, self.physics_body
        q_all = self._current()[0]
        fingers_q = q_all[self._n :]
        for qq, vv, aa in zip(q, qdot, qddot):
            tau = phys.inverse_dynamics(
                body, list(qq) + fingers_q, list(vv) + self._fingers, list(aa) + self._fingers
            )
            for t, b, v, m in zip(tau, self._damping, vv, self._tau_max):
                if abs(t + b * v) > share * m:
                    return False
        return True

    def step_physics(self) -> None:
        """One physics step of the arm under the torques of the last ``track``
        (``control: dynamic``)."""
        self._state = None
        self.physics.step()

    def _current(self) -> tuple[list[float], list[float]]:
        """Every movable joint's angles and velocities now (the last read while fresh)."""
        if self._state is None:
            self._state = self.physics.joint_state_lists(self.physics_body, self.dofs)
        return self._state

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured joint angles (rad) and velocities (rad/s) of the arm joints (call it after
        each physics step of ``control: dynamic``: ``track`` and ``show`` reuse the
        read until the next step)."""
        q_all, qd_all = self._current()
        n = self._n
        return np.array(q_all[:n]), np.array(qd_all[:n])

    def show(self, defer: bool = False) -> None:
        """Set the scene's arm to the simulated joint state (every movable joint, angles and
        velocities), where a contact query or a frame is about
        to look at it (``control: dynamic``); ``defer``: only when something next looks at the
        arm in the scene (``Simulation.defer``)."""
        q_all, qd_all = self._current()
        if defer:
            self.sim.defer(self, (self.body,), lambda: self._set_scene(q_all, qd_all))
            return
        self.sim.cancel(self)
        self._set_scene(q_all, qd_all)

    def _set_scene(self, q_all: list[float], qd_all: list[float]) -> None:
        self.sim.reset_joints(self.body, self.dofs, q_all, qd_all)

    def link_frames(self) -> np.ndarray:
        """World poses ``(n, 7)`` of every link's URDF frame (joint order) as the arm is now:
        the physics' state under ``control: dynamic`` (where the scene's copy may lag until
        ``show``), the scene's under ``kinematic``."""
        if self.physics is not None:
            return self.physics.link_frames(self.physics_body, self._all_links)
        return self.sim.link_frames(self.body, self._all_links)

    def close(self) -> None:
        """Disconnect the physics client (idempotent; the scene is the env's)."""
        if self.physics is not None:
            self.physics.close()

    def ee_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured EE position and linear velocity from the simulation (the physics' own arm
        under ``control: dynamic``: the scene's copy may not be posed yet)."""
        if self.physics is not None:
            pos, _, vel = self.physics.link_state(self.physics_body, self.ee_link)
        else:
            pos, _, vel = self.sim.link_state(self.body, self.ee_link)
        return pos, vel

    def joint_speeds(self) -> np.ndarray:
        """Measured joint velocities (rad/s) from the simulation."""
        return self.sim.joint_velocities(self.body, self.joints)

    def link_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Axis-aligned boxes of the base and every link, in ``links`` order."""
        return self.sim.link_boxes(self.body)
