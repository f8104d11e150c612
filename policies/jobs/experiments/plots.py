"""Figures of the experiments (matplotlib, headless Agg backend), written atomically: the demo's
path plot and the paper reproduction's Fig. 5 and distance plots."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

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


#: Line style of each condition in every figure: colour, line style, width (C0 is the ghost of
#: the undisturbed letter drawn underneath; the three human conditions differ in colour *and*
#: dash pattern, so that overlapping paths and grey-scale prints stay distinguishable).
CONDITION_STYLE: dict[str, dict] = {
    "C0": dict(color="0.55", ls="-", lw=5.0, alpha=0.45),
    "C1": dict(color="tab:green", ls="-", lw=2.0),
    "C2": dict(color="tab:blue", ls=(0, (6, 2)), lw=1.8),
    "C3": dict(color="tab:orange", ls=(0, (1.5, 1.5)), lw=2.2),
}
#: What the conditions are, for legends.
CONDITION_LABEL = {
    "C0": "C0 no human",
    "C1": "C1 shield",
    "C2": "C2 shield + paper via-points",
    "C3": "C3 shield + ours",
}


def letter_plane(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(origin, right, up, normal)`` of the plane a drawn letter lies in, from its path
    ``(T, 3)``: the two directions of largest spread span it (principal axes); ``up`` is the
    world's +z projected into it and ``right = up x normal`` with ``normal`` pointing to +x, so a
    letter in the default plane (y right, z up) reads as drawn."""
    origin = path.mean(axis=0)
    _, _, vt = np.linalg.svd(path - origin, full_matrices=False)
    normal = vt[2] if vt[2] @ np.array([1.0, 0, 0]) >= 0 else -vt[2]
    up = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    if np.linalg.norm(up) < 1e-6:  # a horizontal letter: take world +x as its up
        up = np.array([1.0, 0.0, 0.0]) - normal[0] * normal
    up /= np.linalg.norm(up)
    right = np.cross(up, normal)
    return origin, right, up, normal


def _project(points: np.ndarray, frame, axes: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    origin, *basis = frame
    uvw = (np.asarray(points, float) - origin) @ np.stack(basis).T
    return uvw[..., axes[0]], uvw[..., axes[1]]


def _mark_shield(ax, xy: tuple[np.ndarray, ...], cell: dict, colour: str) -> None:
    """Small crosses on every step the shield substituted, a large octagon where it brought the
    robot to rest (a safety stop)."""
    for key, style in (
        ("intervened", dict(marker="x", color=colour, ms=5, mew=1.2)),
        ("stopped", dict(marker="8", mfc="none", mec="tab:red", ms=14, mew=2.2)),
    ):
        mask = np.asarray(cell.get(key, []), bool)
        if mask.any():
            k = np.flatnonzero(mask) + 1  # ee[k + 1] is the state after step k
            ax.plot(*(c[k] for c in xy), ls="none", **style)


def _fig5(mine: dict[str, dict], letter: str):
    """Fig. 5 of one letter: front view (the letter plane), side view (depth against height) and
    a 3-D view; intervention steps marked on each path, the human arm and the via-points of the
    replanning condition at a few instants."""
    conds = [c for c in CONDITION_STYLE if c in mine]
    paths = {c: np.asarray(mine[c]["ee"], dtype=float) for c in conds}
    frame = letter_plane(paths.get("C0", next(iter(paths.values()))))
    fig = plt.figure(figsize=(16, 5.8), layout="constrained")
    front = fig.add_subplot(1, 3, 1)
    side = fig.add_subplot(1, 3, 2)
    ax3 = fig.add_subplot(1, 3, 3, projection="3d")
    via_cond = next((c for c in ("C2", "C3") if mine.get(c, {}).get("via_points")), None)
    vias = mine[via_cond]["via_points"] if via_cond else []
    shown = vias[:: max(1, len(vias) // 4)]
    pts = np.concatenate(list(paths.values()))
    for ax, axes in ((front, (0, 1)), (side, (2, 1))):
        for c in conds:
            u, v = _project(paths[c], frame, axes)
            ax.plot(u, v, **CONDITION_STYLE[c])
            _mark_shield(ax, (u, v), mine[c], CONDITION_STYLE[c]["color"])
        for vp in shown:
            for seg in vp["arm"]:
                ax.plot(*_project(np.asarray(seg), frame, axes), "-", color="tab:red", lw=5,
                        alpha=0.2, solid_capstyle="round")  # fmt: skip
            for orig, moved in vp["points"].values():
                (ou, mu), (ov, mv) = _project(np.array([orig, moved]), frame, axes)
                arrow = dict(arrowstyle="->", color="tab:purple", lw=0.9, alpha=0.7)
                ax.annotate("", (mu, mv), (ou, ov), arrowprops=arrow)
                ax.plot(mu, mv, "D", color="tab:purple", ms=4)
        # the view is the robot's paths (with a margin): far via-points and the arm may leave it
        u, v = _project(pts, frame, axes)
        pad = 0.15 * max(np.ptp(u), np.ptp(v)) + 0.02
        ax.set_xlim(u.min() - pad, u.max() + pad)
        ax.set_ylim(v.min() - pad, v.max() + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    front.set_xlabel("right in the letter plane [m]")
    front.set_ylabel("up in the letter plane [m]")
    side.set_xlabel("depth, away from the robot [m]")
    side.set_ylabel("up in the letter plane [m]")
    front.set_title("front view (the letter plane)")
    side.set_title("side view (detours out of the plane)")
    for c in conds:
        p = paths[c]
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], **CONDITION_STYLE[c])
        _mark_shield(ax3, tuple(p.T), mine[c], CONDITION_STYLE[c]["color"])
    for vp in shown:
        for seg in vp["arm"]:
            ax3.plot(*np.asarray(seg).T, "-", color="tab:red", lw=4, alpha=0.25)
    ctr, r = pts.mean(axis=0), 0.6 * float(np.ptp(pts, axis=0).max()) + 0.03
    ax3.set_xlim(ctr[0] - r, ctr[0] + r)
    ax3.set_ylim(ctr[1] - r, ctr[1] + r)
    ax3.set_zlim(ctr[2] - r, ctr[2] + r)
    ax3.view_init(elev=18, azim=-145)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("3-D view (world frame)")
    handles = [Line2D([], [], label=CONDITION_LABEL[c], **CONDITION_STYLE[c]) for c in conds]
    handles += [
        Line2D([], [], ls="none", marker="x", color="k", label="shield intervened (a step)"),
        Line2D([], [], ls="none", marker="8", mfc="none", mec="tab:red", ms=12, mew=2,
               label="safety stop (robot brought to rest)"),
    ]  # fmt: skip
    if shown:
        arm_label = f"human arm at {via_cond}'s via-point times"
        via_label = f"{via_cond} via-point (arrow: from the plan)"
        handles += [
            Line2D([], [], color="tab:red", lw=5, alpha=0.3, label=arm_label),
            Line2D([], [], color="tab:purple", marker="D", ms=4, label=via_label),
        ]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    seed = next(iter(mine.values()))["seed"]
    fig.suptitle(f"Fig. 5, letter {letter}: end-effector paths (seed {seed})")
    return fig


def _distance_figure(mine: dict[str, dict], letter: str):
    """Robot-human distance over time per condition from 0, the zero line, and one row of
    intervention ticks per condition under the axis."""
    conds = [c for c in ("C1", "C2", "C3") if c in mine]
    fig, (ax, ticks) = plt.subplots(
        2, 1, figsize=(9, 4.8), sharex=True, height_ratios=[4, 1], layout="constrained"
    )
    top = 0.0
    for c in conds:
        t = np.asarray(mine[c]["t"], dtype=float)
        d = np.asarray(mine[c]["distance"], dtype=float)  # null (no human) -> NaN
        ax.plot(t, d, label=CONDITION_LABEL[c], **{**CONDITION_STYLE[c], "alpha": 1.0})
        if np.isfinite(d).any():
            top = max(top, float(np.nanmax(d)))
    ax.axhline(0.0, color="k", lw=1.2)
    ax.text(0.0, 0.0, " contact", va="bottom", ha="left", fontsize=8)
    ax.set_ylim(-0.02, 1.1 * top + 0.05)
    ax.set_ylabel("robot-human distance [m]")
    ax.set_title(f"letter {letter}: closest distance between robot and human capsules")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    for row, c in enumerate(conds):
        t = np.asarray(mine[c]["t"], dtype=float)
        iv = np.asarray(mine[c]["intervened"], bool)
        col = CONDITION_STYLE[c]["color"]
        ticks.vlines(t[iv], row - 0.4, row + 0.4, color=col, lw=1.0)
        ticks.text(t[-1] if len(t) else 0, row, f" {int(iv.sum())}", va="center", fontsize=8)
    ticks.set_yticks(range(len(conds)), conds)
    ticks.set_ylim(-0.6, len(conds) - 0.4)
    ticks.invert_yaxis()
    ticks.set_xlabel("time [s]")
    ticks.set_title("steps the shield intervened (count at the right)", fontsize=9, loc="left")
    ticks.grid(axis="x", alpha=0.3)
    return fig


def reproduction_figures(cells: list[dict], out: str | Path) -> list[Path]:
    """Per letter, from the cells of [`policies.jobs.experiments.reproduce.run_cell`][] (its
    lowest seed):
    ``fig5_<L>.png`` (the paths of C0-C3 in the letter plane, from the side and in 3-D, with
    the shield's interventions, the human arm and the via-points) and ``distance_<L>.png``
    (robot-human distance over time with the interventions); written to ``out``."""
    out = Path(out)
    written = []
    for letter in dict.fromkeys(c["letter"] for c in cells):
        seed = min(c["seed"] for c in cells if c["letter"] == letter)
        mine = {c["condition"]: c for c in cells if c["letter"] == letter and c["seed"] == seed}
        written.append(save(_fig5(mine, letter), out / f"fig5_{letter}.png"))
        if any(c in mine for c in ("C1", "C2", "C3")):
            written.append(save(_distance_figure(mine, letter), out / f"distance_{letter}.png"))
    return written
