"""``safeshield demo``: one episode of the env with the scripted tracking controller; writes a
rendered frame, a 3-D plot of EE path, reference and human arm, and a JSON summary."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np

from policies import plots
from policies.scripted import TrackingController
from safeshield_env import ENV_ID
from safeshield_env.atomic import atomic_open
from safeshield_env.envs.layout import OBS


def run_demo(out: str | Path = "results/demo", seed: int = 0, **env_kwargs) -> dict:
    """Run the demo episode and write ``frame.png``, ``paths.png``, ``summary.json`` to ``out``.

    Returns the summary dict (steps, return, success, contacts while moving, tracking errors).
    """
    out = Path(out)
    env = gym.make(ENV_ID, render_mode="rgb_array", **env_kwargs)
    base = env.unwrapped
    policy = TrackingController(base.cfg.robot.a_max)
    obs, info = env.reset(seed=seed)
    ee, arms, errs = [obs[OBS["ee_pos"]].copy()], [], []
    ret, done, frame, steps = 0.0, False, None, 0
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        ret += r
        steps += 1
        done = term or trunc
        ee.append(obs[OBS["ee_pos"]].copy())
        errs.append(info["tracking_error"])
        if steps % 20 == 0 and base.measurement is not None:
            arms.append(obs[OBS["human_pos"]].reshape(3, 3).copy())
        if frame is None and base.time >= 0.5 * base.ref_duration:
            frame = env.render()
    if frame is None:
        frame = env.render()
    env.close()
    plots.save_image(frame, out / "frame.png")
    fig = plots.path_figure(
        {"reference": base.ref[:, :3], "EE": np.asarray(ee)},
        arms[::3],
        title=f"letter {base.cfg.letter}, human {base.cfg.human_motion}",
    )
    plots.save(fig, out / "paths.png")
    summary = {
        "letter": base.cfg.letter,
        "human_motion": base.cfg.human_motion,
        "steps": steps,
        "return": float(ret),
        "success": bool(info["is_success"]),
        "contacts_while_moving": int(info["contacts_while_moving"]),
        "tracking_error_mean_m": float(np.mean(errs)),
        "tracking_error_max_m": float(np.max(errs)),
    }
    with atomic_open(out / "summary.json") as f:
        json.dump(summary, f, indent=2)
    return summary


def register(sub) -> None:
    """Add ``safeshield demo`` to the CLI's subparsers."""
    d = sub.add_parser("demo", help="one episode with a scripted tracking controller")
    d.add_argument("--out", default="results/demo", help="output folder (default results/demo)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--letter", choices=["S", "M", "C"])
    d.add_argument("--human", help="motion spec (deepmimic:<clip>, a .csv/.bvh/.npz) or 'none'")
    d.set_defaults(func=_main)


def _main(args) -> int:
    kwargs = {}
    if args.letter:
        kwargs["letter"] = args.letter
    if args.human:
        kwargs["human_motion"] = None if args.human == "none" else args.human
    summary = run_demo(args.out, seed=args.seed, **kwargs)
    print(json.dumps(summary, indent=2))
    print(f"wrote {args.out}/frame.png, {args.out}/paths.png, {args.out}/summary.json")
    return 0
