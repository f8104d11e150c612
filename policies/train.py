"""``safeshield train``: the command-line front of :func:`policies.rl.train`.

Kept apart from :mod:`policies.rl` so that building the ``safeshield`` parser does not import
torch and stable-baselines3 (seconds); they load when the command runs.
"""

from __future__ import annotations

import json
from typing import Any


def register(sub) -> None:
    """Add ``safeshield train`` to the CLI's subparsers."""
    t = sub.add_parser(
        "train",
        help="train an SB3 agent (PPO, SAC, TD3) with or without the shield",
        description="Train an SB3 agent on SafeShield/DrawLetter-v0. Ctrl-C saves a checkpoint; "
        "--resume --out RUN continues it to the same total step count.",
    )
    t.add_argument("--algo", required=True, choices=["ppo", "sac", "td3"])
    t.add_argument(
        "--config",
        help="train config: a name under configs/train or a YAML path "
        "(default configs/train/<algo>.yaml)",
    )
    sh = t.add_mutually_exclusive_group()
    sh.add_argument(
        "--shield",
        dest="shield",
        action="store_true",
        default=None,
        help="train inside the shield (default: the config's shield.enabled)",
    )
    sh.add_argument("--no-shield", dest="shield", action="store_false")
    t.add_argument("--timesteps", type=int, help="total env steps (config: n_timesteps)")
    t.add_argument("--seed", type=int, help="seed (config: train.seed)")
    t.add_argument("--n-envs", type=int, help="parallel envs (config: n_envs)")
    t.add_argument("--letter", choices=["S", "M", "C"], help="letter (config: env.letter)")
    t.add_argument("--human", help="motion spec or 'none' (config: env.human_motion)")
    t.add_argument("--out", help="run folder (default runs/<algo>_<shield|noshield>_s<seed>)")
    t.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its latest checkpoint"
    )
    t.add_argument("--no-progress-bar", action="store_true", help="no progress bar")
    t.add_argument(
        "--verbose",
        type=int,
        default=1,
        choices=[0, 1, 2],
        help="SB3 verbosity (default 1: training tables)",
    )
    t.set_defaults(func=_main)


def _main(args) -> int:
    from policies.rl import train  # heavy imports only when training

    env: dict[str, Any] = {}
    if args.letter:
        env["letter"] = args.letter
    if args.human:
        env["human_motion"] = None if args.human == "none" else args.human
    res = train(
        args.algo,
        args.config,
        shield=args.shield,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        out=args.out,
        resume=args.resume,
        env_overrides=env or None,
        progress_bar=not args.no_progress_bar,
        verbose=args.verbose,
    )
    print(
        json.dumps(
            {
                "run_dir": str(res.run_dir),
                "model": str(res.model_path),
                "timesteps": res.num_timesteps,
                "training": res.training,
                "last_eval": res.last_eval,
            },
            indent=2,
        )
    )
    return 0
