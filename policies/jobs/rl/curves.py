"""Learning curves of ``safeshield train`` runs: training episode returns (Monitor's CSV) and the
in-training evaluations (``evaluations.json``) against env steps, one line per run::

    python -m policies.jobs.rl.curves --out docs/learning_curves_M.png LABEL=RUN_DIR ...
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from safeshield_env.errors import SafeShieldError

#: Training episodes in the rolling mean of the return curve.
WINDOW = 10


def training_curve(run_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative env steps at the end of every training episode and its return, all envs'
    Monitor CSVs (``<run>/monitor/*.monitor.csv``) merged in wall-clock order.

    A resumed run appends to the CSVs with Monitor's clock started again; each restart (a time
    below the previous row's) continues from the time reached."""
    rows: list[tuple[float, int, float]] = []
    files = sorted(Path(run_dir, "monitor").glob("*.monitor.csv"))
    if not files:
        raise SafeShieldError(f"{run_dir}: no monitor/*.monitor.csv (not a safeshield run)")
    for f in files:
        with f.open() as fh:
            next(fh)  # Monitor's JSON header line
            offset, last = 0.0, 0.0
            for r in csv.DictReader(fh):
                t = float(r["t"])
                if t < last:
                    offset += last
                last = t
                rows.append((offset + t, int(r["l"]), float(r["r"])))
    rows.sort()
    steps = np.cumsum([length for _, length, _ in rows])
    return steps, np.array([ret for _, _, ret in rows])


def eval_curve(run_dir: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps, mean return and success rate of the run's in-training evaluations."""
    f = Path(run_dir, "evaluations.json")
    hist = json.loads(f.read_text()) if f.is_file() else []
    pick = [[h[k] for h in hist] for k in ("timesteps", "return_mean", "success_rate")]
    return tuple(np.asarray(v, dtype=float) for v in pick)  # type: ignore[return-value]


def rolling_mean(x: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Mean over the last ``window`` values (fewer at the start)."""
    c = np.cumsum(np.insert(np.asarray(x, dtype=float), 0, 0.0))
    n = np.minimum(np.arange(1, len(x) + 1), window)
    idx = np.arange(1, len(x) + 1)
    return (c[idx] - c[idx - n]) / n


def learning_curves(runs: Mapping[str, str | Path], path: str | Path, title: str = "") -> Path:
    """Write a PNG of the runs' learning curves: training return (rolling mean over
    ``WINDOW`` episodes), evaluation return and evaluation success, against env steps.

    Parameters
    ----------
    runs : mapping of label to run folder
    path : path
        The PNG to write (atomically).
    title : str
        Figure title.

    Returns
    -------
    Path
    """
    from policies.jobs.experiments.plots import plt, save  # matplotlib only when plotting

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for i, (label, run) in enumerate(runs.items()):
        colour = f"C{i % 10}"
        steps, ret = training_curve(run)
        axes[0].plot(steps, rolling_mean(ret), color=colour, label=label)
        t, r, s = eval_curve(run)
        axes[1].plot(t, r, "o-", color=colour, label=label)
        axes[2].plot(t, s, "o-", color=colour, label=label)
    for ax, ylabel in zip(
        axes,
        (
            f"training return (mean of {WINDOW} episodes)",
            "evaluation return (deterministic)",
            "evaluation success rate",
        ),
        strict=True,
    ):
        ax.set_xlabel("env steps")
        ax.xaxis.set_major_formatter(lambda x, _: f"{x / 1000:.0f}k")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].set_yscale("symlog", linthresh=10.0)
    axes[1].set_yscale("symlog", linthresh=10.0)
    axes[2].set_ylim(-0.05, 1.05)
    axes[2].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    return save(fig, path)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``--out PNG [--title T] LABEL=RUN_DIR ...``."""
    ap = argparse.ArgumentParser(prog="python -m policies.jobs.rl.curves", description=__doc__)
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--title", default="", help="figure title")
    ap.add_argument("runs", nargs="+", help="LABEL=RUN_DIR of safeshield train runs")
    args = ap.parse_args(argv)
    runs = {}
    for item in args.runs:
        label, sep, run = item.partition("=")
        if not sep:
            ap.error(f"{item!r}: expected LABEL=RUN_DIR")
        runs[label] = run
    print(learning_curves(runs, args.out, args.title))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
