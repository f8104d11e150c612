"""The nominal policy: HSMM forward variable + Riccati tracking MPC + via-points around the
human's *expected* occupancy (paper Alg. 1 lines 10-11, Sec. III-A end, III-D).

Each step: update the forward variable with the measured EE state (paused while the shield's
stop is active), predict the state sequence over ``N_p`` steps, solve the MPC; then check the
predicted EE positions at the via-point steps (paper: 10 and 20) against the expected occupancy
of the measured arm. Where the EE ball meets it, the point is moved along the normal of the plane
of forearm and upper arm, on the side the EE approaches from, until it lies just outside, and the
MPC is solved again with those via-points (cost ``c_x I`` on position).

[`HSMMMPCPolicy.from_env`][policies.hsmm_mpc.HSMMMPCPolicy.from_env] without ``replanning`` builds
``DEFAULT_REPLANNING``: C3, the planner that asks the shield, as ``safeshield reproduce`` runs it
(same policy config, same fitted model). C2 (``"paper"``) is the paper's baseline: its via-points
around the *expected* occupancy pull the plan off the letter (0.1-0.27 m in the reproduction's Table
II) and, under the shield, into hundreds of interventions, so it rarely passes the env's success
test; ask for it explicitly.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from policies.geometry_kernels import PaperViaPoints
from policies.hsmm import HSMM, HSMMFilter
from policies.models import HSMMPolicyConfig, get_model, load_policy_config, make_mpc
from policies.mpc import TrackingMPC
from policies.replanning import MODES, ShieldAwareReplanner, hand_capsules, via_weight
from safeshield_env.envs.layout import OBS, SHIELD_ACTIVE
from safeshield_env.geometry import Capsule
from safeshield_env.human.motion import ARM
from safeshield_env.human.sensor import Measurement
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.shield.occupancy import HumanOccupancy
from safeshield_env.shield.wrapper import ShieldWrapper, shield_of

#: Parts of the timing breakdown (``HSMMMPCPolicy.timings``).
PARTS = ("update", "predict", "mpc", "viapoints")

#: Replanning of ``HSMMMPCPolicy.from_env`` when none is asked for: ``"shield"``, ours (C3:
#: the mode ``safeshield reproduce`` runs for condition C3, ``REPLANNING["C3"]`` there; the
#: tests check that they agree). It draws S, M and C to the env's success test with and
#: without the default shield; ``"paper"`` (C2) does not.
DEFAULT_REPLANNING = "shield"


class HSMMMPCPolicy:
    """Minimal-intervention nominal policy with SB3's ``predict`` interface.

    Parameters
    ----------
    model : HSMM
        Fitted HSMM of the letter.
    mpc : TrackingMPC
        The tracking MPC of ``model``.
    config : HSMMPolicyConfig
        Horizon, via-point steps, weights.
    a_max : float
        The env's EE acceleration limit (action 1.0), m/s^2.
    dt : float
        Control period, s.
    sensor_rate_hz : float
        Rate of the human sensor (its velocity is differenced over ``1 / rate``).
    occupancy : ShieldConfig
        Human model whose *expected* accelerations give the occupancy to plan around (the arm
        parts: the observation holds the tracked arm).
    ee_radius : float
        Radius of the robot's ball, m.
    ball_offset : array (3,), optional
        Offset of the robot ball's centre from the EE point (world frame), m.
    replanning : {"none", "paper", "shield"}
        C1, C2 or C3 (module notes); default ``"none"`` (C3 needs ``shield_aware``:
        [`from_env`][policies.hsmm_mpc.HSMMMPCPolicy.from_env] builds it, and ``DEFAULT_REPLANNING``
        is its default).
    shield_aware : ShieldAwareReplanner, optional
        C3's planner (required for ``replanning="shield"``;
        [`from_env`][policies.hsmm_mpc.HSMMMPCPolicy.from_env] builds it).
    margin : float
        Clearance (m) by which a moved via-point lies outside the expected occupancy (C2).
    """

    def __init__(
        self,
        model: HSMM,
        mpc: TrackingMPC,
        config: HSMMPolicyConfig,
        a_max: float,
        dt: float,
        sensor_rate_hz: float = 60.0,
        occupancy: ShieldConfig | None = None,
        ee_radius: float = 0.19,
        ball_offset: np.ndarray | None = None,
        replanning: str = "none",
        shield_aware: ShieldAwareReplanner | None = None,
        margin: float = 0.02,
    ):
        if replanning not in MODES:
            raise ValueError(f"replanning must be one of {list(MODES)}, got {replanning!r}")
        if replanning == "shield" and shield_aware is None:
            raise ValueError("replanning='shield' needs a ShieldAwareReplanner (see from_env)")
        self.model = model
        self.mpc = mpc
        self.config = config
        self.a_max = float(a_max)
        self.dt = float(dt)
        self.diff_dt = 1.0 / float(sensor_rate_hz)
        occ = occupancy if occupancy is not None else ShieldConfig.load("paper")
        # the observation's arm: person 0's tracked arm (the shield protects every person)
        self.expected = HumanOccupancy(
            dataclasses.replace(occ, model="arm", people=("",)), "expected"
        )
        self._paper_vias = PaperViaPoints(self.expected)
        self.ee_radius = float(ee_radius)
        self.ball_offset = np.zeros(3) if ball_offset is None else np.asarray(ball_offset, float)
        self.replanning = replanning
        self.shield_aware = shield_aware
        self.margin = float(margin)
        self.horizon = int(config.horizon)
        self.via_steps = tuple(int(h) for h in config.via_steps)
        self._models: dict[int, HSMMFilter] = {}
        self.timings: dict[str, list[int]] = {k: [] for k in PARTS}
        self.step_times: list[int] = []
        #: Via-points of the last step: ``{h: (original, moved)}`` positions, for plotting.
        self.last_via_points: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.last_plan: np.ndarray | None = None

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_env(
        cls,
        env: Any,
        replanning: str = DEFAULT_REPLANNING,
        policy_config: HSMMPolicyConfig | None = None,
        cache_dir: str | None = None,
        **kwargs: Any,
    ) -> HSMMMPCPolicy:
        """The policy for a DrawLetter env: the HSMM fitted on the env's own demonstrations
        (from ``env.unwrapped.planning_context()``,
        [`PlanningEnv`][safeshield_env.contracts.PlanningEnv]: generated or from a file; cached),
        the letter's policy config (``policies.models.load_policy_config``: K from
        ``hsmm_<L>.yaml``, else chosen from the demonstrations), its dt, acceleration limit, sensor
        rate and EE ball; for C2/C3 the via-point weight derived from the plan
        ([`via_weight`][policies.replanning.via_weight]), for C3 the shield's model (the env's own
        shield's when it has one, else the default preset).

        ``replanning`` defaults to ``DEFAULT_REPLANNING`` (C3, as the reproduction runs
        it), so ``from_env(env)`` on the env's defaults draws the letter to its success test,
        shielded or not; ``"paper"`` (C2) and ``"none"`` (C1) are the experiment's baselines."""
        ctx = env.unwrapped.planning_context()
        demos = ctx.demos
        pcfg = policy_config if policy_config is not None else load_policy_config(demos.letter)
        model = get_model(demos, pcfg, cache_dir=cache_dir)
        mpc = make_mpc(model, pcfg, dt=ctx.dt)
        if replanning != "none" and pcfg.c_x_fraction is not None:
            m = model.filter()
            xi0 = np.concatenate([ctx.reference[0, :3], np.zeros(3)])
            m.update(xi0)
            mpc.c_x = via_weight(mpc, xi0, m.predict(pcfg.horizon), pcfg.via_steps,
                                 pcfg.c_x_fraction)  # fmt: skip
        shield_aware = None
        if replanning == "shield":
            wrapper = shield_of(env)
            shield = wrapper.shield_config if wrapper is not None else ShieldConfig.load("default")
            start = ctx.robot_model.controller.solve(ctx.reference[0, :3])
            shield_aware = ShieldAwareReplanner(
                shield,
                ctx.dt,
                ctx.robot.a_brake,
                hand_capsules(ctx.robot_model, start),
                ctx.workspace,
                ctx.plane_normal,
                check=None if wrapper is None else _shield_check(wrapper, ctx.robot.a_max),
            )
        return cls(
            model,
            mpc,
            pcfg,
            a_max=ctx.robot.a_max,
            dt=ctx.dt,
            sensor_rate_hz=ctx.sensor_rate_hz,
            ee_radius=ctx.ee_ball_radius,
            ball_offset=ctx.ee_ball_offset,
            replanning=replanning,
            shield_aware=shield_aware,
            **kwargs,
        )

    # -- single-env interface -------------------------------------------------------------
    def reset(self) -> None:
        """Start a new episode (single-env use of ``__call__``)."""
        self._models.pop(0, None)
        if self.shield_aware is not None:
            self.shield_aware.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalised action for one observation (state kept inside; see
        [`reset`][policies.hsmm_mpc.HSMMMPCPolicy.reset])."""
        return self._act(self.model_for(0), np.asarray(obs, dtype=float))

    def model_for(self, i: int) -> HSMMFilter:
        """The HSMM forward variable of env ``i``; env 0 is the single-env ``__call__``'s."""
        m = self._models.get(i)
        if m is None:
            m = self.model.filter()
            self._models[i] = m
        return m

    # -- SB3 interface --------------------------------------------------------------------
    def predict(
        self,
        observation: np.ndarray,
        state: tuple | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, tuple]:
        """SB3-style ``predict``: batched or single observations, per-env forward variables.

        ``state`` is the tuple of per-env forward variables returned by the previous call
        (``None`` at the start); ``episode_start[i]`` resets env ``i``. The policy is
        deterministic; ``deterministic`` is accepted for compatibility.
        """
        obs = np.asarray(observation, dtype=float)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        n = batch.shape[0]
        starts = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool)
        actions = np.empty((n, 3), np.float32)
        alphas = []
        for i in range(n):
            m = self.model_for(i)
            if starts.reshape(-1)[i] if starts.size == n else False:
                m.reset()
            elif state is not None and i < len(state):
                m.set_alpha(state[i])
            actions[i] = self._act(m, batch[i])
            alphas.append(m.alpha)
        return (actions[0] if single else actions), tuple(alphas)

    # -- one step -------------------------------------------------------------------------
    def _act(self, model: HSMMFilter, obs: np.ndarray) -> np.ndarray:
        t0 = time.perf_counter_ns()
        xi = np.concatenate([obs[OBS["ee_pos"]], obs[OBS["ee_vel"]]])
        holding = self.shield_aware is not None and self.shield_aware.holding
        model.paused = bool(obs[SHIELD_ACTIVE] > 0.5) or holding
        model.update(xi)
        t1 = time.perf_counter_ns()
        seq = model.predict(self.horizon)
        t2 = time.perf_counter_ns()
        u0, traj, _ = self.mpc.solve(xi, seq)
        t3 = time.perf_counter_ns()
        self.last_via_points = {}
        if self.replanning != "none":
            if self.replanning == "paper":
                via = self._via_points(obs, traj)
            else:
                meas = self.measurement_from_obs(obs)
                via = self.shield_aware.via_points(meas, traj)
                self.last_via_points = self.shield_aware.last_via_points
            if via:
                u0, traj, _ = self.mpc.solve(
                    xi, seq, via_points={h: (p, None) for h, p in via.items()}
                )
            if self.replanning == "shield":
                u0 = self.shield_aware.limit_speed(meas, xi[:3], xi[3:], u0)
        t4 = time.perf_counter_ns()
        self.last_plan = traj
        for name, dt_ns in zip(PARTS, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            self.timings[name].append(dt_ns)
        self.step_times.append(t4 - t0)
        return _action(u0, self.a_max)

    def measurement_from_obs(self, obs: np.ndarray) -> Measurement | None:
        """The tracked arm's measurement in the observation (None without a human)."""
        arm = _arm_from_obs(obs)
        if arm is None:
            return None
        # The observation carries the latest sample; its age is below one sensor period.
        return Measurement(stamp=0.0, names=ARM, pos=arm[0], vel=arm[1], diff_dt=self.diff_dt)

    def expected_capsules(self, obs: np.ndarray, steps: np.ndarray) -> Capsule | None:
        """Expected arm occupancy over the control steps ``steps`` ahead: batch (len, parts)."""
        m = self.measurement_from_obs(obs)
        if m is None:
            return None
        steps = np.asarray(steps, dtype=float)
        return self.expected.capsules(m, (steps - 1.0) * self.dt, steps * self.dt)

    def _via_points(self, obs: np.ndarray, traj: np.ndarray) -> dict[int, np.ndarray]:
        arm = _arm_from_obs(obs)
        if arm is None:
            return {}
        steps = np.array(self.via_steps)
        pts = traj[steps, :3] + self.ball_offset
        # along the normal of the arm's plane, robot side, until reach clear (one compiled call)
        moved, ok = self._paper_vias.move(
            pts, obs[OBS["ee_pos"]] + self.ball_offset, *arm, (steps - 1.0) * self.dt,
            steps * self.dt, self.diff_dt, self.ee_radius + self.margin,
        )  # fmt: skip
        out: dict[int, np.ndarray] = {}
        for j in np.flatnonzero(ok):  # via-points are EE positions: take the offset off again
            ee = moved[j] - self.ball_offset
            out[int(steps[j])] = ee
            self.last_via_points[int(steps[j])] = (pts[j] - self.ball_offset, ee)
        return out


def _arm_from_obs(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The tracked arm's positions and velocities (3, 3) in the observation; None when there
    is no human (the env writes zeros then)."""
    pos = obs[OBS["human_pos"]].reshape(3, 3)
    if not np.any(pos):
        return None
    return pos, obs[OBS["human_vel"]].reshape(3, 3)


def _action(u: np.ndarray, a_max: float) -> np.ndarray:
    """The normalised action (float32) of the EE input ``u`` (m/s^2)."""
    return np.clip(u / a_max, -1.0, 1.0).astype(np.float32)


def _shield_check(shield: ShieldWrapper, a_max: float) -> Callable[[np.ndarray], bool]:
    """``u -> bool``: whether ``shield`` would execute the EE input ``u`` (m/s^2)."""
    # the action exactly as __call__ returns it (float32), so that the shield checks what it
    # will be given and its step reuses this verdict
    return lambda u: bool(shield.would_verify(_action(np.asarray(u), a_max)))


__all__ = ["DEFAULT_REPLANNING", "HSMMMPCPolicy", "PARTS"]
