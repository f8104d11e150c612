"""Figures of the experiments (matplotlib, headless Agg backend), written atomically: the demo's
path plot and the paper reproduction's Fig. 5 and distance plots."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from safeshield_env.atomic import atomic_path  # noqa: E402


def save(fig, path: str | Path, dpi: int = 120) -> Path:
    """Save ``fig`` to ``path`` atomically and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def save_image(rgb: np.ndarray, path: str | Path) -> Path:
    """Write an RGB uint8 image ``(H, W, 3)`` as PNG atomically."""
    with atomic_path(path) as tmp:
        plt.imsave(tmp, rgb)
    return Path(path)


def path_figure(
    paths: dict[str, np.ndarray],
    arms: list[np.ndarray] | None = None,
    title: str = "",
):
    """3-D plot of EE paths ``{label: (T, 3)}`` and human arm poses (each ``(3, 3)``:
    shoulder, elbow, wrist) as grey polylines."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    styles = {"reference": dict(color="k", ls=":", lw=2)}
    for label, p in paths.items():
        ax.plot(p[:, 0], p[:, 1], p[:, 2], label=label, **styles.get(label, {}))
    for i, arm in enumerate(arms or []):
        ax.plot(
            arm[:, 0],
            arm[:, 1],
            arm[:, 2],
            "-o",
            color="tab:red",
            alpha=0.25 + 0.5 * i / max(len(arms), 1),
            ms=3,
            label="human arm" if i == 0 else None,
        )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    pts = np.concatenate(list(paths.values()) + [a for a in arms or []])
    c, r = pts.mean(axis=0), 0.5 * float(np.ptp(pts, axis=0).max())
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.legend(loc="upper left")
    return fig


def reproduction_figures(cells: list[dict], out: str | Path) -> list[Path]:
    """Per letter: Fig. 5 (3-D paths of C0-C3 and the human arm at C2's via-point times)
    and the robot-human distance over time with the shield's interventions marked, from the
    cells of :func:`policies.experiments.reproduce.run_cell`; written to ``out``."""
    out = Path(out)
    written = []
    colours = {
        "C0": ("0.5", ":"),
        "C1": ("tab:green", "-"),
        "C2": ("tab:blue", "-"),
        "C3": ("tab:orange", "-"),
    }
    names = {"C0": "grey, dotted", "C1": "green", "C2": "blue", "C3": "orange"}
    for letter in dict.fromkeys(c["letter"] for c in cells):
        mine = {c["condition"]: c for c in cells if c["letter"] == letter and c["seed"] == 0}
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
        paths = []
        for cond in ("C1", "C2", "C3", "C0"):  # C0 last so its dotted line stays visible
            if cond not in mine:
                continue
            p = np.asarray(mine[cond]["ee"])
            paths.append(p)
            col, ls = colours[cond]
            ax.plot(p[:, 0], p[:, 1], p[:, 2], ls, color=col, label=cond, lw=2)
        vias = mine.get("C2", {}).get("via_points", [])
        for i, v in enumerate(vias[:: max(1, len(vias) // 4)]):
            for k, seg in enumerate(v["arm"]):
                s_ = np.asarray(seg)
                ax.plot(
                    *s_.T,
                    "-",
                    color="tab:red",
                    lw=5,
                    alpha=0.35,
                    label="human arm at via-point times" if i == 0 and k == 0 else None,
                )
            for j, (_original, moved) in enumerate(v["points"].values()):
                ax.scatter(
                    *moved,
                    color="tab:cyan",
                    s=14,
                    label="via-points" if i == 0 and j == 0 else None,
                )
        arms = [np.asarray(seg) for v in vias for seg in v["arm"]]
        pts = np.concatenate(paths + arms)
        c, r = pts.mean(axis=0), 0.55 * float(np.ptp(pts, axis=0).max()) + 0.05
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        shown = ", ".join(f"{c} ({names[c]})" for c in colours if c in mine)
        ax.set_title(f"letter {letter}: {shown}")
        ax.legend(loc="upper left", fontsize=8)
        written.append(save(fig, out / f"fig5_{letter}.png"))

        fig, ax = plt.subplots(figsize=(8, 3.5))
        for cond in ("C1", "C2", "C3"):
            c = mine.get(cond)
            if c is None:
                continue
            t, d, iv = np.asarray(c["t"]), np.asarray(c["distance"]), np.asarray(c["intervened"])
            col, _ = colours[cond]
            ax.plot(t, d, color=col, label=f"{cond} distance")
            if iv.any():
                ax.scatter(t[iv], d[iv], color=col, marker="|", s=30, label=f"{cond} intervention")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("robot-human distance [m]")
        ax.set_title(f"letter {letter}: closest distance between robot and human capsules")
        ax.legend(loc="upper right", fontsize=8)
        written.append(save(fig, out / f"distance_{letter}.png"))
    return written
