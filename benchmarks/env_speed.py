"""Env throughput: steps/s of SafeShield/DrawLetter-v0, unshielded and shielded (the default
shield: whole robot against the whole body), with random actions, one process, no rendering,
beside PandaReach-v3 (panda-gym) measured in the same run when it is installed.

What one step simulates differs, so the figures are also given per simulated second:

- DrawLetter: 1/60 s; the controller step (damped least squares on the URDF kinematics), 4
  kinematic joint updates at 240 Hz, the human's 10 capsules posed and PyBullet's closest points
  between every robot link and them at each substep, the sensor sample; shielded, plus the
  verification of the proposal (the plan's joints predicted, every link's swept capsules
  against the human's sets).
- PandaReach-v3: 1/25 s; 20 PyBullet physics steps at 500 Hz (motor-driven joints, PyBullet's
  own IK for the EE target), no human.

Both robot control modes are measured: ``kinematic`` (joints set on the path, as above) and
``dynamic`` (4 PyBullet physics steps per control step in a client holding the arm alone,
computed-torque control from PyBullet's inverse dynamics at each, the tracking check at each;
the shield's verification is the same with inflated capsules and one more interval). In both,
the contact monitor queries PyBullet only for the body parts within reach of a link's bounding
sphere (beside the default recorded person: none, so these rows make no closest-point query),
and the scene is posed at a step's end only when something looks at it (nothing does here).
``draw_letter_shielded_dynamic_reaching`` is the shielded dynamic env of ``SafeShield/
DrawLetterShielded-v1`` in the ``reaching`` scenario, where people reach into the robot's path
(and the monitor queries).

``dynamic_floor`` is not an env: it is the PyBullet calls alone that one step of the shielded
dynamic env makes here (per physics substep: inverse dynamics, the torques, the physics step,
the joint read, the link frames the monitor's reach test reads; no Python around them, no
shield, no observation), on that env's own physics client. Its rate bounds what any Python
driving this PyBullet world at this control rate can reach.

Last line: ``{"steps_per_s": {name: ...}, "sim_s_per_s": {...}, "ratio_per_step": {name: x
PandaReach-v3}, "ratio_per_sim_s": {...}, "env_steps_per_s", "shielded_steps_per_s",
"panda_reach_steps_per_s", "ratio", "shielded_ratio", ...}`` with names ``draw_letter``,
``draw_letter_shielded``, ``draw_letter_dynamic``, ``draw_letter_shielded_dynamic``,
``draw_letter_shielded_dynamic_reaching``, ``dynamic_floor``, ``panda_reach``. Each env is
measured in ``--rounds`` alternating rounds; the median round is reported, so a burst of load
on the machine hits all alike.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import safeshield_env  # noqa: F401  (registers the ids)

try:
    import _timing
except ImportError:  # run as a module from the repo root
    from benchmarks import _timing


def steps_per_s(env: gym.Env, steps: int, seed: int) -> float:
    """Random-action steps per second (resets included, as a training loop would)."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def floor_steps_per_s(env: gym.Env, steps: int) -> float:
    """Control steps/s of the PyBullet calls alone of a dynamic step (module docstring), made
    through the env's own :class:`~safeshield_env.sim.simulation.Simulation` (thin wrappers of
    PyBullet's functions, the door the env goes through)."""
    u = env.unwrapped
    u.reset(seed=0)
    arm = u.arm
    phys, body, n = arm.physics, arm.physics_body, u.cfg.robot.substeps
    dofs, joints, links = list(arm.dofs), list(arm.joints), arm.links[1:]
    q, qd = phys.joint_state_lists(body, dofs)
    zeros, tau = [0.0] * len(dofs), [0.0] * len(joints)
    t0 = time.perf_counter()
    for _ in range(steps):
        for _ in range(n):
            phys.inverse_dynamics(body, q, qd, zeros)
            phys.torque_control(body, joints, tau)
            phys.step()
            phys.joint_state_lists(body, dofs)
            phys.link_frames(body, links)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()

    envs: dict[str, gym.Env] = {}
    for control in ("kinematic", "dynamic"):
        kw = {"terminate_on_collision": False, "robot": {"control": control}}
        suffix = "" if control == "kinematic" else "_dynamic"
        envs["draw_letter" + suffix] = gym.make("SafeShield/DrawLetter-v0", **kw)
        envs["draw_letter_shielded" + suffix] = gym.make("SafeShield/DrawLetterShielded-v0", **kw)
    envs["draw_letter_shielded_dynamic_reaching"] = gym.make(
        "SafeShield/DrawLetterShielded-v1", scenario="reaching", robot={"control": "dynamic"}
    )
    try:
        import panda_gym  # noqa: F401

        envs["panda_reach"] = gym.make("PandaReach-v3")
    except ImportError:
        pass
    rates: dict[str, list[float]] = {name: [] for name in envs}
    for r in range(args.rounds):
        for name, env in envs.items():
            rates[name].append(steps_per_s(env, args.steps, seed=r))
    floor = envs["draw_letter_shielded_dynamic"]
    rates["dynamic_floor"] = [floor_steps_per_s(floor, args.steps) for _ in range(args.rounds)]
    steps = {name: float(np.median(v)) for name, v in rates.items()}
    dt = {name: float(env.unwrapped.dt) for name, env in envs.items() if name != "panda_reach"}
    dt["dynamic_floor"] = dt["draw_letter_shielded_dynamic"]
    if "panda_reach" in envs:
        dt["panda_reach"] = float(envs["panda_reach"].unwrapped.sim.dt)
    sim = {name: steps[name] * dt[name] for name in steps}
    res = {
        "steps_per_s": steps,
        "sim_s_per_s": sim,
        "sim_s_per_step": dt,
        "rounds": args.rounds,
        "steps": args.steps,
        # the old keys (kinematic control)
        "env_steps_per_s": steps["draw_letter"],
        "shielded_steps_per_s": steps["draw_letter_shielded"],
        "panda_reach_steps_per_s": steps.get("panda_reach"),
    }
    if "panda_reach" in steps:
        pr, ps = steps["panda_reach"], sim["panda_reach"]
        res["ratio_per_step"] = {k: v / pr for k, v in steps.items() if k != "panda_reach"}
        res["ratio_per_sim_s"] = {k: v / ps for k, v in sim.items() if k != "panda_reach"}
        res["ratio"] = res["ratio_per_step"]["draw_letter"]
        res["shielded_ratio"] = res["ratio_per_step"]["draw_letter_shielded"]
    for env in envs.values():
        env.close()
    _timing.emit(res)


if __name__ == "__main__":
    main()
