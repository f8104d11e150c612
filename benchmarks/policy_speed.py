"""Time the nominal policy step (HSMM update + predict + MPC + via-points) in closed loop.

The loop runs letter M (by default) on the pure-numpy double integrator, no env, and times the
policy's own step (:meth:`policies.hsmm_mpc.HSMMMPCPolicy.__call__`, C2 by default: the paper's
replanning): the HSMM forward update with the current state, the ``N_p``-step state-sequence
prediction, the MPC solve (Riccati recursion and forward pass), then the via-point check of the
plan against the expected occupancy of a still human arm held across the letter and, whenever
the plan meets it (on every step here), the second MPC solve with the moved via-points. The
action it returns is applied. When the letter is finished (final state, at rest) or a step limit
is hit, it starts over, until ``n`` steps are timed. The last line printed is one JSON object::

    {"step": {"median_ms", "p99_ms", "n"}, "parts": {NAME: {"median_ms"}}, ...}

with the parts of :data:`policies.hsmm_mpc.PARTS` (``viapoints`` includes the second solve).
``--replanning none`` times C1's step (no via-points). C3 needs an env's shield to ask; its step
is timed inside the env by ``make demo`` (Table III).

Usage: ``python benchmarks/policy_speed.py [--letter M] [--n 2000] [--replanning paper]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout, not installed

from policies.hsmm_mpc import HSMMMPCPolicy  # noqa: E402
from policies.models import get_model, load_policy_config, make_mpc  # noqa: E402
from safeshield_env.envs.layout import OBS, OBS_SIZE  # noqa: E402
from safeshield_env.task.letters import generate_demos, reference  # noqa: E402

#: A still human arm across the upper part of letter M (shoulder, elbow, wrist), m.
ARM_ACROSS = np.array([[0.95, 0.35, 0.95], [0.75, 0.15, 0.75], [0.52, 0.0, 0.78]])


def run(
    letter: str = "M",
    n: int = 2000,
    warmup: int = 50,
    cache_dir: str | None = None,
    replanning: str = "paper",
) -> dict[str, Any]:
    """Closed-loop timing of the policy step; returns the JSON-ready summary."""
    cfg = load_policy_config(letter)
    demos = generate_demos(letter)
    hsmm = get_model(demos, cfg, cache_dir=cache_dir)
    mpc = make_mpc(hsmm, cfg)
    ref, _ = reference(demos)
    a, b = mpc.A, mpc.B
    a_max = 10.0
    policy = HSMMMPCPolicy(hsmm, mpc, cfg, a_max=a_max, dt=mpc.dt, replanning=replanning)
    model = policy.model_for(0)  # the HSMMFilter of env 0
    obs = np.zeros(OBS_SIZE)
    obs[OBS["human_pos"]] = ARM_ACROSS.reshape(-1)
    episodes, k, vias = 0, 0, 0
    max_len = 3 * len(ref)
    xi = ref[0].copy()
    policy.reset()
    for i in range(warmup + n):
        if i == warmup:  # drop the warm-up's timings
            policy.step_times.clear()
            for t in policy.timings.values():
                t.clear()
        obs[OBS["ee_pos"]], obs[OBS["ee_vel"]] = xi[:3], xi[3:]
        u = np.asarray(policy(obs), dtype=float) * a_max
        vias += i >= warmup and bool(policy.last_via_points)
        xi = a @ xi + b @ u
        k += 1
        done = model.state_probabilities[hsmm.final_state_] > 0.9 and np.linalg.norm(xi[3:]) < 5e-3
        if done or k >= max_len:
            policy.reset()
            model = policy.model_for(0)
            xi, k = ref[0].copy(), 0
            episodes += 1
    steps = np.asarray(policy.step_times) * 1e-6
    return {
        "step": {
            "median_ms": float(np.median(steps)),
            "p99_ms": float(np.percentile(steps, 99)),
            "n": int(steps.size),
        },
        "parts": {
            name: {"median_ms": float(np.median(t) * 1e-6)} for name, t in policy.timings.items()
        },
        "letter": letter,
        "replanning": replanning,
        "horizon": cfg.horizon,
        "n_states": hsmm.n_states,
        "d_max": hsmm.d_max_,
        "episodes": episodes,
        "steps_with_via_points": int(vias),
    }


def main(argv: list[str] | None = None) -> None:
    """Command line entry point; prints the summary JSON as the last line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--letter", default="M")
    ap.add_argument("--n", type=int, default=2000, help="timed steps (>= 1000)")
    ap.add_argument("--cache-dir", default=None, help="model cache folder")
    ap.add_argument("--replanning", choices=("none", "paper"), default="paper")
    args = ap.parse_args(argv)
    if args.n < 1000:
        ap.error("--n must be >= 1000")
    out = run(args.letter, args.n, cache_dir=args.cache_dir, replanning=args.replanning)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
