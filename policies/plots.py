"""Figures (matplotlib, headless Agg backend), written atomically."""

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
