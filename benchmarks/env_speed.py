"""Env throughput: steps/s of SafeShield/DrawLetter-v0 with random actions, one process, no
rendering, beside PandaReach-v3 (panda-gym) measured in the same run when it is installed.

Last line: ``{"env_steps_per_s": ..., "panda_reach_steps_per_s": ..., "ratio": ...}``.
Each env is measured in ``--rounds`` alternating rounds; the median round is reported, so a
burst of load on the machine hits both alike.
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
    try:
        import panda_gym  # noqa: F401

        panda = gym.make("PandaReach-v3")
    except ImportError:
        panda = None
    a, b = [], []
    for r in range(args.rounds):
        a.append(steps_per_s(ours, args.steps, seed=r))
        if panda is not None:
            b.append(steps_per_s(panda, args.steps, seed=r))
    res = {"env_steps_per_s": float(np.median(a)), "rounds": args.rounds, "steps": args.steps}
    res["panda_reach_steps_per_s"] = float(np.median(b)) if b else None
    res["ratio"] = res["env_steps_per_s"] / res["panda_reach_steps_per_s"] if b else None
    _timing.emit(res)


if __name__ == "__main__":
    main()
