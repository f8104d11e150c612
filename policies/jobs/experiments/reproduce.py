"""``safeshield reproduce``: the paper's experiment (Table II, Table III, Fig. 5).

Letters S, M, C x conditions C0 (no human, no shield), C1 (shield; nominal HSMM-MPC without
via-points), C2 (shield + the paper's via-point replanning around the expected occupancy), C3
(shield + ours: via-points and speed scaling outside what the shield would reject,
[`policies.replanning`][]). A reproduction
ends as in the paper when the HSMM is in its final state and the observed EE speed is about zero
(``completed``, ``final_state_at_rest``), when the env ends it at the letter's end point at rest
(``completed``, ``end_point_at_rest``), or at the time limit. Every cell is written to
``<out>/cells`` as soon as it is done, so ``--resume`` continues an interrupted run; the tables
and figures are rebuilt from the cells.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from policies.hsmm_mpc import HSMMMPCPolicy
from policies.jobs.experiments.placements import comparison_table, interval_table
from policies.jobs.experiments.plots import reproduction_figures
from policies.jobs.experiments.video import episode_video
from policies.models import load_policy_config
from policies.replanning import true_future
from safeshield_env import jsonio
from safeshield_env.atomic import atomic_open
from safeshield_env.config import config_path, from_mapping, load_yaml, require
from safeshield_env.envs.config import make_config
from safeshield_env.envs.layout import OBS
from safeshield_env.envs.make import make_env
from safeshield_env.errors import MotionFileError
from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import ARM, HumanPlacement, PlacementJitter
from safeshield_env.jsonio import write_json
from safeshield_env.rollout import Step, path_rate, run_episodes
from safeshield_env.shield import shield_of

CONDITIONS = ("C0", "C1", "C2", "C3")
#: Conditions an experiment may name: also ``C3nc``, the non-causal reference (C3 whose detours
#: plan around the region the shield will reject given the recorded person's true future,
#: ``policies.replanning.true_future``; the same shield, which still reads the sensor).
KNOWN_CONDITIONS = CONDITIONS + ("C3nc", "CE")
#: The ceiling (``policies.oracle``, not a policy): the fastest schedule along the letter for a
#: robot that knows the people's true future, at this margin (m), never faster than the
#: reference (as C0 draws it: the table's times compare), done when it rests at the end (the
#: experiment's rule for the other conditions too, not the env's "reference over").
CEILING_MARGIN, CEILING_CAP = 0.0, "reference"
#: Replanning of each condition with a human (policies.replanning): C1 none, C2 the paper's
#: via-points around the expected occupancy, C3 ours (outside what the shield would reject).
REPLANNING = {"C0": "none", "C1": "none", "C2": "paper", "C3": "shield", "C3nc": "shield"}


@dataclass(frozen=True)
class ExperimentConfig:
    """The experiment (``configs/experiments/default.yaml``; others beside it).

    Attributes
    ----------
    letters : tuple of str
        Letters to reproduce.
    conditions : tuple of str
        Subset of C0, C1, C2, C3.
    human_motion : str
        Motion spec of the human (C1-C3).
    env : dict
        Further env overrides (e.g. ``human_placement``), as ``gym.make`` kwargs. With a
        ``scenario`` (``configs/scenarios``) the people come from it instead of
        ``human_motion``: every seed index draws its own people (reset seed ``seed + i``) from
        ``scenario_pool`` and ``jitter`` is not used.
    shield : str
        Shield config name or path (default ``default``; ``paper``: the tracked arm, as in the
        paper).
    policy : dict
        Overrides of the letters' HSMM-MPC configs (``configs/policy/hsmm_<L>.yaml``).
    time_limit : float
        Seconds after which a reproduction counts as not completed.
    rest_speed : float
        EE speed (m/s) below which the robot counts as at rest for the termination.
    seeds : int
        Number of placements (seed 0: as configured; others jittered).
    seed : int
        Base seed of the jitter and the env resets.
    jitter : PlacementJitter
        Placement variation for seeds > 0.
    data : str
        Where to get ``human_motion`` when it is a recording outside the package (said in the
        error when the file is missing, before any cell runs); empty for shipped motions.
    """

    letters: tuple[str, ...] = ("S", "M", "C")
    conditions: tuple[str, ...] = CONDITIONS
    human_motion: str = "embedded:cmu_62_07"
    env: dict[str, Any] = field(default_factory=dict)
    shield: str = "default"
    policy: dict[str, Any] = field(default_factory=dict)
    time_limit: float = 12.0
    rest_speed: float = 0.01
    seeds: int = 1
    seed: int = 0
    jitter: PlacementJitter = field(default_factory=PlacementJitter)
    data: str = ""

    def __post_init__(self) -> None:
        require(len(self.letters) > 0, "letters", "must name at least one letter")
        bad = [c for c in self.conditions if c not in KNOWN_CONDITIONS]
        require(not bad, "conditions", f"unknown {bad}; known: {list(KNOWN_CONDITIONS)}")
        require(self.time_limit > 0, "time_limit", f"must be > 0, got {self.time_limit}")
        require(self.rest_speed > 0, "rest_speed", f"must be > 0, got {self.rest_speed}")
        require(self.seeds >= 1, "seeds", f"must be >= 1, got {self.seeds}")


def check_experiment(cfg: ExperimentConfig) -> None:
    """Fail before any cell runs: every letter must exist in the demonstrations and the human
    motion must load (a missing recording names the file and, from ``cfg.data``, where to get it).

    Raises
    ------
    SafeShieldError
        ``DemoDataError`` for an unknown letter, ``MotionFileError`` for the motion.
    """
    for letter in cfg.letters:
        make_config(letter=letter, demos=cfg.env.get("demos")).make_demos()
    if any(c != "C0" for c in cfg.conditions) and cfg.human_motion:
        try:
            load_motion(cfg.human_motion)  # parsed once; the cells reuse the parse
        except MotionFileError as exc:
            hint = f"; {cfg.data}" if cfg.data else ""
            raise MotionFileError(f"experiment human_motion: {exc}{hint}") from None


def load_experiment(path: str | None = None, **overrides: Any) -> ExperimentConfig:
    """Load an experiment config (name under ``configs/experiments`` or a path)."""
    data = load_yaml(config_path("experiments", path or "default"))
    data.update({k: v for k, v in overrides.items() if v is not None})
    return from_mapping(ExperimentConfig, data, "experiment")


# --------------------------------------------------------------------------------------------
# one cell


def _placement(cfg: ExperimentConfig, seed_index: int) -> dict[str, Any]:
    human = make_config().human  # the env config's section
    base = human.placement
    env_pl = dict(cfg.env.get("human_placement") or {})
    pl = {**(dataclasses.asdict(base) if base is not None else {}), **env_pl}
    if seed_index > 0:
        rng = np.random.default_rng([cfg.seed, seed_index])
        placed = cfg.jitter.apply(from_mapping(HumanPlacement, pl, "human_placement"), rng)
        pl["offset"], pl["time_offset"] = list(placed.offset), placed.time_offset
    return pl


class _CellRecorder:
    """The per-step hook of one reproduction: records the trajectories and ends the episode by
    the paper's rule (HSMM in its final state, EE at rest), the env's (at the letter's end
    point, at rest) or the time limit."""

    def __init__(self, policy: HSMMMPCPolicy, time_limit: float, rest_speed: float):
        self.policy, self.time_limit, self.rest_speed = policy, time_limit, rest_speed
        self.ee: list[list[float]] = []
        self.t: list[float] = []
        self.distance: list[float] = []
        self.intervened: list[bool] = []
        self.stopped: list[bool] = []  # the step on which the shield brought the robot to rest
        self._stops = 0
        self.via_points: list[dict[str, Any]] = []
        self.completed, self.termination = False, "time_limit"

    def __call__(self, step: Step) -> bool:
        obs, base = step.obs, step.env.unwrapped
        self.ee.append(obs[OBS["ee_pos"]].tolist())
        if step.t == 0:
            return False
        self.t.append(base.time)
        shield = step.info.get("shield", {})
        self.intervened.append(bool(shield.get("intervened", False)))
        stops = int(shield.get("stops", 0))
        self.stopped.append(stops > self._stops)
        self._stops = stops
        self.distance.append(base.human_distance())
        vias = self.policy.last_via_points
        segments = base.human_segments() if vias else None
        if segments is not None:
            self.via_points.append(
                {
                    "t": base.time,
                    "points": {str(h): [a.tolist(), b.tolist()] for h, (a, b) in vias.items()},
                    "arm": segments[:2].tolist(),
                }
            )
        speed = float(np.linalg.norm(obs[OBS["ee_vel"]]))
        hsmm = self.policy.model_for(0)
        final = hsmm.model.final_state_
        if hsmm.state_probabilities.argmax() == final and speed < self.rest_speed:
            self.completed, self.termination = True, "final_state_at_rest"
            return True
        if step.terminated and step.info.get("is_success"):
            # the env's own end: at the letter's end point, at rest, after the reference time
            self.completed, self.termination = True, "end_point_at_rest"
            return True
        return base.time >= self.time_limit - 1e-9


def warm_up(policy: HSMMMPCPolicy, env: Any, seed: int = 0, steps: int = 40) -> None:
    """Run the policy's compiled kernels once before the timed episode, then forget the timings.

    numba compiles a kernel (or loads it from its on-disk cache) at its first call; timed inside
    the episode, a fresh clone's first prediction took seconds and swamped Table III. The policy
    is called on the env's first observation with the measured arm moved across the reference,
    so the via-point search (C2, C3) runs too; the env is not stepped, and ``run_episodes``
    resets env and policy afterwards, so the episode itself is unchanged.
    """
    obs, _ = env.reset(seed=seed)
    obs = np.array(obs, dtype=np.float32)
    ref = obs[OBS["ref_pos"]].astype(float)
    # shoulder, elbow, wrist: an arm reaching across the drawing from the human's side
    arm = ref + np.array([[0.35, 0.25, 0.15], [0.15, 0.1, 0.0], [-0.05, 0.0, 0.0]])
    obs[OBS["human_pos"]] = arm.reshape(-1)
    obs[OBS["human_vel"]] = 0.0
    policy.reset()
    for _ in range(steps):
        policy(obs)
    planner, meas = getattr(policy, "shield_aware", None), env.unwrapped.measurement
    if planner is not None and meas is not None:  # C3's detours run only after a hold
        traj = np.tile(np.concatenate([ref, [0.3, 0.0, 0.0]]), (steps + 1, 1))
        planner.warm_up(meas, traj)
    policy.reset()
    policy.step_times.clear()
    for times in policy.timings.values():
        times.clear()
    shield = shield_of(env)
    if shield is not None:
        shield.verify_times_ns.clear()


def _env_kwargs(cfg: ExperimentConfig, letter: str, condition: str, seed_index: int) -> dict:
    """``make_env`` keyword arguments of one reproduction (the people of its placement)."""
    kwargs: dict[str, Any] = {**cfg.env, "letter": letter, "terminate_on_collision": False}
    # the experiment ends reproductions itself; the env's own truncation comes later
    kwargs["max_episode_steps"] = int(math.ceil((cfg.time_limit + 1.0) * 60.0))
    if condition == "C0":
        kwargs["human_motion"] = None
        kwargs.pop("human_placement", None)
        kwargs.pop("scenario", None)
    elif "scenario" in cfg.env:
        pass  # the scenario draws its people at every reset: seed index i draws with seed + i
    else:
        kwargs["human_motion"] = cfg.human_motion
        kwargs["human_placement"] = _placement(cfg, seed_index)
    return kwargs


def ceiling_cell(cfg: ExperimentConfig, letter: str, seed_index: int = 0) -> dict:
    """Condition ``CE``, the ceiling: [`policies.oracle`][]'s fastest schedule along the letter
    for the people of this placement, knowing their true future (margin ``CEILING_MARGIN``, at
    most the reference's speed: ``CEILING_CAP``), done when it rests at the letter's end,
    computed, not run; the same figures as a run's cell (no stops by the
    shield: ``stops`` counts its waits; no refusals, no contact; ``distance`` its clearance)."""
    from policies.oracle import prepare, solve

    env = make_env(None, **_env_kwargs(cfg, letter, "CE", seed_index))
    try:
        problem = prepare(env, cfg.seed + seed_index, limit_s=cfg.time_limit)
        r = solve(problem, CEILING_MARGIN, CEILING_CAP)
    finally:
        env.close()
    dt = problem.dt
    arc = np.arange(len(problem.path)) * problem.ds
    s, speed = np.asarray(r.schedule) * problem.length, np.asarray(r.speed)
    if r.complete:  # done at rest at the end (the oracle's schedule waits on for the reference)
        end = int(round(r.arrival_s / dt)) + 1
        s, speed = s[:end], speed[:end]
    ee = np.stack([np.interp(s, arc, problem.path[:, k]) for k in range(3)], axis=1)
    n = len(s) - 1  # steps; as a run's cell: ``ee`` from the reset on, the rest per step
    j = np.minimum((s[1:] / problem.ds).astype(int), problem.clearance.shape[1] - 1)
    distance = problem.clearance[np.minimum(np.arange(n), problem.clearance.shape[0] - 1), j]
    moving = speed > 0
    came_to_rest = moving[:-1] & ~moving[1:]  # per step
    return {
        "letter": letter,
        "condition": "CE",
        "seed": seed_index,
        "steps": n,
        "stops": r.waits,
        "interventions": 0,
        "contacts_while_moving": 0,
        "completed": bool(r.complete),
        "termination": "ceiling" if r.complete else "time_limit",
        "time_s": float(r.arrival_s) if r.complete else float(cfg.time_limit),
        "progress": float(r.progress),
        "min_distance_m": float(distance[moving[1:]].min()) if moving[1:].any() else None,
        "verify_us": [],
        "predict_ms": [],
        "ee": ee.tolist(),
        "t": (np.arange(1, n + 1) * dt).tolist(),
        "distance": distance.tolist(),
        "intervened": [False] * n,
        "stopped": came_to_rest.tolist(),
        "via_points": [],
    }


def run_cell(
    cfg: ExperimentConfig,
    letter: str,
    condition: str,
    seed_index: int = 0,
    video: str | Path | None = None,
) -> dict:
    """Run one reproduction; returns metrics and trajectories (JSON-serialisable lists).
    With ``video`` (a path) it also writes the reproduction's MP4 there
    (``policies.jobs.experiments.video``). Condition ``CE`` is computed
    ([`ceiling_cell`][policies.jobs.experiments.reproduce.ceiling_cell])."""
    if condition == "CE":
        return ceiling_cell(cfg, letter, seed_index)
    kwargs = _env_kwargs(cfg, letter, condition, seed_index)
    if video is not None:
        kwargs["render_mode"] = "rgb_array"  # the scene gets its floor, pedestal and letter
    env = make_env(None if condition == "C0" else {"config": cfg.shield}, **kwargs)
    try:
        base = env.unwrapped
        pcfg = load_policy_config(letter, **cfg.policy)
        policy = HSMMMPCPolicy.from_env(env, replanning=REPLANNING[condition], policy_config=pcfg)
        warm_up(policy, env, seed=cfg.seed + seed_index)
        if condition == "C3nc":
            period = 1.0 / base.sensor_config.rate_hz
            planner = policy.shield_aware
            planner.oracle = true_future(base, ARM, period)
            # knowing the future, it plans around it at every step, not only after a wait
            planner.config = dataclasses.replace(planner.config, detour_window=None)
        rec = _CellRecorder(policy, cfg.time_limit, cfg.rest_speed)
        title = f"{letter} {condition} seed {seed_index}"
        with episode_video(video, env, policy, rec, title=title) as hook:
            (stats,) = run_episodes(env, policy, seed=cfg.seed + seed_index, on_step=hook)
        shield = shield_of(env)
        verify_ns = shield.verify_times_ns if shield is not None else []
    finally:
        env.close()
    return {
        "letter": letter,
        "condition": condition,
        "seed": seed_index,
        "steps": stats.steps,
        "stops": stats.stops,
        "interventions": stats.interventions,
        "contacts_while_moving": stats.contacts_while_moving,
        "completed": rec.completed,
        "termination": rec.termination,
        # completion time; a run not completed counts at the time limit (where it ends anyway
        # unless the env ended it earlier)
        "time_s": float(base.time) if rec.completed else float(cfg.time_limit),
        "progress": stats.progress,  # the task's info["progress"] at the end
        "min_distance_m": float(np.nanmin(rec.distance)) if condition != "C0" else None,
        "verify_us": [t / 1e3 for t in verify_ns],
        "predict_ms": [t / 1e6 for t in policy.step_times],
        "ee": rec.ee,
        "t": rec.t,
        "distance": rec.distance,
        "intervened": rec.intervened,
        "stopped": rec.stopped,
        "via_points": rec.via_points,
    }


# --------------------------------------------------------------------------------------------
# tables


def shape_deviation(path: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Mean and max distance (m) from each point of ``path`` to the nearest point of ``ref``."""
    d = np.linalg.norm(path[:, None, :] - ref[None, :, :], axis=2).min(axis=1)
    return float(d.mean()), float(d.max())


def _rows(cells: list[dict]) -> list[dict]:
    """One row per cell: its figures, the shape deviation from C0's path and the relative
    progress (the path rate over C0's, same letter and seed; None without C0)."""
    c0 = {(c["letter"], c["seed"]): np.asarray(c["ee"]) for c in cells if c["condition"] == "C0"}
    rate0 = {
        (c["letter"], c["seed"]): path_rate(c.get("progress"), c["time_s"])
        for c in cells
        if c["condition"] == "C0"
    }
    rows = []
    for c in cells:
        ref = c0.get((c["letter"], c["seed"]))
        dev = shape_deviation(np.asarray(c["ee"]), ref) if ref is not None else (np.nan, np.nan)
        rate, base = path_rate(c.get("progress"), c["time_s"]), rate0.get((c["letter"], c["seed"]))
        rows.append(
            {
                "letter": c["letter"],
                "condition": c["condition"],
                "seed": c["seed"],
                "stops": c["stops"],
                "interventions": c["interventions"],
                "contacts_while_moving": c["contacts_while_moving"],
                "completed": c["completed"],
                "termination": c["termination"],
                "time_s": c["time_s"],
                "progress": c.get("progress"),
                "rel_progress": None if rate is None or not base else rate / base,
                "shape_dev_mean_m": dev[0],
                "shape_dev_max_m": dev[1],
                "min_distance_m": c["min_distance_m"],
            }
        )
    return rows


#: Table II's columns (the CSV's; ``table2_columns`` the page's), the availability figures a
#: user feels first: ``completed`` (the fraction completed within the time limit), ``time_s``
#: (completion time, a run not completed counted at the limit), ``progress`` (the task's
#: ``info["progress"]`` at the end: the fraction of the letter drawn), ``rel_progress`` (the
#: path rate ``progress / time_s`` over C0's, same letter and placement: SaRA's availability,
#: Thumm et al. 2024); then the shield's ``stops`` and ``interventions`` (refused proposals),
#: contacts, the shape deviation from C0 and the rest.
TABLE2_COLUMNS = (
    "letter",
    "condition",
    "completed",
    "time_s",
    "time_s_std",
    "progress",
    "progress_std",
    "rel_progress",
    "rel_progress_std",
    "stops",
    "stops_std",
    "interventions",
    "interventions_std",
    "contacts_while_moving",
    "shape_dev_mean_m",
    "shape_dev_max_m",
    "min_distance_m",
    "termination",
    "n",
)


#: Table II's spread over placements (population std), shown only where a row has several
#: (with one run per cell a std of 0 says nothing: the markdown tables leave these out).
STD_COLUMNS: tuple[str, ...] = tuple(c for c in TABLE2_COLUMNS if c.endswith("_std"))
#: Table II's headings on the page where they are not the column's name (the files keep the
#: names: ``completed`` and ``interventions`` as earlier versions wrote them).
TABLE2_HEADINGS = {
    "completed": "completion",
    "interventions": "refused",
    "interventions_std": "refused_std",
}
#: Columns that need condition C0 (no human, no shield) in the experiment.
C0_COLUMNS = ("rel_progress", "rel_progress_std")


def table2_columns(rows: Sequence[dict]) -> tuple[str, ...]:
    """Table II's markdown columns: all of ``TABLE2_COLUMNS``, without
    ``STD_COLUMNS`` when every row is one run (``n`` 1) and without the relative progress
    when no row is C0's (nothing to be relative to). The CSV keeps them all."""
    cols = TABLE2_COLUMNS
    if not any(r.get("condition") == "C0" for r in rows):
        cols = tuple(c for c in cols if c not in C0_COLUMNS)
    if any(int(r.get("n", 1)) > 1 for r in rows):
        return cols
    return tuple(c for c in cols if c not in STD_COLUMNS)


def table2(cells: list[dict]) -> list[dict]:
    """Rows of Table II: one per letter and condition, means (and std) over seeds."""
    rows = _rows(cells)
    out = []
    for key in dict.fromkeys((r["letter"], r["condition"]) for r in rows):
        grp = [r for r in rows if (r["letter"], r["condition"]) == key]
        row: dict[str, Any] = {"letter": key[0], "condition": key[1], "n": len(grp)}
        for col in (
            "stops",
            "interventions",
            "contacts_while_moving",
            "time_s",
            "progress",
            "rel_progress",
            "shape_dev_mean_m",
            "shape_dev_max_m",
            "min_distance_m",
        ):
            vals = np.array([np.nan if r[col] is None else r[col] for r in grp], dtype=float)
            row[col] = float(np.nanmean(vals)) if np.any(np.isfinite(vals)) else float("nan")
            finite = vals[np.isfinite(vals)]
            # equal values have no spread (nanstd leaves rounding residue, e.g. 4e-16)
            row[col + "_std"] = (
                float("nan")
                if finite.size == 0
                else 0.0
                if np.ptp(finite) == 0
                else float(np.std(finite))
            )
        row["contacts_while_moving"] = int(sum(r["contacts_while_moving"] for r in grp))
        row["completed"] = float(np.mean([r["completed"] for r in grp]))
        row["termination"] = ";".join(sorted({r["termination"] for r in grp}))
        out.append(row)
    return out


def table3(cells: list[dict]) -> list[dict]:
    """Rows of Table III: verification (us) and prediction (ms) times over all cells, then the
    prediction (the policy step, replanning included) per condition."""
    groups = [("verification", "verify_us", "us", cells), ("prediction", "predict_ms", "ms", cells)]
    for cond in KNOWN_CONDITIONS:
        sub = [c for c in cells if c["condition"] == cond]
        if sub:
            groups.append((f"prediction ({cond})", "predict_ms", "ms", sub))
    out = []
    for name, key, unit, group in groups:
        vals = np.concatenate([np.asarray(c[key], dtype=float) for c in group] + [np.zeros(0)])
        if vals.size == 0:
            continue
        out.append(
            {
                "step": name,
                "unit": unit,
                "median": float(np.median(vals)),
                "mean": float(vals.mean()),
                "std": float(vals.std()),
                "max": float(vals.max()),
                "min": float(vals.min()),
                "n": int(vals.size),
            }
        )
    return out


#: How the pages print a figure the result file does not have (one written by an earlier
#: version, before the column existed).
ABSENT = "–"


def format_value(v: Any) -> str:
    """A table value as the pages print it: 3 significant figures, ``n/a`` for a missing or
    non-finite figure (None: how ``summary.json``, strict JSON, stores NaN)."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "n/a" if not np.isfinite(v) else f"{v:.3g}"  # e.g. C0's distance: no human
    return str(v)


def markdown_table(
    rows: Sequence[dict],
    columns: Sequence[str],
    title: str,
    headings: dict[str, str] | None = None,
) -> list[str]:
    """The lines of a markdown table headed ``# title``, values as
    [`format_value`][policies.jobs.experiments.reproduce.format_value] prints them, ``ABSENT``
    (–) for a column a row does not have; ``headings``: a column's heading where it is not
    its name."""
    heads = [(headings or {}).get(c, c) for c in columns]
    lines = [f"# {title}", "", "| " + " | ".join(heads) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        vals = [format_value(r[c]) if c in r else ABSENT for c in columns]
        lines.append("| " + " | ".join(vals) + " |")
    return lines


def write_table(
    rows: list[dict],
    columns: tuple[str, ...],
    out: Path,
    stem: str,
    title: str,
    md_columns: Sequence[str] | None = None,
    headings: dict[str, str] | None = None,
) -> None:
    """``<stem>.csv`` (``columns``) and ``<stem>.md`` (``md_columns``, default the same, with
    ``headings``), atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    with atomic_open(out / f"{stem}.csv") as f:
        f.write(buf.getvalue())
    lines = markdown_table(rows, columns if md_columns is None else md_columns, title, headings)
    with atomic_open(out / f"{stem}.md") as f:
        f.write("\n".join(lines) + "\n")


# --------------------------------------------------------------------------------------------
# the job


#: The results page ``reproduce`` writes into its output folder (the docs' results pages are
#: copies of it, never typed by hand), and the result file it is rendered from
#: (``render_report``): a page shipped with its ``summary.json`` can be checked against it.
REPORT_NAME = "report.md"
SUMMARY_NAME = "summary.json"
TABLE2_TITLE = "Table II: safety stops and interventions"
TABLE3_TITLE = "Table III: computation times"
TABLE3_COLUMNS = ("step", "unit", "median", "mean", "std", "max", "min", "n")

#: What each condition is, for the page (the project's words: docs/policy.md, REPLANNING).
CONDITION_LEGEND = {
    "C0": "no human and no shield: the letter as the nominal HSMM-MPC draws it alone",
    "C1": 'the shield alone: nominal HSMM-MPC without replanning (`replanning="none"`)',
    "C2": "shield + the paper's via-points: the plan is moved out of the person's *expected* "
    'occupancy (`replanning="paper"`)',
    "C3": "shield + ours: each proposal is offered to the shield first; one it would reject is "
    "tried along the letter plane's normal, then scaled down (speed scaling), else C3 brakes or "
    "waits; while the way is blocked it detours around the shield's own sets, outside the region "
    'the shield would reject (`replanning="shield"`)',
    "C3nc": "C3 planning around the region the shield will reject given the recorded person's "
    "true future: a non-causal reference",
    "CE": "the ceiling, not a policy: the fastest schedule along the letter for a robot that "
    "knows the people's true future and keeps clear of them while it moves, never faster than "
    "the reference, done at rest at the letter's end (`policies.oracle`; computed, not run; "
    "`stops` counts its waits)",
}
#: What Table II's columns count, for the page.
COLUMN_LEGEND = (
    "`completion`: the fraction of runs completed within the time limit; `time_s`: seconds to "
    "completion, a run not completed counted at the time limit; `progress`: the fraction of "
    'the letter\'s length drawn at the end (`info["progress"]`); `rel_progress`: the path '
    "rate (progress / time_s) over C0's at the same placement (SaRA's availability measure, "
    "Thumm et al. 2024); `stops`: safety stops (the shield brought the robot to rest); "
    "`refused`: steps on which the shield replaced the proposed action (`interventions` in "
    "the files); `shape_dev_*`: distance (m) of the path from C0's; `n`: runs per row; "
    f"{ABSENT}: not in the result file (written by an earlier version). "
    "Table III's times are those of the machine that wrote the page"
)


def experiment_summary(cfg: ExperimentConfig, seeds: Sequence[int], n_cells: int) -> dict:
    """The ``experiment`` section of ``summary.json``: what the page's header says."""
    from datetime import date

    from safeshield_env import __version__

    return {
        "letters": list(cfg.letters),
        "conditions": list(cfg.conditions),
        "human_motion": cfg.human_motion,
        "scenario": cfg.env.get("scenario"),
        "shield": cfg.shield,
        "seeds": sorted(int(s) for s in seeds),
        "time_limit": cfg.time_limit,
        "cells": n_cells,
        "written": date.today().isoformat(),
        "version": __version__,
    }


#: Per-run figures of ``summary.json``'s ``runs`` that ``spread_table`` shows.
SPREAD_COLUMNS = ("stops", "interventions", "time_s")
#: Per-run availability figures ``spread_table`` adds where the runs have them (runs of an
#: earlier version do not).
SPREAD_AVAILABILITY = ("progress", "rel_progress")


def spread_table(runs: Sequence[dict], letters: Sequence[str] | None = None) -> list[str]:
    """Markdown lines of a table over placements: per letter and condition the median
    ``[min, max]`` of ``SPREAD_COLUMNS`` (then of ``SPREAD_AVAILABILITY`` where the runs have
    them) and the runs completed, from ``summary.json``'s ``runs`` (one row per cell). A
    median moves little when one run flips."""
    spread = [*SPREAD_COLUMNS, *(c for c in SPREAD_AVAILABILITY if any(c in r for r in runs))]
    header = ["letter", "condition", *spread, "completed"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    keys = dict.fromkeys((r["letter"], r["condition"]) for r in runs)
    for letter, cond in keys:
        if letters is not None and letter not in letters:
            continue
        grp = [r for r in runs if (r["letter"], r["condition"]) == (letter, cond)]
        cells = [letter, cond]
        for col in spread:
            v = np.array([np.nan if r.get(col) is None else r[col] for r in grp], dtype=float)
            v = v[np.isfinite(v)]
            if v.size == 0:
                cells.append("n/a")
                continue
            cells.append(
                f"{format_value(float(np.median(v)))} [{format_value(float(v.min()))}, "
                f"{format_value(float(v.max()))}]"
            )
        cells.append(f"{sum(bool(r['completed']) for r in grp)}/{len(grp)}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def render_report(summary: dict) -> str:
    """The results page (markdown) of a ``summary.json`` (``SUMMARY_NAME``): the
    experiment's settings, a legend of the conditions and columns, Table II (without the std
    columns when every row is one run), Table III and the figures (linked relative to it).
    A pure function of the file, so that a shipped page can be checked against its file."""
    exp, t2 = summary["experiment"], summary["table2"]
    seeds = exp["seeds"]
    scenario = exp.get("scenario")
    people = f"scenario `{scenario}`" if scenario else f"human `{exp['human_motion']}`"
    lines = [
        f"<!-- written by `safeshield reproduce` (safeshield {exp['version']}) from "
        f"{SUMMARY_NAME}; do not edit -->",
        "",
        "# Paper experiment: Table II, Table III, Fig. 5",
        "",
        f"Letters {', '.join(exp['letters'])}; conditions {', '.join(exp['conditions'])}; "
        f"{people}; shield preset `{exp['shield']}`; placements (seeds) "
        f"{', '.join(map(str, seeds))}; time limit {exp['time_limit']:g} s; {exp['cells']} "
        f"cells; written {exp['written']} by safeshield {exp['version']}.",
        "",
    ]
    lines += [f"- **{c}**: {CONDITION_LEGEND[c]}" for c in exp["conditions"]]
    lines += ["", COLUMN_LEGEND + ".", ""]
    if len(seeds) == 1:
        lines += [
            "One placement: each row is a single run (n = 1), so there is no spread to show. A "
            "run whose shield decisions sit on a threshold can come out differently after "
            "floating-point rounding differences between machines; quote statistics over "
            "placements (`safeshield reproduce --seeds 0-9`), not one run.",
            "",
        ]
    else:
        lines += [
            f"Each row: the mean over {len(seeds)} placements (seed 0: as configured; others "
            "jittered), `*_std` their standard deviation; `completion`: the fraction completed "
            "(`completed` below: how many).",
            "",
        ]
    if len(seeds) > 1 and summary.get("runs"):
        lines += [
            f"## Over the {len(seeds)} placements: median [min, max]",
            "",
            *spread_table(summary["runs"]),
            "",
            f"## Over the {len(seeds)} placements: mean [95% interval]",
            "",
            "Percentile bootstrap of the mean over placements (2,000 replicates, seeded: the "
            "same on every machine).",
            "",
            *interval_table(summary["runs"]),
            "",
            "## The conditions compared, placement by placement",
            "",
            "Each entry: the mean difference over the placements both conditions ran, [its 95% "
            "bootstrap interval]: `lower` or `higher` where the interval excludes 0, else no "
            "difference shown. A conclusion stated from this table does not depend on one run.",
            "",
            *comparison_table(summary["runs"]),
            "",
        ]
    tables = (
        (t2, table2_columns(t2), TABLE2_TITLE, TABLE2_HEADINGS),
        (summary["table3"], TABLE3_COLUMNS, TABLE3_TITLE, None),
    )
    for rows, columns, title, headings in tables:
        text = markdown_table(rows, columns, title, headings)
        lines += ["#" + text[0], *text[1:], ""]  # one level down: the page has its own title
    for name in summary.get("figures", []):
        lines += [f"![{Path(name).stem}]({name})", ""]
    return "\n".join(lines)


def write_report(out: str | Path) -> Path:
    """``<out>/report.md``: [`render_report`][policies.jobs.experiments.reproduce.render_report] of
    ``<out>/summary.json``."""
    out = Path(out)
    summary = json.loads((out / SUMMARY_NAME).read_text())
    path = out / REPORT_NAME
    with atomic_open(path) as f:
        f.write(render_report(summary))
    return path


def _cell_name(letter: str, condition: str, seed_index: int) -> str:
    return f"{letter}_{condition}_s{seed_index}"


def reproduce(
    cfg: ExperimentConfig,
    out: str | Path = "results/paper",
    resume: bool = False,
    progress: bool = True,
    video: bool = False,
    ray_address: str | None = None,
    seeds: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Run every cell (skipping finished ones with ``resume``), then write the tables and
    figures; with ``video`` each cell run also writes ``<out>/videos/<L>_<C>_s<seed>.mp4``.
    With ``ray_address`` the cells run as Ray tasks (``policies.jobs.parallel``):
    ``"local"`` starts a local Ray, anything else (``"auto"``, ``"HOST:PORT"``) connects to a
    running cluster; each cell is saved as it arrives, the tables are the same. ``seeds``: the
    placement indices to run (0: as configured, others jittered; default ``range(cfg.seeds)``).
    Returns ``{"table2": rows, "table3": rows, "cells_run": n, "cells_skipped": m}``."""
    out = Path(out)
    check_experiment(cfg)
    cell_dir = out / "cells"
    todo = [
        (letter, cond, s)
        for s in (range(cfg.seeds) if seeds is None else seeds)
        for letter in cfg.letters
        for cond in cfg.conditions
    ]
    # by position in ``todo``: the tables list cells in this order however they were run
    done: dict[int, dict] = {}
    for i, key in enumerate(todo):
        path = cell_dir / f"{_cell_name(*key)}.json"
        if resume and path.is_file():
            try:
                done[i] = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError):
                pass  # a damaged cell is run again
    skipped = len(done)
    missing = [i for i in range(len(todo)) if i not in done]
    jobs = [
        (*todo[i], out / "videos" / f"{_cell_name(*todo[i])}.mp4" if video else None)
        for i in missing
    ]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), initial=skipped, desc="reproduce", unit="cell")

    def save(j: int, cell: dict) -> None:
        with atomic_open(cell_dir / f"{_cell_name(*jobs[j][:3])}.json") as f:
            jsonio.dump(cell, f)
        done[missing[j]] = cell
        if bar:
            bar.update(1)

    try:
        if ray_address is not None:
            from policies.jobs.parallel import run_cells_ray

            run_cells_ray(cfg, jobs, save, cell_fn=run_cell, address=ray_address)
        else:
            for j, (letter, cond, s, clip) in enumerate(jobs):
                if bar:
                    bar.set_postfix_str(f"{letter} {cond} seed {s}")
                save(j, run_cell(cfg, letter, cond, s, video=clip))
    finally:
        if bar:
            bar.close()
    cells = [done[i] for i in range(len(todo))]
    ran = len(cells) - skipped
    t2, t3 = table2(cells), table3(cells)
    write_table(
        t2, TABLE2_COLUMNS, out, "table2", TABLE2_TITLE, table2_columns(t2), TABLE2_HEADINGS
    )
    write_table(t3, TABLE3_COLUMNS, out, "table3", TABLE3_TITLE)
    figures = reproduction_figures(cells, out)
    summary = {
        "experiment": experiment_summary(cfg, sorted({key[2] for key in todo}), len(cells)),
        "table2": t2,
        "table3": t3,
        "runs": _rows(cells),  # one row per cell, without the trajectories
        "figures": [f.name for f in figures],
    }
    write_json(out / SUMMARY_NAME, summary, indent=2)
    write_report(out)
    return {"table2": t2, "table3": t3, "cells_run": ran, "cells_skipped": skipped}
