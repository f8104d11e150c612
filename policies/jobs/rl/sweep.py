"""``safeshield sweep``: training runs over algorithms x configs x shield settings x seeds.

Each cell trains one agent (``policies.jobs.rl.train.train``) into
``<out>/runs/<algo>_<config>_<shield|noshield>_s<seed>/`` and then evaluates its final model
([`policies.jobs.rl.evaluate.evaluate`][], deterministic, ``eval_episodes`` episodes from seed
1000, in the setting it was trained in). The cell's figures are written atomically to
``<out>/cells/<name>.json`` and the sweep's table to ``<out>/sweep.csv`` / ``sweep.md``.

Faults lose nothing that was finished: ``resume=True`` skips cells that have their JSON, and a
cell that was interrupted mid-training (its run folder has a checkpoint but no JSON) continues
from its latest checkpoint to the same step count; an interrupted cell without a checkpoint
starts again. With ``ray_address`` the cells run as Ray tasks
(``policies.jobs.parallel.run_tasks_ray``; a dead worker's cell is retried by Ray),
with the same files.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from policies.jobs.rl import ALGO_NAMES
from policies.jobs.rl.checkpoints import list_checkpoints
from safeshield_env import jsonio
from safeshield_env.atomic import atomic_open
from safeshield_env.errors import SafeShieldError

#: Columns of the sweep table.
COLUMNS: tuple[str, ...] = (
    "name",
    "algo",
    "config",
    "shield",
    "seed",
    "timesteps",
    "wall_s",
    "train_episodes",
    "train_contacts_while_moving",
    "train_success_last100",
    "eval_return_mean",
    "eval_return_std",
    "eval_success",
    "eval_contacts_while_moving",
    "eval_interventions_mean",
)


@dataclass(frozen=True)
class SweepCell:
    """One training run of a sweep."""

    algo: str
    config: str
    shield: bool
    seed: int
    #: Shield preset of the shielded cells (None: each train config's own ``shield.config``).
    shield_config: str | None = None

    @property
    def shield_arg(self) -> bool | str:
        """The ``shield`` argument of ``train`` and ``evaluate`` for this cell."""
        return self.shield_config if self.shield and self.shield_config else self.shield

    @property
    def name(self) -> str:
        """``<algo>_<config>_<shield|noshield>_s<seed>`` (the config's file stem)."""
        stem = Path(self.config).stem
        return f"{self.algo}_{stem}_{'shield' if self.shield else 'noshield'}_s{self.seed}"


def sweep_cells(
    algos: list[str],
    configs: list[str | None],
    shields: list[bool],
    seeds: list[int],
    shield_config: str | None = None,
) -> list[SweepCell]:
    """Every combination, seeds varying fastest; a config of None is ``configs/train/<algo>``;
    ``shield_config`` is the preset of the shielded cells (None: each config's own)."""
    if not (algos and configs and shields and seeds):
        raise SafeShieldError("sweep: --algos, --configs, --shield and --seeds need a value each")
    unknown = [a for a in algos if a not in ALGO_NAMES]
    if unknown:
        raise SafeShieldError(f"sweep: --algos {unknown} unknown; known: {list(ALGO_NAMES)}")
    return [
        SweepCell(a, c if c is not None else a, sh, s, shield_config)
        for a in algos
        for c in configs
        for sh in shields
        for s in seeds
    ]


def train_or_continue(
    algo: str, config: str | Path, run_dir: Path, **settings: Any
) -> tuple[Any, bool]:
    """Train into ``run_dir``, or continue there from its latest checkpoint; a folder without
    a checkpoint (interrupted before the first) starts again. ``settings``: ``train``'s
    keyword arguments (``shield``, ``timesteps``, ``seed``, ``env_overrides``, ...).

    Returns the ``policies.jobs.rl.train.TrainResult`` and whether it resumed.
    """
    from policies.jobs.rl.train import train

    resume = bool(list_checkpoints(run_dir / "checkpoints")) and (run_dir / "config.yaml").is_file()
    if run_dir.exists() and not resume:
        shutil.rmtree(run_dir)  # interrupted before its first checkpoint: nothing to keep
    if resume:
        # the run's own config.yaml holds the env; only the step count may be given again
        settings = {k: v for k, v in settings.items() if k != "env_overrides"}
    res = train(algo, None if resume else config, out=run_dir, resume=resume, **settings)
    return res, resume


def run_sweep_cell(
    cell: SweepCell, out: str, timesteps: int | None, eval_episodes: int
) -> dict[str, Any]:
    """Train (or continue) one cell's agent, evaluate it; its row of the sweep table."""
    from policies.jobs.rl.evaluate import evaluate

    run_dir = Path(out) / "runs" / cell.name
    res, resume = train_or_continue(
        cell.algo, cell.config, run_dir, shield=cell.shield_arg, timesteps=timesteps, seed=cell.seed
    )
    ev = evaluate(model=res.model_path, shield=cell.shield_arg, episodes=eval_episodes, seed=1000)
    tr, su = res.training, ev.summary
    return {
        **asdict(cell),
        "name": cell.name,
        "timesteps": res.num_timesteps,
        "wall_s": tr.get("wall_time_s"),
        "train_episodes": tr.get("episodes"),
        "train_contacts_while_moving": tr.get("contacts_while_moving"),
        "train_success_last100": tr.get("success_rate_last100"),
        "eval_return_mean": su.get("return_mean"),
        "eval_return_std": su.get("return_std"),
        "eval_success": su.get("success_rate"),
        "eval_contacts_while_moving": su.get("contacts_while_moving"),
        "eval_interventions_mean": su.get("interventions_mean"),
        "resumed": resume,
    }


def sweep(
    cells: list[SweepCell],
    out: str | Path,
    timesteps: int | None = None,
    eval_episodes: int = 10,
    resume: bool = False,
    ray_address: str | None = None,
) -> list[dict[str, Any]]:
    """Run the cells (sequentially, or as Ray tasks with ``ray_address``) and write the table.

    Returns the rows in the order of ``cells``.
    """
    out = Path(out)
    cell_dir = out / "cells"
    cell_dir.mkdir(parents=True, exist_ok=True)
    rows: dict[int, dict[str, Any]] = {}
    todo = []
    for i, c in enumerate(cells):
        f = cell_dir / f"{c.name}.json"
        if f.is_file() and not resume:
            raise SafeShieldError(f"sweep: {f} exists; continue with --resume or use another --out")
        if f.is_file():
            rows[i] = json.loads(f.read_text())
        else:
            todo.append(i)

    def done(i: int, row: dict[str, Any]) -> None:
        with atomic_open(cell_dir / f"{cells[i].name}.json") as fh:
            jsonio.dump(row, fh)
        rows[i] = row

    args = [((cells[i], str(out), timesteps, eval_episodes), {}) for i in todo]
    if ray_address is None:
        for k, i in enumerate(todo):
            done(i, run_sweep_cell(*args[k][0]))
    else:
        from policies.jobs.parallel import run_tasks_ray

        run_tasks_ray(
            run_sweep_cell,
            args,
            lambda k, row: done(todo[k], row),
            names=[cells[i].name for i in todo],
            address=ray_address,
            job="sweep",
        )
    ordered = [rows[i] for i in range(len(cells))]
    write_table(ordered, out)
    return ordered


def write_table(rows: list[dict[str, Any]], out: Path) -> None:
    """``sweep.csv`` and ``sweep.md`` (atomic)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    with atomic_open(out / "sweep.csv") as f:
        f.write(buf.getvalue())

    def fmt(v: Any) -> str:
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(fmt(r.get(c)) for c in COLUMNS) + " |" for r in rows]
    with atomic_open(out / "sweep.md") as f:
        f.write("# Sweep\n\n" + "\n".join(lines) + "\n")


__all__ = [
    "COLUMNS",
    "SweepCell",
    "run_sweep_cell",
    "sweep",
    "sweep_cells",
    "train_or_continue",
    "write_table",
]
