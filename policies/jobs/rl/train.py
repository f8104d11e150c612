"""``safeshield train``'s engine: :func:`train` an SB3 agent with or without the shield, resuming
from a checkpoint on request (see :mod:`policies.rl` for how the shield meets learning and what
a run folder holds)."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import (
    CSVOutputFormat,
    HumanOutputFormat,
    KVWriter,
    Logger,
    TensorBoardOutputFormat,
)
from stable_baselines3.common.vec_env import VecEnv

from policies.rl.buffers import ExecutedActionReplayBuffer
from policies.rl.callbacks import Checkpointer, PeriodicEval, ShieldStatsCallback, TrainingStats
from policies.rl.checkpoints import (
    Checkpoint,
    companion,
    list_checkpoints,
    save_model_with_stats,
)
from policies.rl.config import TrainConfig, load_train_config, parse_train_config
from policies.rl.envs import make_vec_env
from policies.rl.hyperparams import ALGOS, OFF_POLICY
from safeshield_env import jsonio
from safeshield_env.atomic import atomic_open
from safeshield_env.config import load_yaml
from safeshield_env.errors import ConfigError, SafeShieldError


def build_model(cfg: TrainConfig, venv: VecEnv, verbose: int = 0) -> BaseAlgorithm:
    """A new SB3 model of ``cfg`` on ``venv`` (CPU, seeded with ``cfg.train.seed``)."""
    kwargs = cfg.algo_kwargs(venv.num_envs)
    if cfg.algo in OFF_POLICY and cfg.shield.enabled and cfg.shield.store_executed_action:
        kwargs["replay_buffer_class"] = ExecutedActionReplayBuffer
    try:
        return ALGOS[cfg.algo](
            env=venv, seed=cfg.train.seed, device="cpu", verbose=verbose, **kwargs
        )
    except (TypeError, ValueError, AssertionError, KeyError) as exc:
        raise ConfigError(
            f"{cfg.source}: cannot build {cfg.algo.upper()} from its hyperparameters: {exc}"
        ) from None


class _StopOnTerminate(BaseCallback):
    """Ends ``learn`` at the next step after SIGTERM, so that a run stopped by ``kill``, a batch
    scheduler or a supervisor saves its checkpoint as Ctrl-C does (processes started in the
    background from a shell ignore SIGINT, so SIGTERM is how they are stopped). The handler
    only sets a flag: raising inside it could land in the middle of writing a checkpoint. A
    second SIGTERM raises KeyboardInterrupt at once."""

    def __init__(self) -> None:
        super().__init__()
        self.signalled = False

    def _on_step(self) -> bool:
        return not self.signalled

    @contextlib.contextmanager
    def installed(self):
        """Handle SIGTERM while the block runs (main thread only: elsewhere, no handler)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum, frame):
            if self.signalled:
                raise KeyboardInterrupt(f"signal {signum}")
            self.signalled = True

        previous = signal.signal(signal.SIGTERM, handler)
        try:
            yield
        finally:
            signal.signal(signal.SIGTERM, previous)


def _logger(run_dir: Path, start: int, verbose: int) -> Logger:
    # One CSV per training segment: SB3's CSV writer truncates its file, and a resumed run
    # must not lose the earlier segment's log. TensorBoard merges event files of one folder.
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    formats: list[KVWriter] = [CSVOutputFormat(str(logs / f"progress_{start:09d}.csv"))]
    if verbose:
        formats.insert(0, HumanOutputFormat(sys.stdout))
    formats.append(TensorBoardOutputFormat(str(run_dir / "tb")))
    return Logger(str(logs), formats)


@dataclass
class TrainResult:
    """What :func:`train` did.

    Attributes
    ----------
    run_dir : Path
    model_path : Path
        ``final_model.zip`` (Ctrl-C or SIGTERM raises KeyboardInterrupt after its checkpoint
        instead).
    num_timesteps : int
        Env steps done in total (all segments).
    training : dict
        :meth:`TrainingStats.summary`.
    last_eval : dict or None
        The last periodic evaluation's summary.
    """

    run_dir: Path
    model_path: Path
    num_timesteps: int
    training: dict[str, Any]
    last_eval: dict[str, Any] | None


def default_run_dir(algo: str, shield: bool, seed: int) -> Path:
    """``runs/<algo>_<shield|noshield>_s<seed>``."""
    return Path("runs") / f"{algo}_{'shield' if shield else 'noshield'}_s{seed}"


def _resume_config(run_dir: Path, algo: str, given: Mapping[str, Any]) -> TrainConfig:
    f = run_dir / "config.yaml"
    if not f.is_file():
        raise SafeShieldError(f"--resume: {f} not found (is {run_dir} a safeshield train run?)")
    data = load_yaml(f)
    cfg = parse_train_config(algo, data, str(f), timesteps=given.get("timesteps"))
    saved = {"shield": cfg.shield.enabled, "seed": cfg.train.seed, "n_envs": cfg.n_envs}
    preset = given.get("shield")
    if isinstance(preset, str):  # --shield PRESET: on, with that preset
        if cfg.shield.enabled and cfg.shield.config != preset:
            raise SafeShieldError(
                f"--resume: the run's shield preset is {cfg.shield.config!r}; it cannot change "
                f"to {preset!r} (start a new --out instead)"
            )
        given = {**given, "shield": True}
    for k, v in saved.items():
        if given.get(k) is not None and given[k] != v:
            raise SafeShieldError(
                f"--resume: the run has {k}={v!r}; it cannot change to "
                f"{given[k]!r} (start a new --out instead)"
            )
    for k, v in (given.get("env_overrides") or {}).items():
        if cfg.env.get(k) != v:
            raise SafeShieldError(
                f"--resume: the run's env has {k}={cfg.env.get(k)!r}; it cannot change to {v!r}"
            )
    return cfg


def train(
    algo: str,
    config: str | Path | None = None,
    *,
    shield: bool | str | None = None,
    timesteps: int | None = None,
    seed: int | None = None,
    n_envs: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    env_overrides: Mapping[str, Any] | None = None,
    progress_bar: bool = False,
    verbose: int = 0,
    callbacks: Sequence[BaseCallback] = (),
) -> TrainResult:
    """Train an SB3 agent; see the module docstring for the run folder it writes.

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
    config : str or path, optional
        Train config (default ``configs/train/<algo>.yaml``); ignored with ``resume`` (the run's
        ``config.yaml`` is used).
    shield, timesteps, seed, n_envs, env_overrides
        Override the config (``--shield [PRESET]/--no-shield``, ``--timesteps``, ...; a
        ``shield`` string turns the shield on with that preset). On resume only
        ``timesteps`` may differ from the run (to extend it); others must match.
    out : path, optional
        Run folder (default :func:`default_run_dir`). A new run refuses a folder that holds one.
    resume : bool
        Continue from the latest checkpoint in ``out``: model, replay buffer and VecNormalize
        statistics, with ``reset_num_timesteps=False``, up to the same total step count.
    progress_bar : bool
        SB3's progress bar (tqdm + rich).
    verbose : int
        SB3 verbosity (1: training tables on stdout).
    callbacks : sequence of BaseCallback
        Extra callbacks.

    Returns
    -------
    TrainResult

    Raises
    ------
    KeyboardInterrupt
        On Ctrl-C or SIGTERM, after saving a checkpoint (continue with ``resume=True``).
    """
    algo = str(algo).lower()
    given = {
        "shield": shield,
        "timesteps": timesteps,
        "seed": seed,
        "n_envs": n_envs,
        "env_overrides": env_overrides,
    }
    if resume:
        if out is None:
            raise SafeShieldError("--resume needs --out RUN_DIR (the run to continue)")
        run_dir = Path(out)
        cfg = _resume_config(run_dir, algo, given)
        ckpts = list_checkpoints(run_dir / "checkpoints")
        if not ckpts:
            raise SafeShieldError(f"--resume: no checkpoint in {run_dir / 'checkpoints'}")
        ckpt: Checkpoint | None = ckpts[-1]
    else:
        cfg = load_train_config(
            algo,
            config,
            shield=shield,
            timesteps=timesteps,
            seed=seed,
            n_envs=n_envs,
            env_overrides=env_overrides,
        )
        run_dir = (
            Path(out)
            if out is not None
            else default_run_dir(algo, cfg.shield.enabled, cfg.train.seed)
        )
        if (run_dir / "config.yaml").exists():
            raise SafeShieldError(
                f"--out: {run_dir} already holds a run; continue it with "
                "--resume or choose another --out"
            )
        ckpt = None
    run_dir.mkdir(parents=True, exist_ok=True)
    with atomic_open(run_dir / "config.yaml") as f:
        f.write(f"# effective config of this run (safeshield train, from {cfg.source})\n")
        yaml.safe_dump(cfg.to_dict(), f, sort_keys=False)

    torch.set_num_threads(cfg.train.num_threads)
    off = cfg.algo in OFF_POLICY
    if ckpt is not None:
        for need, kind in (
            (cfg.normalize_kwargs is not None, "vecnormalize.pkl"),
            (off, "replay_buffer.pkl"),
        ):
            if need and not companion(ckpt.model, kind).is_file():
                raise SafeShieldError(f"--resume: {companion(ckpt.model, kind)} is missing")
        stats = TrainingStats.from_json(json.loads(companion(ckpt.model, "stats.json").read_text()))
    else:
        stats = TrainingStats()
    history: list[dict[str, Any]] = []
    if ckpt is not None and (run_dir / "evaluations.json").is_file():
        history = [
            h
            for h in json.loads((run_dir / "evaluations.json").read_text())
            if h["timesteps"] <= ckpt.steps
        ]

    venv = make_vec_env(
        cfg,
        run_dir / "monitor",
        companion(ckpt.model, "vecnormalize.pkl")
        if ckpt and cfg.normalize_kwargs is not None
        else None,
        append_monitor=ckpt is not None,
    )
    evaluator: PeriodicEval | None = None
    model: BaseAlgorithm | None = None
    t0, wall0 = time.perf_counter(), stats.wall_time_s
    try:
        if ckpt is None:
            model = build_model(cfg, venv, verbose)
        else:
            model = ALGOS[cfg.algo].load(
                str(ckpt.model), env=venv, device="cpu", print_system_info=False
            )
            model.verbose = verbose
            if off:
                model.load_replay_buffer(companion(ckpt.model, "replay_buffer.pkl"))
            # A fresh, reproducible stream for the continued segment.
            model.set_random_seed(cfg.train.seed + model.num_timesteps)
        start = model.num_timesteps
        model.set_logger(_logger(run_dir, start, verbose))
        saver = Checkpointer(
            run_dir / "checkpoints",
            cfg.train.checkpoint_freq,
            cfg.train.keep_checkpoints,
            stats,
            off,
            lambda: wall0 + time.perf_counter() - t0,
        )
        stop = _StopOnTerminate()
        cbs: list[BaseCallback] = [ShieldStatsCallback(stats), saver, stop]
        if cfg.train.eval_freq:
            evaluator = PeriodicEval(cfg, run_dir, history)
            cbs.append(evaluator)
        cbs.extend(callbacks)
        remaining = cfg.n_timesteps - start
        try:
            if remaining > 0:
                with stop.installed():
                    model.learn(
                        remaining,
                        callback=CallbackList(cbs),
                        log_interval=cfg.train.log_interval,
                        reset_num_timesteps=False,
                        progress_bar=progress_bar,
                    )
            if stop.signalled:
                raise KeyboardInterrupt("SIGTERM")
        except KeyboardInterrupt:
            path = saver.save(model)
            print(
                f"safeshield train: interrupted at {model.num_timesteps} steps; saved {path}; "
                f"continue with --resume --out {run_dir}",
                file=sys.stderr,
            )
            raise
        saver.save(model)
        final = run_dir / "final_model.zip"
        save_model_with_stats(model, final)
        summary = {
            "algo": cfg.algo,
            "shield": cfg.shield.enabled,
            "seed": cfg.train.seed,
            "n_envs": cfg.n_envs,
            "timesteps": int(model.num_timesteps),
            "training": stats.summary(),
            "last_eval": history[-1] if history else None,
        }
        summary["steps_per_s"] = model.num_timesteps / max(stats.wall_time_s, 1e-9)
        with atomic_open(run_dir / "train_summary.json") as f:
            jsonio.dump(summary, f, indent=2)
        return TrainResult(
            run_dir,
            final,
            int(model.num_timesteps),
            stats.summary(),
            history[-1] if history else None,
        )
    finally:
        if evaluator is not None:
            evaluator.close()
        if model is not None and getattr(model, "_logger", None) is not None:
            model.logger.close()
        # After Ctrl-C the subprocess workers may be gone already: closing must not mask it.
        with contextlib.suppress(EOFError, BrokenPipeError, ConnectionError, OSError):
            venv.close()
