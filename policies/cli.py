"""The ``safeshield`` command line: one subcommand per job, each a thin front of a library call.

=============  ==========================================================================
``demo``       :func:`policies.experiments.demo.run_demo`
``reproduce``  :func:`policies.experiments.reproduce.reproduce` (the paper's experiment)
``fit-hsmm``   :func:`policies.models.get_model` (fit and cache a letter's HSMM)
``train``      :func:`policies.rl.train.train`
``sweep``      :func:`policies.rl.sweep.sweep` (train + evaluate over a grid; Ray optional)
``benchmark``  :func:`policies.benchmark.run.run_suite` (a declared suite; Ray optional)
``evaluate``   :func:`policies.rl.evaluate.evaluate`
``motion-stats`` :func:`safeshield_env.human.stats.motion_stats_report` against shield presets
=============  ==========================================================================

Each job's library is imported only when its subcommand runs, so building the parser (and
``safeshield --help``) imports neither torch nor the HSMM stack. Bad input ends with one line
naming it (exit code 2).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from policies.rl import ALGO_NAMES
from safeshield_env.errors import SafeShieldError

LETTERS = ("S", "M", "C")
#: ``--policy`` choices of ``evaluate`` (checked against the library's list by the tests).
EVAL_POLICIES = ("hsmm-mpc", "zero", "random")


#: Help of ``--demos`` (every job that takes it).
DEMOS_HELP = (
    ".npz of demonstrations (2-D handwriting L_x [, L_dx] of shape (demos, T, 2), or 3-D "
    "L_x / L_xi arrays; safeshield_env.task.letters.load_demo_file); default: generated S, M, C"
)


def _env_options(p: argparse.ArgumentParser, what: str = "") -> None:
    """``--letter``, ``--demos`` and ``--human``, the env options several jobs share."""
    p.add_argument(
        "--letter", help=f"letter{what}: {', '.join(LETTERS)}, or with --demos any in the file"
    )
    p.add_argument("--demos", help=DEMOS_HELP)
    p.add_argument(
        "--human",
        help="motion spec (deepmimic:<clip>, a .csv/.bvh/.npz) or 'none'"
        + (" (config: env.human_motion)" if what else ""),
    )


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The env keyword arguments of ``--letter`` / ``--demos`` / ``--human``."""
    kw: dict[str, Any] = {}
    if args.letter:
        kw["letter"] = args.letter
    if args.demos:
        kw["demos"] = args.demos
    if args.human:
        kw["human_motion"] = None if args.human == "none" else args.human
    return kw


def _shield_flags(p: argparse.ArgumentParser, default_help: str) -> None:
    sh = p.add_mutually_exclusive_group()
    sh.add_argument("--shield", dest="shield", action="store_true", default=None, help=default_help)
    sh.add_argument("--no-shield", dest="shield", action="store_false")


# --- demo -------------------------------------------------------------------------------------
def _add_demo(sub) -> None:
    d = sub.add_parser("demo", help="one episode with a scripted tracking controller")
    d.add_argument("--out", default="results/demo", help="output folder (default results/demo)")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--video", action="store_true", help=VIDEO_HELP.format("<out>/episode.mp4"))
    _env_options(d)
    d.set_defaults(func=_demo)


#: Help of ``--video``.
VIDEO_HELP = (
    "also write {} (H.264): robot, human, the shield's reachable and the planner's expected "
    "occupancy"
)


def _demo(args: argparse.Namespace) -> int:
    from policies.experiments.demo import VIDEO_NAME, run_demo

    summary = run_demo(args.out, seed=args.seed, video=args.video, **_env_kwargs(args))
    print(json.dumps(summary, indent=2))
    extra = f", {args.out}/{VIDEO_NAME}" if args.video else ""
    print(f"wrote {args.out}/frame.png, {args.out}/paths.png, {args.out}/summary.json{extra}")
    return 0


def _ray_flags(p) -> None:
    """``--ray`` / ``--ray-address ADDR`` (into ``args.ray_address``; None: sequential)."""
    ray = p.add_mutually_exclusive_group()
    ray.add_argument(
        "--ray",
        action="store_const",
        const="local",
        dest="ray_address",
        help="run the cells as tasks on a local Ray with this machine's CPUs (pip install .[ray])",
    )
    ray.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="run the cells on a running Ray cluster: auto, HOST:PORT or ray://HOST:10001",
    )


# --- reproduce --------------------------------------------------------------------------------
def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="the paper's experiment: Table II, Table III, Fig. 5")
    p.add_argument(
        "--config",
        default=None,
        help="experiment: a name under configs/experiments (default: default) or a YAML path",
    )
    p.add_argument("--out", default="results/default")
    p.add_argument("--human", default=None, help="human motion spec (overrides the config)")
    p.add_argument("--seeds", type=int, default=None, help="number of placements (default: config)")
    p.add_argument(
        "--letters",
        default=None,
        help="comma-separated letters, e.g. M,C (default: the config's; with --demos every "
        "letter of the file)",
    )
    p.add_argument("--demos", default=None, help=DEMOS_HELP)
    p.add_argument("--resume", action="store_true", help="skip cells already in <out>/cells")
    p.add_argument(
        "--video", action="store_true", help=VIDEO_HELP.format("<out>/videos/<L>_<C>_s<seed>.mp4")
    )
    _ray_flags(p)
    p.set_defaults(func=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    from policies.experiments.reproduce import load_experiment, reproduce
    from safeshield_env.task.letters import file_letters

    over: dict[str, Any] = {"human_motion": args.human, "seeds": args.seeds}
    if args.letters:
        over["letters"] = [s.strip() for s in args.letters.split(",") if s.strip()]
    elif args.demos:
        over["letters"] = list(file_letters(args.demos))
    cfg = load_experiment(args.config, **over)
    if args.demos:
        cfg = dataclasses.replace(cfg, env={**cfg.env, "demos": args.demos})
    res = reproduce(
        cfg, args.out, resume=args.resume, video=args.video, ray_address=args.ray_address
    )
    print((Path(args.out) / "table2.md").read_text())
    print((Path(args.out) / "table3.md").read_text())
    print(f"cells run: {res['cells_run']}, resumed: {res['cells_skipped']}; wrote {args.out}/")
    return 0


# --- fit-hsmm ---------------------------------------------------------------------------------
def _add_fit_hsmm(sub) -> None:
    p = sub.add_parser("fit-hsmm", help="fit and cache the HSMM of a letter")
    p.add_argument(
        "--letter", required=True, help=f"{', '.join(LETTERS)}, or with --demos any in the file"
    )
    p.add_argument("--demos", default=None, help=DEMOS_HELP)
    p.add_argument(
        "--config",
        default=None,
        help="policy config (default configs/policy/hsmm_<L>.yaml, else hsmm_default.yaml)",
    )
    p.add_argument(
        "--cache-dir", default=None, help="default $SAFESHIELD_CACHE_DIR or ~/.cache/safeshield"
    )
    p.add_argument("--refit", action="store_true", help="fit again even if cached")
    p.set_defaults(func=_fit_hsmm)


def _fit_hsmm(args: argparse.Namespace) -> int:
    from policies.models import default_cache_dir, get_model, load_policy_config
    from safeshield_env.envs.config import make_config

    # the demonstrations of the default env with this letter: the model from_env will load
    demos = make_config(letter=args.letter, demos=args.demos).make_demos()
    cfg = load_policy_config(args.config or demos.letter)
    t0 = time.perf_counter()
    model = get_model(demos, cfg, cache_dir=args.cache_dir, refit=args.refit)
    print(
        f"HSMM {args.letter}: K={model.n_states}, d_max={model.d_max}, "
        f"log-likelihood {model.log_likelihood_:.1f} over {len(demos)} demonstrations "
        f"({time.perf_counter() - t0:.1f} s, cache {args.cache_dir or default_cache_dir()})"
    )
    return 0


# --- train ------------------------------------------------------------------------------------
def _add_train(sub) -> None:
    t = sub.add_parser(
        "train",
        help="train an SB3 agent (PPO, SAC, TD3) with or without the shield",
        description="Train an SB3 agent on SafeShield/DrawLetter-v0. Ctrl-C or SIGTERM saves a "
        "checkpoint; --resume --out RUN continues it to the same total step count.",
    )
    t.add_argument("--algo", required=True, choices=ALGO_NAMES)
    t.add_argument(
        "--config",
        help="train config: a name under configs/train or a YAML path "
        "(default configs/train/<algo>.yaml)",
    )
    _shield_flags(t, "train inside the shield (default: the config's shield.enabled)")
    t.add_argument("--timesteps", type=int, help="total env steps (config: n_timesteps)")
    t.add_argument("--seed", type=int, help="seed (config: train.seed)")
    t.add_argument("--n-envs", type=int, help="parallel envs (config: n_envs)")
    _env_options(t, " (config: env.letter)")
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
    t.set_defaults(func=_train)


def _train(args: argparse.Namespace) -> int:
    from policies.rl.train import train

    res = train(
        args.algo,
        args.config,
        shield=args.shield,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        out=args.out,
        resume=args.resume,
        env_overrides=_env_kwargs(args) or None,
        progress_bar=not args.no_progress_bar,
        verbose=args.verbose,
    )
    summary = {
        "run_dir": str(res.run_dir),
        "model": str(res.model_path),
        "timesteps": res.num_timesteps,
        "training": res.training,
        "last_eval": res.last_eval,
    }
    print(json.dumps(summary, indent=2))
    return 0


# --- evaluate ---------------------------------------------------------------------------------
def _add_evaluate(sub) -> None:
    e = sub.add_parser(
        "evaluate", help="evaluate a trained model or a named policy, with or without the shield"
    )
    which = e.add_mutually_exclusive_group(required=True)
    which.add_argument(
        "--model",
        help="SB3 model .zip (VecNormalize stats loaded from beside it), or a shipped agent: "
        "pretrained:ppo_M (policies/pretrained/ppo_M.zip)",
    )
    which.add_argument("--policy", choices=EVAL_POLICIES, help="a named policy")
    _shield_flags(e, "run inside the shield (default: as trained; on for --policy)")
    e.add_argument("--episodes", type=int, default=5, help="number of episodes (default 5)")
    e.add_argument(
        "--seed",
        type=int,
        default=0,
        help="episode i resets with seed + i; also seeds the sampling of --stochastic",
    )
    _env_options(e)
    e.add_argument("--stochastic", action="store_true", help="sample actions of an SB3 model")
    e.add_argument("--json", action="store_true", help="print the summary as JSON on the last line")
    e.add_argument("--out", help="also write per-episode figures and summary to this JSON file")
    e.set_defaults(func=_evaluate)


def _evaluate(args: argparse.Namespace) -> int:
    from policies.rl.evaluate import evaluate, format_table
    from safeshield_env.atomic import atomic_open

    ev = evaluate(
        model=args.model,
        policy=args.policy,
        shield=args.shield,
        episodes=args.episodes,
        seed=args.seed,
        env_kwargs=_env_kwargs(args),
        deterministic=not args.stochastic,
    )
    print(format_table(ev))
    if args.out:
        with atomic_open(args.out) as f:
            json.dump(ev.as_dict(), f, indent=2)
        print(f"wrote {args.out}")
    if args.json:
        print(json.dumps(ev.summary, sort_keys=True))
    return 0


#: Subcommand builders, in help order.
# --- motion-stats -----------------------------------------------------------------------------
def _add_motion_stats(sub) -> None:
    p = sub.add_parser(
        "motion-stats",
        help="speed and acceleration of a human motion (as the env plays it) against the shield",
    )
    p.add_argument("spec", help="motion spec: deepmimic:<clip>, a .csv/.bvh/.npz file")
    p.add_argument(
        "--shield",
        action="append",
        help="shield preset or YAML to check against (repeatable; default: default)",
    )
    p.add_argument(
        "--env-config",
        default="default",
        help="env config whose human_placement plays the motion (default: default)",
    )
    p.add_argument("--raw", action="store_true", help="no placement: the motion as loaded")
    p.add_argument("--markdown", action="store_true", help="a markdown table")
    p.set_defaults(func=_motion_stats)


def _motion_stats(args: argparse.Namespace) -> int:
    from safeshield_env.envs.config import make_config
    from safeshield_env.human.stats import motion_stats_report
    from safeshield_env.shield.config import ShieldConfig

    env = make_config(args.env_config, human_motion=args.spec)
    bounds = {name: ShieldConfig.load(name).bounds() for name in args.shield or ["default"]}
    print(
        motion_stats_report(
            args.spec,
            placement=None if args.raw else env.human_placement,
            bounds=bounds,
            fmt="markdown" if args.markdown else "text",
            cleaning=env.human_filter,
        )
    )
    return 0


# --- sweep ------------------------------------------------------------------------------------
def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="training runs over algorithms x configs x shield x seeds, each evaluated",
        description="Train and evaluate every combination (policies.rl.sweep); each finished "
        "cell is saved, --resume skips them and continues interrupted ones from their "
        "checkpoints; --ray / --ray-address run the cells as Ray tasks.",
    )
    p.add_argument("--algos", default="ppo", help="comma-separated: ppo,sac,td3 (default ppo)")
    p.add_argument(
        "--configs",
        default=None,
        help="comma-separated train configs (names under configs/train or paths; default: "
        "each algorithm's own)",
    )
    p.add_argument(
        "--shield", choices=("on", "off", "both"), default="off", help="shield setting(s)"
    )
    p.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    p.add_argument("--timesteps", type=int, help="env steps per run (config: n_timesteps)")
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--out", required=True, help="sweep folder")
    p.add_argument("--resume", action="store_true", help="skip finished cells, continue the rest")
    _ray_flags(p)
    p.set_defaults(func=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    from policies.rl.sweep import sweep, sweep_cells

    def items(text: str | None) -> list[str]:
        return [t.strip() for t in (text or "").split(",") if t.strip()]

    try:
        seeds = [int(s) for s in items(args.seeds)]
    except ValueError:
        raise SafeShieldError(f"--seeds: comma-separated integers, got {args.seeds!r}") from None
    shields = {"on": [True], "off": [False], "both": [False, True]}[args.shield]
    configs: list[str | None] = list(items(args.configs)) or [None]
    cells = sweep_cells(items(args.algos), configs, shields, seeds)
    rows = sweep(
        cells,
        args.out,
        timesteps=args.timesteps,
        eval_episodes=args.eval_episodes,
        resume=args.resume,
        ray_address=args.ray_address,
    )
    print((Path(args.out) / "sweep.md").read_text())
    print(f"{len(rows)} cells; wrote {args.out}/sweep.csv")
    return 0


# --- benchmark --------------------------------------------------------------------------------
def _add_benchmark(sub) -> None:
    p = sub.add_parser(
        "benchmark",
        help="train and evaluate a declared suite (configs/benchmark) into tables and plots",
        description="Train and evaluate a benchmark suite (policies.benchmark): every baseline "
        "x task x shield setting x seed, evaluated on the suite's pools; writes benchmark.csv, "
        "benchmark.json, benchmark.md and plots/ in --out. Finished cells are kept: running "
        "again skips them and continues an interrupted learner from its checkpoint.",
    )
    p.add_argument("--suite", required=True, help="name under configs/benchmark or a YAML path")
    p.add_argument("--out", default=None, help="output folder (default benchmark/<suite>)")
    p.add_argument("--page", default=None, help="also write the results page here (markdown)")
    p.add_argument("--report-only", action="store_true", help="only rebuild the report")
    p.add_argument("--seeds", type=int, nargs="+", help="override the suite's seeds (a pilot)")
    p.add_argument("--timesteps", type=int, help="override the suite's budget (a pilot)")
    p.add_argument("--episodes", type=int, help="override the evaluation episodes (a pilot)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _ray_flags(p)
    p.set_defaults(func=_benchmark)


def _benchmark(args: argparse.Namespace) -> int:
    from policies.benchmark.report import write_report
    from policies.benchmark.run import run_suite
    from policies.benchmark.suite import load_suite

    suite = load_suite(args.suite)
    changes = {"seeds": args.seeds, "timesteps": args.timesteps, "eval_episodes": args.episodes}
    suite = suite.pilot(**{k: v for k, v in changes.items() if v is not None})
    out = Path(args.out) if args.out else Path("benchmark") / suite.name
    if args.report_only:
        write_report(suite, out, args.page)
    else:
        run_suite(suite, out, args.ray_address, args.page, progress=not args.no_progress)
    print((out / "benchmark.md").read_text())
    print(f"wrote {out}/benchmark.csv, benchmark.json, benchmark.md, plots/")
    return 0


COMMANDS: tuple[Callable[[Any], None], ...] = (
    _add_demo,
    _add_reproduce,
    _add_fit_hsmm,
    _add_train,
    _add_sweep,
    _add_benchmark,
    _add_evaluate,
    _add_motion_stats,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    ap = argparse.ArgumentParser(
        prog="safeshield", description="safeshield: formally safe robot motion beside people"
    )
    sub = ap.add_subparsers(dest="command", required=True)
    for add in COMMANDS:
        add(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input ends with a one-line error naming it (exit code 2)."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SafeShieldError as exc:
        print(f"safeshield: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("safeshield: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
