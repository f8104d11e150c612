"""The ``safeshield`` command line: one subcommand per job, each a thin front of a library call.

=============  ==========================================================================
``demo``       ``policies.jobs.experiments.demo.run_demo``
``reproduce``  [`policies.jobs.experiments.reproduce.reproduce`][] (the paper's experiment)
``fit-hsmm``   ``policies.models.get_model`` (fit and cache a letter's HSMM)
``train``      ``policies.jobs.rl.train.train``
``sweep``      ``policies.jobs.rl.sweep.sweep`` (train + evaluate over a grid; Ray optional)
``benchmark``  ``policies.jobs.benchmark.run.run_suite`` (a declared suite; Ray optional)
``evaluate``   [`policies.jobs.rl.evaluate.evaluate`][]
``motion-stats`` ``safeshield_env.human.stats.motion_stats_report`` against shield presets
``list``       what is shipped: agents, shield presets, experiment and train configs, env ids
=============  ==========================================================================

One meaning per flag name in every subcommand: ``--seed N`` is one seed, ``--seeds`` a list
(``0,1,2`` or ``0-4``); ``--letter`` (alias ``--letters``) one letter, or a comma-separated list
where the job runs several; ``--shield [PRESET]`` turns the shield on (with a preset name under
``configs/shield`` or a YAML path) and ``--no-shield`` off; ``--robot`` picks the arm; ``--human``
the motion; ``--scenario NAME`` / ``--pool {train,test,all}`` (train, evaluate) draw the people
from a scenario's pool at every reset. Every flag's help shows its default.

Each job's library is imported only when its subcommand runs, so building the parser (and
``safeshield --help``) imports neither torch nor the HSMM stack. Bad input ends with one line
naming it (exit code 2).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from policies.jobs.rl import ALGO_NAMES, require_rl
from safeshield_env import __version__, jsonio
from safeshield_env.errors import SafeShieldError

LETTERS = ("S", "M", "C")
#: ``--policy`` choices of ``evaluate`` (checked against the library's list by the tests).
EVAL_POLICIES = ("hsmm-mpc", "zero", "random")
#: ``--robot`` choices (checked against the robot specs by the tests).
ROBOTS = ("panda", "iiwa")
#: ``train --env-id`` choices: the unshielded ids (``--shield`` trains on the shielded twin).
TRAIN_ENV_IDS = (
    "SafeShield/DrawLetter-v1",
    "SafeShield/Reach-v1",
    "SafeShield/DrawLetter-v0",
)


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's defaults formatter, without "(default: None)" / "(default: False)" noise: a
    flag whose default is "not given" says in its own help what happens then."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False) or action.default is argparse.SUPPRESS:
            return action.help
        return super()._get_help_string(action)


#: Help of ``--demos`` (every job that takes it).
DEMOS_HELP = (
    ".npz of demonstrations (2-D handwriting L_x [, L_dx] of shape (demos, T, 2), or 3-D "
    "L_x / L_xi arrays; safeshield_env.task.letters.load_demo_file); not given: generated S, M, C"
)
#: Help of ``--video``.
VIDEO_HELP = (
    "also write {} (H.264): robot, human, the shield's reachable and the planner's expected "
    "occupancy, floor, pedestal, letter and the shield's counter; slow: rendering costs "
    "10-20 times the episode itself"
)


def parse_list(text: str | None, flag: str) -> list[str]:
    """``"a, b,c"`` -> ``["a", "b", "c"]`` (empty for None)."""
    items = [t.strip() for t in (text or "").split(",") if t.strip()]
    if text is not None and not items:
        raise SafeShieldError(f"{flag}: expected a comma-separated list, got {text!r}")
    return items


def parse_seeds(text: str) -> list[int]:
    """``--seeds``: ``"0,1,2"``, ``"0-4"`` (inclusive) or a mix (``"0-2,7"``), in order,
    without repeats."""
    seeds: list[int] = []
    try:
        for item in parse_list(text, "--seeds"):
            lo, sep, hi = item.partition("-")
            rng = range(int(lo), int(hi) + 1) if sep else [int(item)]
            if sep and int(hi) < int(lo):
                raise ValueError
            seeds += [s for s in rng if s not in seeds]
    except ValueError:
        raise SafeShieldError(
            f"--seeds: integers, comma-separated or as a range (0,1,2 or 0-4), got {text!r}"
        ) from None
    if any(s < 0 for s in seeds):
        raise SafeShieldError(f"--seeds: seeds are >= 0, got {text!r}")
    return seeds


def _one_letter(args: argparse.Namespace) -> str | None:
    letters = parse_list(args.letter, "--letter")
    if len(letters) > 1:
        raise SafeShieldError(f"--letter: this job runs one letter, got {args.letter!r}")
    return letters[0] if letters else None


def _env_options(p: argparse.ArgumentParser, what: str = "", several: bool = False) -> None:
    """``--letter``, ``--demos``, ``--human`` and ``--robot``, the env options of every job
    that builds an env."""
    p.add_argument(
        "--letter",
        "--letters",
        dest="letter",
        metavar="L[,L...]" if several else "L",
        help=("comma-separated letters" if several else "letter")
        + f": {', '.join(LETTERS)}, or with --demos any in the file"
        + (what or "; not given: the env's (M)"),
    )
    p.add_argument("--demos", help=DEMOS_HELP)
    p.add_argument(
        "--human",
        metavar="SPEC",
        help="human motion: embedded:<name>, deepmimic:<clip>, a .csv/.bvh/.npz file, or 'none' "
        "(safeshield list shows the shipped ones); not given: "
        + ("the config's" if what else "the env's default co-worker"),
    )
    p.add_argument(
        "--robot",
        choices=ROBOTS,
        help="the arm; not given: " + ("the config's" if what else "panda"),
    )


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The env keyword arguments of ``--letter`` / ``--demos`` / ``--human`` / ``--robot``."""
    kw: dict[str, Any] = {}
    letter = _one_letter(args)
    if letter:
        kw["letter"] = letter
    if args.demos:
        kw["demos"] = args.demos
    if args.human:
        kw["human_motion"] = None if args.human == "none" else args.human
    if args.robot:
        kw["robot"] = args.robot
    return kw


#: ``--pool`` choices: the scenario's pool of people (env ``scenario_pool``).
POOLS = ("train", "test", "all")


def _scenario_flags(p: argparse.ArgumentParser, not_given: str) -> None:
    """``--scenario NAME`` and ``--pool {train,test,all}`` (env ``scenario=``,
    ``scenario_pool=``)."""
    p.add_argument(
        "--scenario",
        metavar="NAME",
        help="who shares the workspace: a scenario under configs/scenarios (safeshield list) or "
        f"a YAML path; every reset draws its people from --pool; not given: {not_given}",
    )
    p.add_argument(
        "--pool",
        choices=POOLS,
        help="the scenario's pool to draw people from (test: bodies held out of training: other "
        "arm, placement or clip, not other people); "
        f"not given: {not_given}",
    )


def _scenario_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The env keyword arguments of ``--scenario`` / ``--pool``."""
    kw: dict[str, Any] = {}
    if getattr(args, "scenario", None):
        kw["scenario"] = args.scenario
    if getattr(args, "pool", None):
        kw["scenario_pool"] = args.pool
    return kw


def _shield_flags(p: argparse.ArgumentParser, default_help: str, exclusive: bool = True) -> None:
    """``--shield [PRESET]`` (into ``args.shield``: True, or the preset) and ``--no-shield``."""
    sh = p.add_mutually_exclusive_group() if exclusive else p
    sh.add_argument(
        "--shield",
        nargs="?",
        const=True,
        default=None,
        metavar="PRESET",
        help="run inside the shield, with PRESET (a name under configs/shield, see safeshield "
        f"list, or a YAML path) if given; {default_help}",
    )
    sh.add_argument(
        "--no-shield",
        dest="no_shield" if not exclusive else "shield",
        action="store_const",
        const=False,
        default=None if exclusive else False,
        help="run without the shield",
    )


def _seed_flag(p: argparse.ArgumentParser, help_: str) -> None:
    p.add_argument("--seed", type=int, default=0, help=help_)


def _seeds_flag(p: argparse.ArgumentParser, help_: str, default: str | None) -> None:
    what, _, rest = help_.partition(";")  # the list's format right after what it lists
    text = f"{what} (0,1,2 or 0-4)" + (f";{rest}" if rest else "")
    p.add_argument("--seeds", default=default, metavar="LIST", help=text)


def _ray_flags(p) -> None:
    """``--ray`` / ``--ray-address ADDR`` (into ``args.ray_address``; None: sequential)."""
    ray = p.add_mutually_exclusive_group()
    ray.add_argument(
        "--ray",
        action="store_const",
        const="local",
        dest="ray_address",
        help="run the cells as tasks on a local Ray with this machine's CPUs (pip install "
        "'safeshield-hrc[ray]')",
    )
    ray.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="run the cells on a running Ray cluster: auto, HOST:PORT or ray://HOST:10001",
    )


def _parser(sub, name: str, **kw: Any) -> argparse.ArgumentParser:
    return sub.add_parser(name, formatter_class=HelpFormatter, **kw)


# --- demo -------------------------------------------------------------------------------------
def _add_demo(sub) -> None:
    d = _parser(sub, "demo", help="one episode with a scripted tracking controller")
    d.add_argument("--out", default="results/demo", help="output folder")
    _seed_flag(d, "reset seed of the episode")
    d.add_argument("--video", action="store_true", help=VIDEO_HELP.format("<out>/episode.mp4"))
    _env_options(d)
    _shield_flags(d, "not given: no shield")
    d.set_defaults(func=_demo)


#: Printed when ``--video`` is given: what it costs (measured: ``safeshield demo --letter M
#: --shield default`` took 59 s with ``--video`` and 9 s without, on a shared 2-core machine).
VIDEO_WARNING = (
    "safeshield: --video renders the scene every other control step on the CPU: expect each "
    "episode to take 10-20 times longer than without it"
)


def _demo(args: argparse.Namespace) -> int:
    from policies.jobs.experiments.demo import VIDEO_NAME, run_demo

    if args.video:
        print(VIDEO_WARNING, file=sys.stderr)

    summary = run_demo(
        args.out, seed=args.seed, video=args.video, shield=args.shield, **_env_kwargs(args)
    )
    print(jsonio.dumps(summary, indent=2))
    extra = f", {args.out}/{VIDEO_NAME}" if args.video else ""
    print(f"wrote {args.out}/frame.png, {args.out}/paths.png, {args.out}/summary.json{extra}")
    return 0


# --- reproduce --------------------------------------------------------------------------------
def _add_reproduce(sub) -> None:
    p = _parser(sub, "reproduce", help="the paper's experiment: Table II, Table III, Fig. 5")
    p.add_argument(
        "--config",
        default="default",
        help="experiment: a name under configs/experiments (safeshield list) or a YAML path",
    )
    p.add_argument("--out", default="results/default", help="output folder")
    _seeds_flag(
        p, "placements to run (0: as configured, others jittered); not given: the config's", None
    )
    _env_options(p, "; not given: the config's (with --demos every letter of the file)", True)
    p.add_argument(
        "--shield",
        metavar="PRESET",
        default=None,
        help="shield preset of C1-C3 (a name under configs/shield or a YAML path); not given: "
        "the config's",
    )
    p.add_argument(
        "--control",
        choices=("kinematic", "dynamic"),
        default=None,
        help="robot.control; not given: the config's (kinematic)",
    )
    p.add_argument("--resume", action="store_true", help="skip cells already in <out>/cells")
    p.add_argument(
        "--video", action="store_true", help=VIDEO_HELP.format("<out>/videos/<L>_<C>_s<seed>.mp4")
    )
    _ray_flags(p)
    p.set_defaults(func=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    from policies.jobs.experiments.reproduce import check_experiment, load_experiment, reproduce
    from safeshield_env.task.letters import file_letters

    over: dict[str, Any] = {"human_motion": args.human, "shield": args.shield}
    if args.letter:
        over["letters"] = parse_list(args.letter, "--letter")
    elif args.demos:
        over["letters"] = list(file_letters(args.demos))
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    if args.human == "none":
        raise SafeShieldError("--human none: C1-C3 need a human (C0 runs without one)")
    cfg = load_experiment(args.config, **over)
    env = dict(cfg.env)
    if args.demos:
        env["demos"] = args.demos
    robot = {k: v for k, v in (("name", args.robot), ("control", args.control)) if v}
    if robot:
        env_robot = env.get("robot") or {}
        if isinstance(env_robot, str):
            env_robot = {"name": env_robot}
        env["robot"] = {**env_robot, **robot}
    cfg = dataclasses.replace(cfg, env=env)
    if args.video:
        check_experiment(cfg)  # a bad letter or motion first, as one line
        print(VIDEO_WARNING, file=sys.stderr)
    res = reproduce(
        cfg,
        args.out,
        resume=args.resume,
        video=args.video,
        ray_address=args.ray_address,
        seeds=seeds,
    )
    print((Path(args.out) / "table2.md").read_text())
    print((Path(args.out) / "table3.md").read_text())
    print(f"cells run: {res['cells_run']}, resumed: {res['cells_skipped']}; wrote {args.out}/")
    return 0


# --- fit-hsmm ---------------------------------------------------------------------------------
def _add_fit_hsmm(sub) -> None:
    p = _parser(sub, "fit-hsmm", help="fit and cache the HSMM of one or more letters")
    p.add_argument(
        "--letter",
        "--letters",
        dest="letter",
        required=True,
        metavar="L[,L...]",
        help=f"comma-separated letters: {', '.join(LETTERS)}, or with --demos any in the file",
    )
    p.add_argument("--demos", default=None, help=DEMOS_HELP)
    p.add_argument(
        "--config",
        default=None,
        help="policy config (name under configs/policy or YAML path); not given: "
        "configs/policy/hsmm_<L>.yaml, else hsmm_default.yaml",
    )
    p.add_argument(
        "--cache-dir",
        default=None,
        help="model cache; not given: $SAFESHIELD_CACHE_DIR or ~/.cache/safeshield",
    )
    p.add_argument("--refit", action="store_true", help="fit again even if cached")
    p.set_defaults(func=_fit_hsmm)


def _fit_hsmm(args: argparse.Namespace) -> int:
    from policies.models import default_cache_dir, get_model, load_policy_config
    from safeshield_env.envs.config import make_config

    for letter in parse_list(args.letter, "--letter"):
        # the demonstrations of the default env with this letter: the model from_env will load
        demos = make_config(letter=letter, demos=args.demos).make_demos()
        cfg = load_policy_config(args.config or demos.letter)
        t0 = time.perf_counter()
        model = get_model(demos, cfg, cache_dir=args.cache_dir, refit=args.refit)
        print(
            f"HSMM {letter}: K={model.n_states}, d_max={model.d_max_}, "
            f"log-likelihood {model.log_likelihood_:.1f} over {len(demos)} demonstrations "
            f"({time.perf_counter() - t0:.1f} s, cache {args.cache_dir or default_cache_dir()})"
        )
    return 0


# --- train ------------------------------------------------------------------------------------
def _add_train(sub) -> None:
    t = _parser(
        sub,
        "train",
        help="train an SB3 agent (PPO, SAC, TD3) with or without the shield (needs the rl extra)",
        description="Train an SB3 agent (pip install 'safeshield-hrc[rl]') on the env of its "
        "config's env.env_id: SafeShield/DrawLetter-v1 in the shipped ppo, sac, td3 and ppolag "
        "configs (SafeShield/DrawLetterShielded-v1 with the shield), v0 only in the configs "
        "that reproduce a shipped v0 agent (ppo_M_shield, sac_M_shield); --env-id picks "
        "another. Ctrl-C or SIGTERM saves a checkpoint; --resume --out RUN continues it to the "
        "same total step count.",
    )
    t.add_argument("--algo", required=True, choices=ALGO_NAMES, help="the SB3 algorithm")
    t.add_argument(
        "--config",
        help="train config: a name under configs/train (safeshield list) or a YAML path; "
        "not given: the algorithm's own (configs/train/<algo>.yaml)",
    )
    _shield_flags(t, "not given: the config's shield.enabled and shield.config")
    t.add_argument("--timesteps", type=int, help="total env steps; not given: n_timesteps")
    t.add_argument("--seed", type=int, help="seed; not given: the config's train.seed")
    t.add_argument("--n-envs", type=int, help="parallel envs; not given: the config's n_envs")
    t.add_argument(
        "--env-id",
        choices=TRAIN_ENV_IDS,
        help="the env (its shielded twin with the shield); not given: the config's env.env_id",
    )
    _env_options(t, "; not given: the config's env section")
    _scenario_flags(t, "the config's env section")
    t.add_argument("--out", help="run folder; not given: runs/<algo>_<shield|noshield>_s<seed>")
    t.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its latest checkpoint"
    )
    t.add_argument("--no-progress-bar", action="store_true", help="no progress bar")
    t.add_argument(
        "--verbose", type=int, default=1, choices=[0, 1, 2], help="SB3 verbosity (1: tables)"
    )
    t.set_defaults(func=_train)


def _train_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The env overrides of ``safeshield train``: ``--env-id``, the env options, ``--scenario``
    and ``--pool``."""
    kw = {**_env_kwargs(args), **_scenario_kwargs(args)}
    if args.env_id:
        kw["env_id"] = args.env_id
    return kw


def _train(args: argparse.Namespace) -> int:
    require_rl("safeshield train")
    from policies.jobs.rl.train import train

    res = train(
        args.algo,
        args.config,
        shield=args.shield,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        out=args.out,
        resume=args.resume,
        env_overrides=_train_env_kwargs(args) or None,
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
    print(jsonio.dumps(summary, indent=2))
    return 0


# --- evaluate ---------------------------------------------------------------------------------
def _add_evaluate(sub) -> None:
    e = _parser(
        sub, "evaluate", help="evaluate a trained model or a named policy, with or without shield"
    )
    which = e.add_mutually_exclusive_group(required=True)
    which.add_argument(
        "--model",
        help="SB3 model .zip (VecNormalize statistics loaded from beside it; needs the rl "
        "extra), a safeshield train run folder (its final_model.zip, else best_model.zip), or "
        "a shipped agent pretrained:NAME (safeshield list)",
    )
    which.add_argument("--policy", choices=EVAL_POLICIES, help="a named policy")
    _shield_flags(e, "not given: as the model was trained; on for --policy")
    e.add_argument("--episodes", type=int, default=5, help="number of episodes")
    _seed_flag(e, "episode i resets with seed + i; also seeds the sampling of --stochastic")
    _env_options(e, "; not given: the model's run config, else the env's")
    _scenario_flags(e, "the model's run config, else none")
    e.add_argument("--stochastic", action="store_true", help="sample actions of an SB3 model")
    e.add_argument("--json", action="store_true", help="print the summary as JSON on the last line")
    e.add_argument("--out", help="also write per-episode figures and summary to this JSON file")
    e.set_defaults(func=_evaluate)


def _evaluate(args: argparse.Namespace) -> int:
    from policies.jobs.rl.evaluate import evaluate, format_table
    from safeshield_env.atomic import atomic_open

    ev = evaluate(
        model=args.model,
        policy=args.policy,
        shield=args.shield,
        episodes=args.episodes,
        seed=args.seed,
        env_kwargs={**_env_kwargs(args), **_scenario_kwargs(args)},
        deterministic=not args.stochastic,
    )
    print(format_table(ev))
    if args.out:
        with atomic_open(args.out) as f:
            jsonio.dump(ev.as_dict(), f, indent=2)
        print(f"wrote {args.out}")
    if args.json:
        print(jsonio.dumps(ev.summary, sort_keys=True))
    return 0


# --- motion-stats -----------------------------------------------------------------------------
def _add_motion_stats(sub) -> None:
    p = _parser(
        sub,
        "motion-stats",
        help="speed and acceleration of a human motion (as the env plays it) against the shield",
    )
    p.add_argument("spec", help="motion spec: embedded:<name>, deepmimic:<clip>, a .csv/.bvh/.npz")
    p.add_argument(
        "--shield",
        action="append",
        metavar="PRESET",
        help="shield preset (name under configs/shield or YAML path) to check the motion "
        "against; repeat for several; not given: default",
    )
    p.add_argument(
        "--env-config",
        default="default",
        help="env config (name under configs/env or YAML path) whose human_placement plays it",
    )
    p.add_argument("--raw", action="store_true", help="no placement: the motion as loaded")
    p.add_argument("--markdown", action="store_true", help="a markdown table")
    p.set_defaults(func=_motion_stats)


def _motion_stats(args: argparse.Namespace) -> int:
    from safeshield_env.envs.config import make_config
    from safeshield_env.human.loaders import load_motion
    from safeshield_env.human.motion import place
    from safeshield_env.human.stats import motion_stats_report
    from safeshield_env.shield.config import ShieldConfig
    from safeshield_env.shield.coverage import describe_coverage

    human = make_config(args.env_config, human_motion=args.spec).human  # the config's section
    presets = {name: ShieldConfig.load(name) for name in args.shield or ["default"]}
    motion = load_motion(args.spec, cleaning=human.filter)
    placement = None if args.raw else human.placement
    print(
        motion_stats_report(
            motion,
            placement=placement,
            bounds={name: cfg.bounds() for name, cfg in presets.items()},
            fmt="markdown" if args.markdown else "text",
        )
    )
    for name, cfg in presets.items():
        print("\n" + describe_coverage(cfg, place(motion, placement).names, name))
    return 0


# --- sweep ------------------------------------------------------------------------------------
def _add_sweep(sub) -> None:
    p = _parser(
        sub,
        "sweep",
        help="training runs over algorithms x configs x shield x seeds, each evaluated",
        description="Train and evaluate every combination (policies.jobs.rl.sweep; needs the rl "
        "extra); each finished cell is saved, --resume skips them and continues interrupted "
        "ones from their checkpoints; --ray / --ray-address run the cells as Ray tasks. "
        "--shield and --no-shield together run both settings.",
    )
    p.add_argument("--algos", default="ppo", help="comma-separated: ppo,sac,td3")
    p.add_argument(
        "--configs",
        default=None,
        help="comma-separated train configs (names under configs/train or paths); not given: "
        "each algorithm's own",
    )
    _shield_flags(p, "not given (and no --no-shield): without the shield only", exclusive=False)
    _seeds_flag(p, "training seeds", "0")
    p.add_argument("--timesteps", type=int, help="env steps per run; not given: n_timesteps")
    p.add_argument("--eval-episodes", type=int, default=10, help="evaluation episodes per cell")
    p.add_argument("--out", required=True, help="sweep folder")
    p.add_argument("--resume", action="store_true", help="skip finished cells, continue the rest")
    _ray_flags(p)
    p.set_defaults(func=_sweep)


def _sweep(args: argparse.Namespace) -> int:
    require_rl("safeshield sweep")
    from policies.jobs.rl.sweep import sweep, sweep_cells

    shields = ([False] if args.no_shield or args.shield is None else []) + (
        [True] if args.shield is not None else []
    )
    preset = args.shield if isinstance(args.shield, str) else None
    configs: list[str | None] = list(parse_list(args.configs, "--configs")) or [None]
    cells = sweep_cells(
        parse_list(args.algos, "--algos"), configs, shields, parse_seeds(args.seeds), preset
    )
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


# --- list -------------------------------------------------------------------------------------
def _add_list(sub) -> None:
    p = _parser(
        sub,
        "list",
        help="what is shipped: agents, shield presets, scenarios, configs, motions, env ids",
    )
    p.add_argument("--json", action="store_true", help="one JSON object instead of text")
    p.set_defaults(func=_list)


def shipped() -> dict[str, list[str]]:
    """Everything ``safeshield list`` shows, by section (names as the flags take them)."""
    import gymnasium as gym

    from policies.pretrained import PRETRAINED_PREFIX, shipped_agents
    from safeshield_env.config import config_names
    from safeshield_env.human.loaders import DEEPMIMIC_CLIPS, EMBEDDED_MOTIONS

    return {
        "env ids": sorted(k for k in gym.registry if k.startswith("SafeShield/")),
        "shield presets (--shield PRESET)": config_names("shield"),
        "scenarios (env scenario=, scenario_pool= train / test / all)": config_names("scenarios"),
        "experiments (reproduce --config)": config_names("experiments"),
        "benchmark suites (benchmark --suite)": config_names("benchmark"),
        "train configs (train --config)": config_names("train"),
        "policy configs (fit-hsmm --config)": config_names("policy"),
        "env configs (motion-stats --env-config)": config_names("env"),
        "shipped agents (evaluate --model)": [PRETRAINED_PREFIX + n for n in shipped_agents()],
        "human motions (--human)": [f"embedded:{n}" for n in sorted(EMBEDDED_MOTIONS)]
        + [f"deepmimic:{c}" for c in DEEPMIMIC_CLIPS],
        "robots (--robot)": list(ROBOTS),
    }


def _list(args: argparse.Namespace) -> int:
    found = shipped()
    if args.json:
        print(jsonio.dumps(found, indent=2))
        return 0
    for section, names in found.items():
        print(f"{section}:")
        for name in names:
            print(f"  {name}")
    return 0


# --- benchmark --------------------------------------------------------------------------------
def _add_benchmark(sub) -> None:
    p = _parser(
        sub,
        "benchmark",
        help="train and evaluate a declared suite (configs/benchmark) into tables and plots",
        description="Train and evaluate a benchmark suite (policies.jobs.benchmark): every "
        "baseline x task x shield setting x seed, evaluated on the suite's pools; writes "
        "benchmark.csv, benchmark.json, benchmark.md and plots/ in --out. Finished cells are "
        "kept: running again skips them and continues an interrupted learner from its checkpoint.",
    )
    p.add_argument("--suite", required=True, help="name under configs/benchmark or a YAML path")
    p.add_argument("--out", default=None, help="output folder; not given: benchmark/<suite>")
    p.add_argument("--page", default=None, help="also write the results page here (markdown)")
    p.add_argument("--report-only", action="store_true", help="only rebuild the report")
    _seeds_flag(p, "training seeds; not given: the suite's (fewer make a pilot)", None)
    p.add_argument("--timesteps", type=int, help="override the suite's budget (a pilot)")
    p.add_argument("--episodes", type=int, help="override the evaluation episodes (a pilot)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--ship",
        nargs="?",
        const="",
        default=None,
        metavar="DIR",
        help="then copy each task's chosen learner (picked on the train pool) as "
        "pretrained:<baseline>_<task>_v1 into DIR (default: the package's shipped agents)",
    )
    _ray_flags(p)
    p.set_defaults(func=_benchmark)


def _benchmark(args: argparse.Namespace) -> int:
    from policies.jobs.benchmark.report import write_report
    from policies.jobs.benchmark.run import run_suite
    from policies.jobs.benchmark.suite import load_suite

    suite = load_suite(args.suite)
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    changes = {"seeds": seeds, "timesteps": args.timesteps, "eval_episodes": args.episodes}
    suite = suite.pilot(**{k: v for k, v in changes.items() if v is not None})
    out = Path(args.out) if args.out else Path("benchmark") / suite.name
    if args.report_only:
        write_report(suite, out, args.page)
    else:
        run_suite(suite, out, args.ray_address, args.page, progress=not args.no_progress)
    print((out / "benchmark.md").read_text())
    print(f"wrote {out}/benchmark.csv, benchmark.json, benchmark.md, plots/")
    if args.ship is not None:
        from policies.jobs.benchmark.ship import ship

        for f in ship(suite, out, *([args.ship] if args.ship else [])):
            print(f"shipped {f}")
    return 0


#: Subcommand builders, in help order.
COMMANDS: tuple[Callable[[Any], None], ...] = (
    _add_demo,
    _add_reproduce,
    _add_fit_hsmm,
    _add_train,
    _add_sweep,
    _add_benchmark,
    _add_evaluate,
    _add_motion_stats,
    _add_list,
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    ap = argparse.ArgumentParser(
        prog="safeshield",
        description="safeshield: formally safe robot motion beside people",
        formatter_class=HelpFormatter,
    )
    ap.add_argument("--version", action="version", version=f"safeshield {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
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
    except BrokenPipeError:  # the reader left (``safeshield list | head``): nothing to report
        # Python's recipe: stdout to devnull, so its flush at exit does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
