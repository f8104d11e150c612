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

Last line: ``{"env_steps_per_s", "shielded_steps_per_s", "panda_reach_steps_per_s", "ratio",
"shielded_ratio", "sim_s_per_s": {...}, ...}``. Each env is measured in ``--rounds`` alternating
rounds; the median round is reported, so a burst of load on the machine hits all alike.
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()

    ours = gym.make("SafeShield/DrawLetter-v0", terminate_on_collision=False)
    shielded = gym.make("SafeShield/DrawLetterShielded-v0", terminate_on_collision=False)
    try:
        import panda_gym  # noqa: F401

        panda = gym.make("PandaReach-v3")
    except ImportError:
        panda = None
    a, s, b = [], [], []
    for r in range(args.rounds):
        a.append(steps_per_s(ours, args.steps, seed=r))
        s.append(steps_per_s(shielded, args.steps, seed=r))
        if panda is not None:
            b.append(steps_per_s(panda, args.steps, seed=r))
    dt_ours = ours.unwrapped.dt
    res = {
        "env_steps_per_s": float(np.median(a)),
        "shielded_steps_per_s": float(np.median(s)),
        "rounds": args.rounds,
        "steps": args.steps,
        "sim_s_per_step": {"draw_letter": dt_ours},
    }
    res["sim_s_per_s"] = {"draw_letter": res["env_steps_per_s"] * dt_ours}
    res["sim_s_per_s"]["draw_letter_shielded"] = res["shielded_steps_per_s"] * dt_ours
    res["panda_reach_steps_per_s"] = float(np.median(b)) if b else None
    if b:
        dt_panda = float(panda.unwrapped.sim.dt)
        res["sim_s_per_step"]["panda_reach"] = dt_panda
        res["sim_s_per_s"]["panda_reach"] = res["panda_reach_steps_per_s"] * dt_panda
        res["ratio"] = res["env_steps_per_s"] / res["panda_reach_steps_per_s"]
        res["shielded_ratio"] = res["shielded_steps_per_s"] / res["panda_reach_steps_per_s"]
    for env in (ours, shielded) + ((panda,) if panda is not None else ()):
        env.close()
    _timing.emit(res)


if __name__ == "__main__":
    main()
