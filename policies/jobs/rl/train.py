"""``safeshield train``'s engine: ``train`` an SB3 agent with or without the shield, resuming
from a checkpoint on request (see ``policies.jobs.rl`` for how the shield meets learning and what
a run folder holds)."""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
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
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from policies.jobs.rl.callbacks import (
    Checkpointer,
    PeriodicEval,
    ShieldStatsCallback,
    TrainingStats,
)
from policies.jobs.rl.checkpoints import (
    FINAL_MODEL,
    Checkpoint,
    companion,
    list_checkpoints,
    load_model,
    save_model_with_stats,
)
from policies.jobs.rl.config import TrainConfig, load_train_config, parse_train_config
from policies.jobs.rl.hyperparams import ALGOS, OFF_POLICY
from policies.learners.buffers import ExecutedActionReplayBuffer
from policies.learners.envs import training_env_fn
from safeshield_env import jsonio
from safeshield_env.atomic import atomic_open
from safeshield_env.config import load_yaml
from safeshield_env.errors import ConfigError, SafeShieldError


def make_vec_env(
    cfg: TrainConfig,
    monitor_dir: str | Path | None = None,
    vecnormalize_path: str | Path | None = None,
    append_monitor: bool = False,
) -> VecEnv:
    """The training VecEnv of ``cfg``: SubprocVecEnv (DummyVecEnv for one env or
    ``train.vec_env: dummy``) of ``policies.learners.envs.training_env_fn`` envs, and
    VecNormalize if configured, with its statistics loaded from ``vecnormalize_path`` when given
    (resume)."""
    n = cfg.n_envs
    shield = cfg.shield.shield_arg()
    fns = [training_env_fn(cfg.env, shield, i, monitor_dir, append_monitor) for i in range(n)]
    kind = cfg.train.vec_env
    if kind == "subproc" or (kind == "auto" and n > 1):
        venv: VecEnv = SubprocVecEnv(fns)
    else:
        venv = DummyVecEnv(fns)
    norm = cfg.normalize_kwargs
    if norm is None:
        if vecnormalize_path is not None:
            raise SafeShieldError(
                f"{vecnormalize_path}: VecNormalize stats given for a run without normalize"
            )
        return venv
    if vecnormalize_path is not None:
        venv = VecNormalize.load(str(vecnormalize_path), venv)
        venv.training = True
        return venv
    return VecNormalize(venv, **norm)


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
    """What ``train`` did.

    Attributes
    ----------
    run_dir : Path
    model_path : Path
        ``final_model.zip`` (Ctrl-C or SIGTERM raises KeyboardInterrupt after its checkpoint
        instead).
    num_timesteps : int
        Env steps done in total (all segments).
    training : dict
        ``TrainingStats.summary``.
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


@dataclass
class _Run:
    """A run about to train: its folder, effective config, the checkpoint it resumes from (None
    for a new run), and what it had done before (training figures, periodic evaluations)."""

    run_dir: Path
    cfg: TrainConfig
    ckpt: Checkpoint | None
    stats: TrainingStats = field(default_factory=TrainingStats)
    history: list[dict[str, Any]] = field(default_factory=list)

    @property
    def off_policy(self) -> bool:
        return self.cfg.algo in OFF_POLICY


def _resumed_run(algo: str, out: str | Path | None, given: Mapping[str, Any]) -> _Run:
    """The run of ``out`` to continue from its latest checkpoint (``--resume``)."""
    if out is None:
        raise SafeShieldError("--resume needs --out RUN_DIR (the run to continue)")
    run_dir = Path(out)
    cfg = _resume_config(run_dir, algo, given)
    ckpts = list_checkpoints(run_dir / "checkpoints")
    if not ckpts:
        raise SafeShieldError(f"--resume: no checkpoint in {run_dir / 'checkpoints'}")
    return _Run(run_dir, cfg, ckpts[-1])


def _new_run(
    algo: str, config: str | Path | None, out: str | Path | None, given: Mapping[str, Any]
) -> _Run:
    """A new run of ``config`` with the overrides ``given``, in a folder that holds none yet."""
    cfg = load_train_config(algo, config, **given)
    run_dir = (
        Path(out) if out is not None else default_run_dir(algo, cfg.shield.enabled, cfg.train.seed)
    )
    if (run_dir / "config.yaml").exists():
        raise SafeShieldError(
            f"--out: {run_dir} already holds a run; continue it with "
            "--resume or choose another --out"
        )
    return _Run(run_dir, cfg, None)


def _write_config(run: _Run) -> None:
    """``config.yaml``: the effective config (``--resume`` reads it)."""
    run.run_dir.mkdir(parents=True, exist_ok=True)
    with atomic_open(run.run_dir / "config.yaml") as f:
        f.write(f"# effective config of this run (safeshield train, from {run.cfg.source})\n")
        yaml.safe_dump(run.cfg.to_dict(), f, sort_keys=False)


def _restore_progress(run: _Run) -> None:
    """On resume: check the checkpoint's companion files, and load its training figures and
    the periodic evaluations up to it into ``run``."""
    ckpt = run.ckpt
    if ckpt is None:
        return
    for need, kind in (
        (run.cfg.normalize_kwargs is not None, "vecnormalize.pkl"),
        (run.off_policy, "replay_buffer.pkl"),
    ):
        if need and not companion(ckpt.model, kind).is_file():
            raise SafeShieldError(f"--resume: {companion(ckpt.model, kind)} is missing")
    run.stats = TrainingStats.from_json(json.loads(companion(ckpt.model, "stats.json").read_text()))
    evaluations = run.run_dir / "evaluations.json"
    if evaluations.is_file():
        run.history = [
            h for h in json.loads(evaluations.read_text()) if h["timesteps"] <= ckpt.steps
        ]


def _build_envs(run: _Run) -> VecEnv:
    """The training VecEnv, with the checkpoint's VecNormalize statistics on resume."""
    ckpt, cfg = run.ckpt, run.cfg
    return make_vec_env(
        cfg,
        run.run_dir / "monitor",
        companion(ckpt.model, "vecnormalize.pkl")
        if ckpt and cfg.normalize_kwargs is not None
        else None,
        append_monitor=ckpt is not None,
    )


def _build_or_resume_model(run: _Run, venv: VecEnv, verbose: int) -> BaseAlgorithm:
    """A new model, or the checkpoint's (with its replay buffer) reseeded for the next segment;
    its logger writes this segment's CSV and TensorBoard events."""
    cfg, ckpt = run.cfg, run.ckpt
    if ckpt is None:
        model = build_model(cfg, venv, verbose)
    else:
        model = load_model(cfg.algo, ckpt.model, env=venv, device="cpu", print_system_info=False)
        model.verbose = verbose
        if run.off_policy:
            model.load_replay_buffer(companion(ckpt.model, "replay_buffer.pkl"))
        # A fresh, reproducible stream for the continued segment.
        model.set_random_seed(cfg.train.seed + model.num_timesteps)
    model.set_logger(_logger(run.run_dir, model.num_timesteps, verbose))
    return model


@dataclass
class _Callbacks:
    """The callbacks of one training segment."""

    saver: Checkpointer
    stop: _StopOnTerminate
    evaluator: PeriodicEval | None
    all: list[BaseCallback]


def _callbacks(
    run: _Run, wall_time: Callable[[], float], extra: Sequence[BaseCallback]
) -> _Callbacks:
    """Shield figures, checkpoints, SIGTERM, periodic evaluation (if configured), ``extra``."""
    cfg = run.cfg
    saver = Checkpointer(
        run.run_dir / "checkpoints",
        cfg.train.checkpoint_freq,
        cfg.train.keep_checkpoints,
        run.stats,
        run.off_policy,
        wall_time,
    )
    stop = _StopOnTerminate()
    cbs: list[BaseCallback] = [ShieldStatsCallback(run.stats), saver, stop]
    evaluator = PeriodicEval(cfg, run.run_dir, run.history) if cfg.train.eval_freq else None
    if evaluator is not None:
        cbs.append(evaluator)
    cbs.extend(extra)
    return _Callbacks(saver, stop, evaluator, cbs)


def _learn(run: _Run, model: BaseAlgorithm, cbs: _Callbacks, progress_bar: bool) -> None:
    """Train up to the config's total step count; on Ctrl-C or SIGTERM save a checkpoint and
    raise KeyboardInterrupt."""
    remaining = run.cfg.n_timesteps - model.num_timesteps
    try:
        if remaining > 0:
            with cbs.stop.installed():
                model.learn(
                    remaining,
                    callback=CallbackList(cbs.all),
                    log_interval=run.cfg.train.log_interval,
                    reset_num_timesteps=False,
                    progress_bar=progress_bar,
                )
        if cbs.stop.signalled:
            raise KeyboardInterrupt("SIGTERM")
    except KeyboardInterrupt:
        path = cbs.saver.save(model)
        print(
            f"safeshield train: interrupted at {model.num_timesteps} steps; saved {path}; "
            f"continue with --resume --out {run.run_dir}",
            file=sys.stderr,
        )
        raise


def _save_final(run: _Run, model: BaseAlgorithm, saver: Checkpointer) -> TrainResult:
    """The last checkpoint, ``final_model.zip`` and ``train_summary.json``."""
    cfg, stats, history = run.cfg, run.stats, run.history
    saver.save(model)
    final = run.run_dir / FINAL_MODEL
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
    with atomic_open(run.run_dir / "train_summary.json") as f:
        jsonio.dump(summary, f, indent=2)
    last = history[-1] if history else None
    return TrainResult(run.run_dir, final, int(model.num_timesteps), stats.summary(), last)


def _close(evaluator: PeriodicEval | None, model: BaseAlgorithm | None, venv: VecEnv) -> None:
    """Close the evaluator's envs, the model's logger and the VecEnv."""
    if evaluator is not None:
        evaluator.close()
    if model is not None and getattr(model, "_logger", None) is not None:
        model.logger.close()
    # After Ctrl-C the subprocess workers may be gone already: closing must not mask it.
    with contextlib.suppress(EOFError, BrokenPipeError, ConnectionError, OSError):
        venv.close()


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
        Run folder (default ``default_run_dir``). A new run refuses a folder that holds one.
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
    run = _resumed_run(algo, out, given) if resume else _new_run(algo, config, out, given)
    _write_config(run)
    torch.set_num_threads(run.cfg.train.num_threads)
    _restore_progress(run)
    venv = _build_envs(run)
    evaluator: PeriodicEval | None = None
    model: BaseAlgorithm | None = None
    t0, wall0 = time.perf_counter(), run.stats.wall_time_s
    try:
        model = _build_or_resume_model(run, venv, verbose)
        cbs = _callbacks(run, lambda: wall0 + time.perf_counter() - t0, callbacks)
        evaluator = cbs.evaluator
        _learn(run, model, cbs, progress_bar)
        return _save_final(run, model, cbs.saver)
    finally:
        _close(evaluator, model, venv)
