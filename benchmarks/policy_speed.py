"""Time the nominal policy step (HSMM update + predict + via-points + Riccati MPC) in closed loop.

The loop runs letter M (by default) on the pure-numpy double integrator, no env: each step
measures the HSMM forward update with the current state, the N_p-step state-sequence
prediction, the via-point check of the previous plan against the expected occupancy of a still
human arm held across the letter (``policies.hsmm_mpc.HSMMMPCPolicy``; a via-point is placed
whenever the plan meets it) and the MPC solve (Riccati recursion and forward pass), then
applies ``u0``. When the
letter is finished (final state, at rest) or a step limit is hit, it starts over, until ``n``
steps are timed. The last line printed is one JSON object::

    {"step": {"median_ms", "p99_ms", "n"}, "parts": {NAME: {"median_ms"}}, ...}

Parts are the stages in :data:`STAGES`, run in order on a shared context; a via-point stage (the
lead's ``policies/hsmm_mpc.py``) slots in between ``hsmm_predict`` and ``riccati`` by adding a
``("viapoints", fn)`` entry that sets ``ctx["via_points"]``.

Usage: ``python benchmarks/policy_speed.py [--letter M] [--n 2000] [--cache-dir DIR]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout, not installed

from policies.hsmm_mpc import HSMMMPCPolicy  # noqa: E402
from policies.models import get_model, load_policy_config, make_mpc  # noqa: E402
from safeshield_env.envs.layout import OBS, OBS_SIZE  # noqa: E402
from safeshield_env.task.letters import generate_demos, reference  # noqa: E402

Stage = Callable[[dict[str, Any]], None]


def _hsmm_update(ctx: dict[str, Any]) -> None:
    ctx["hsmm"].update(ctx["xi"])


def _hsmm_predict(ctx: dict[str, Any]) -> None:
    ctx["seq"] = ctx["hsmm"].predict(ctx["horizon"])


#: A still human arm across the upper part of letter M (shoulder, elbow, wrist), m.
ARM_ACROSS = np.array([[0.95, 0.35, 0.95], [0.75, 0.15, 0.75], [0.52, 0.0, 0.78]])


def _viapoints(ctx: dict[str, Any]) -> None:
    traj = ctx.get("traj")
    ctx["via_points"] = None
    if traj is None:
        return
    obs = ctx["obs"]
    obs[OBS["ee_pos"]], obs[OBS["ee_vel"]] = ctx["xi"][:3], ctx["xi"][3:]
    vias = ctx["policy"]._via_points(obs, traj)
    ctx["vias_placed"] += bool(vias)
    ctx["via_points"] = {h: (p, None) for h, p in vias.items()} or None


def _riccati(ctx: dict[str, Any]) -> None:
    ctx["u0"], ctx["traj"], _ = ctx["mpc"].solve(ctx["xi"], ctx["seq"], ctx.get("via_points"))


#: The timed stages of one policy step, in order.
STAGES: list[tuple[str, Stage]] = [
    ("hsmm_update", _hsmm_update),
    ("hsmm_predict", _hsmm_predict),
    ("viapoints", _viapoints),
    ("riccati", _riccati),
]


def run(
    letter: str = "M",
    n: int = 2000,
    warmup: int = 50,
    cache_dir: str | None = None,
    stages: list[tuple[str, Stage]] | None = None,
) -> dict[str, Any]:
    """Closed-loop timing of ``stages``; returns the JSON-ready summary."""
    stages = stages if stages is not None else STAGES
    cfg = load_policy_config(letter)
    demos = generate_demos(letter)
    hsmm = get_model(demos, cfg, cache_dir=cache_dir)
    mpc = make_mpc(hsmm, cfg)
    ref, _ = reference(demos)
    a, b = mpc.A, mpc.B
    policy = HSMMMPCPolicy(hsmm, mpc, cfg, a_max=10.0, dt=mpc.dt)
    obs = np.zeros(OBS_SIZE)
    obs[OBS["human_pos"]] = ARM_ACROSS.reshape(-1)
    ctx: dict[str, Any] = {
        "hsmm": hsmm,
        "mpc": mpc,
        "horizon": cfg.horizon,
        "policy": policy,
        "obs": obs,
        "vias_placed": 0,
    }
    names = [name for name, _ in stages]
    part_t = {name: [] for name in names}
    step_t: list[float] = []
    episodes = 0
    max_len = 3 * len(ref)

    def new_episode() -> None:
        nonlocal episodes
        hsmm.reset()
        ctx["xi"] = ref[0].copy()
        ctx["k"] = 0
        episodes += 1

    new_episode()
    clock = time.perf_counter
    total = warmup + n
    for i in range(total):
        t_start = clock()
        for name, fn in stages:
            t0 = clock()
            fn(ctx)
            if i >= warmup:
                part_t[name].append(clock() - t0)
        if i >= warmup:
            step_t.append(clock() - t_start)
        ctx["xi"] = a @ ctx["xi"] + b @ ctx["u0"]
        ctx["k"] += 1
        done = (
            hsmm.state_probabilities[hsmm.final_state] > 0.9
            and np.linalg.norm(ctx["xi"][3:]) < 5e-3
        )
        if done or ctx["k"] >= max_len:
            new_episode()
    steps = np.asarray(step_t) * 1e3
    return {
        "step": {
            "median_ms": float(np.median(steps)),
            "p99_ms": float(np.percentile(steps, 99)),
            "n": int(steps.size),
        },
        "parts": {name: {"median_ms": float(np.median(part_t[name]) * 1e3)} for name in names},
        "letter": letter,
        "horizon": cfg.horizon,
        "n_states": hsmm.n_states,
        "d_max": hsmm.d_max,
        "episodes": episodes,
        "steps_with_via_points": int(ctx["vias_placed"]),
    }


def main(argv: list[str] | None = None) -> None:
    """Command line entry point; prints the summary JSON as the last line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--letter", default="M")
    ap.add_argument("--n", type=int, default=2000, help="timed steps (>= 1000)")
    ap.add_argument("--cache-dir", default=None, help="model cache folder")
    args = ap.parse_args(argv)
    if args.n < 1000:
        ap.error("--n must be >= 1000")
    print(json.dumps(run(args.letter, args.n, cache_dir=args.cache_dir)))


if __name__ == "__main__":
    main()
