"""Benchmark suites: ``configs/benchmark/<name>.yaml`` validated into a ``Suite``, and its
cells (task x baseline x shield setting x seed).

A suite file holds::

    description: text
    shield: default                  # shield preset of every shielded cell (configs/shield)
    seeds: [0, 1, 2, 3, 4]           # training seeds; also the index of each run's test episodes
    budget: {timesteps: 100000}      # env steps of every learner (the same for all; optional
                                     # in a suite without learners)
    checkpoint_every: 25000          # learners checkpoint this often (resume)
    train: {scenario: reaching, pool: train}
    eval:
      episodes: 10                   # per run and evaluation setting
      seed: 50000                    # run with seed index r resets episode i with seed + 1000 r + i
      settings: [{scenario: reaching, pool: test}, {scenario: reaching, pool: train},
                 {scenario: beside, pool: test}]
    tasks:                           # name: env id and gym.make keyword arguments
      M: {env_id: SafeShield/DrawLetter-v1, env: {letter: M}}
    baselines:                       # name: kind and options; shield: the settings to run
      zero: {kind: zero}
      pd: {kind: pd, shield: [true, false]}
      hsmm_c1: {kind: hsmm_mpc, replanning: none}
      ppo: {kind: sb3, algo: ppo, config: ppo, hyperparams: {n_envs: 1}}

Kinds: ``zero``; ``pd`` ([`TrackingController`][policies.scripted.TrackingController] on the
observation's reference: the letter's demonstration mean, or Reach's goal at rest); ``timed``
([`TimedTracker`][policies.timing.TimedTracker]: the PD tracker on its own clock along the letter,
at the fastest rate the shield verifies; ``detours``: offsets (m) away from the nearest person it
may also try); ``hsmm_mpc`` (``replanning`` ``none`` is the paper's C1,
``shield`` C3); ``oracle`` (the ceiling, [`policies.oracle`][]: not a policy, the fastest schedule
along the letter that knows the people's true future, keeping ``margin`` (m, default 0) while
moving at up to ``speed_cap`` (``robot``, default, or ``reference``); its cells are computed, not
run, and always count as unshielded); the last three only on DrawLetter tasks, which have
demonstrations; ``sb3`` (``algo`` one of ppo, sac, td3, ppolag, trained from the train config
``config`` with ``hyperparams`` and ``train`` overrides, for ``budget.timesteps`` steps, the final
model evaluated). A baseline's ``shield`` (default ``[true]``) is used in training and evaluation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from policies.jobs.rl import ALGO_NAMES
from safeshield_env.config import config_path, load_yaml
from safeshield_env.errors import ConfigError

#: Baseline kinds.
KINDS: tuple[str, ...] = ("zero", "pd", "timed", "hsmm_mpc", "sb3", "oracle")
#: Kinds that need a task with demonstrations (DrawLetter: a letter's reference path).
PATH_KINDS: tuple[str, ...] = ("timed", "hsmm_mpc", "oracle")
_TOP = (
    "description",
    "shield",
    "seeds",
    "budget",
    "checkpoint_every",
    "train",
    "eval",
    "tasks",
    "baselines",
)
#: Episode seeds of run r are ``eval.seed + SEED_STRIDE * r + i``.
SEED_STRIDE = 1000


@dataclass(frozen=True)
class Task:
    """A task of the suite: a registered id and its ``gym.make`` keyword arguments."""

    name: str
    env_id: str
    env: dict[str, Any] = field(default_factory=dict)

    @property
    def has_demonstrations(self) -> bool:
        """DrawLetter tasks have the letter's demonstrations (HSMM-MPC needs them)."""
        return "DrawLetter" in self.env_id


@dataclass(frozen=True)
class Baseline:
    """A baseline: its kind, the shield settings it runs in and its options."""

    name: str
    kind: str
    shields: tuple[bool, ...] = (True,)
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def learns(self) -> bool:
        return self.kind == "sb3"


@dataclass(frozen=True)
class Cell:
    """One run: a baseline in one task and shield setting with one seed."""

    task: str
    baseline: str
    shield: bool
    seed: int

    @property
    def name(self) -> str:
        return (
            f"{self.task}__{self.baseline}__{'shield' if self.shield else 'noshield'}__s{self.seed}"
        )


@dataclass(frozen=True)
class Suite:
    """A validated suite (see the module docstring)."""

    name: str
    source: str
    description: str
    shield: str
    seeds: tuple[int, ...]
    timesteps: int
    checkpoint_every: int
    train_scenario: str | None
    train_pool: str
    eval_episodes: int
    eval_seed: int
    eval_settings: tuple[tuple[str, str], ...]
    tasks: dict[str, Task]
    baselines: dict[str, Baseline]

    def cells(self) -> list[Cell]:
        """Every cell, seeds varying fastest; HSMM-MPC, the timed tracker and the oracle only on
        tasks with demonstrations (a letter's path)."""
        return [
            Cell(t, b.name, sh, s)
            for t, task in self.tasks.items()
            for b in self.baselines.values()
            if b.kind not in PATH_KINDS or task.has_demonstrations
            for sh in b.shields
            for s in self.seeds
        ]

    def pilot(self, **changes: Any) -> Suite:
        """The suite with ``seeds``, ``timesteps`` or ``eval_episodes`` changed, its
        description saying so (a pilot's report must not read as the suite's); unchanged
        without arguments."""
        if not changes:
            return self
        seeds, ts = changes.get("seeds", self.seeds), changes.get("timesteps", self.timesteps)
        _need(len(set(seeds)) == len(seeds) > 0, self.source, "--seeds", f"distinct, got {seeds}")
        _need(ts > 0, self.source, "--timesteps", f"must be > 0, got {ts}")
        ep = changes.get("eval_episodes", self.eval_episodes)
        _need(1 <= ep <= SEED_STRIDE, self.source, "--episodes", f"1..{SEED_STRIDE}, got {ep}")
        said = ", ".join(f"{k} {v}" for k, v in changes.items())
        if "seeds" in changes:
            changes["seeds"] = tuple(changes["seeds"])
        if "timesteps" in changes:
            changes.setdefault("checkpoint_every", max(changes["timesteps"] // 4, 1))
        return replace(
            self, description=f"PILOT of `{self.name}` ({said}). {self.description}", **changes
        )

    def episode_seed(self, seed_index: int) -> int:
        """First reset seed of the evaluation episodes of the run with ``seed_index``."""
        return self.eval_seed + SEED_STRIDE * self.seeds.index(seed_index)


def _need(cond: bool, source: str, where: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{source}: {where}: {msg}")


def parse_suite(data: Mapping[str, Any], name: str, source: str) -> Suite:
    """Validate a suite mapping; ``ConfigError`` names the file and the field."""
    _need(isinstance(data, Mapping), source, "suite", "expected a mapping")
    unknown = [k for k in data if k not in _TOP]
    _need(not unknown, source, str(unknown[:1]), f"unknown key; expected {list(_TOP)}")
    seeds = data.get("seeds")
    _need(
        isinstance(seeds, list)
        and seeds
        and all(isinstance(s, int) for s in seeds)
        and len(set(seeds)) == len(seeds),
        source,
        "seeds",
        f"expected a list of distinct integers, got {seeds!r}",
    )
    raw_baselines = data.get("baselines")
    learners = isinstance(raw_baselines, Mapping) and any(
        isinstance(b, Mapping) and b.get("kind") == "sb3" for b in raw_baselines.values()
    )
    budget = data.get("budget") or ({} if learners else {"timesteps": 0})  # no learner: none
    ts = budget.get("timesteps") if isinstance(budget, Mapping) else None
    _need(
        isinstance(ts, int) and (ts > 0 or (ts == 0 and not learners)),
        source,
        "budget.timesteps",
        f"expected > 0 (0 only in a suite without learners), got {ts!r}",
    )
    ev = data.get("eval") or {}
    _need(isinstance(ev, Mapping), source, "eval", "expected a mapping")
    episodes, eseed = ev.get("episodes", 10), ev.get("seed", 50_000)
    _need(
        isinstance(episodes, int) and 1 <= episodes <= SEED_STRIDE,
        source,
        "eval.episodes",
        f"expected 1..{SEED_STRIDE}, got {episodes!r}",
    )
    _need(isinstance(eseed, int) and eseed >= 0, source, "eval.seed", f"got {eseed!r}")
    settings = ev.get("settings") or []
    _need(isinstance(settings, list) and settings, source, "eval.settings", "expected a list")
    sets = []
    for i, s in enumerate(settings):
        ok = isinstance(s, Mapping) and isinstance(s.get("scenario"), str)
        _need(ok, source, f"eval.settings[{i}]", f"expected {{scenario, pool}}, got {s!r}")
        sets.append((s["scenario"], str(s.get("pool", "test"))))
    tr = data.get("train") or {}
    tasks: dict[str, Task] = {}
    raw_tasks = data.get("tasks")
    _need(isinstance(raw_tasks, Mapping) and raw_tasks, source, "tasks", "expected a mapping")
    for tname, t in raw_tasks.items():
        _need(isinstance(t, Mapping) and "env_id" in t, source, f"tasks.{tname}", "needs env_id")
        tasks[str(tname)] = Task(str(tname), str(t["env_id"]), dict(t.get("env") or {}))
    baselines: dict[str, Baseline] = {}
    raw = data.get("baselines")
    _need(isinstance(raw, Mapping) and raw, source, "baselines", "expected a mapping")
    for bname, b in raw.items():
        where = f"baselines.{bname}"
        _need(isinstance(b, Mapping), source, where, "expected a mapping")
        kind = b.get("kind")
        _need(kind in KINDS, source, f"{where}.kind", f"{kind!r} is not one of {list(KINDS)}")
        shields = b.get("shield", [True])
        _need(
            isinstance(shields, list) and shields and all(isinstance(x, bool) for x in shields),
            source,
            f"{where}.shield",
            f"expected a list of true/false, got {shields!r}",
        )
        opts = {k: v for k, v in b.items() if k not in ("kind", "shield")}
        if kind == "sb3":
            _need(
                opts.get("algo") in ALGO_NAMES,
                source,
                f"{where}.algo",
                f"{opts.get('algo')!r} is not one of {list(ALGO_NAMES)}",
            )
            opts.setdefault("config", opts["algo"])
            config_path("train", str(opts["config"]))  # fails now, naming the config
        if kind == "timed":
            d = opts.get("detours", [])
            _need(
                isinstance(d, list) and all(isinstance(x, int | float) and x > 0 for x in d),
                source,
                f"{where}.detours",
                f"expected a list of offsets > 0 (m), got {d!r}",
            )
        if kind == "oracle":
            margin, cap = opts.get("margin", 0.0), opts.get("speed_cap", "robot")
            _need(
                isinstance(margin, int | float) and margin >= 0,
                source,
                f"{where}.margin",
                f"expected a distance >= 0 (m), got {margin!r}",
            )
            from policies.oracle import SPEED_CAPS

            _need(cap in SPEED_CAPS, source, f"{where}.speed_cap", f"{cap!r} not in {SPEED_CAPS}")
            shields = [False]  # the ceiling knows the future: no shield to run under
        if kind == "hsmm_mpc":
            rp = opts.get("replanning", "none")
            _need(rp in ("none", "paper", "shield"), source, f"{where}.replanning", f"got {rp!r}")
        baselines[str(bname)] = Baseline(str(bname), kind, tuple(shields), opts)
    return Suite(
        name=name,
        source=source,
        description=str(data.get("description", "")),
        shield=str(data.get("shield", "default")),
        seeds=tuple(seeds),
        timesteps=ts,
        checkpoint_every=int(data.get("checkpoint_every", max(ts // 4, 1))),
        train_scenario=tr.get("scenario"),
        train_pool=str(tr.get("pool", "train")),
        eval_episodes=episodes,
        eval_seed=eseed,
        eval_settings=tuple(sets),
        tasks=tasks,
        baselines=baselines,
    )


def load_suite(name: str | Path) -> Suite:
    """``configs/benchmark/<name>.yaml`` (or a YAML path) as a ``Suite``."""
    path = config_path("benchmark", name)
    return parse_suite(load_yaml(path), path.stem, str(path))


__all__ = ["Baseline", "Cell", "KINDS", "PATH_KINDS", "Suite", "Task", "load_suite", "parse_suite"]
