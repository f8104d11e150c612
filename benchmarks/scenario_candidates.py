"""Which shared recording makes a co-worker *beside* the letter, and where to place it.

For each candidate (the shared Vicon and BVH files, and DeepMimic clips for comparison) and
each arm: the "working" windows (the wrist slow, 1 s moving-average speed below ``--slow``
m/s, at least 0.15 m in front of the pelvis along the first frame's facing, which the
placement turns toward the robot, and 0.7-1.5 m above the floor, for at least 1.5 s);
a placement that puts the working wrist's mean position in the longest window at ``--target``
(world, m; the human faces the robot, yaw 180 deg, played in place and looping, the floor at
the robot pedestal's -0.45 m, the clip started at the window); and, for that placement, the
distances of the tracked wrist and of the whole body to the letter's plane (x = 0.5 m) and to
the letters' common box, over the working window and over a whole loop.

Prints a markdown table and ONE JSON object as the last line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _timing import emit

from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import HumanMotion, HumanPlacement, place
from safeshield_env.human.stats import motion_stats

REPO = Path(__file__).resolve().parents[1]
#: The S, M and C references' common box (m, world): plane x ~ 0.5, see task/letters.py.
LETTER_BOX = (np.array([0.493, -0.106, 0.308]), np.array([0.504, 0.100, 0.593]))
#: The Panda's workspace box (safeshield_env/sim/robot.py).
WORKSPACE = (np.array([0.36, -0.28, 0.22]), np.array([0.56, 0.28, 0.60]))
FLOOR_Z = -0.45  # configs/env/default.yaml: the robot stands on a 0.45 m pedestal
CLIPS = ("dance_b", "walk")


def forward_offsets(m: HumanMotion, side: str) -> np.ndarray:
    """Per frame, how far (m) the wrist is in front of the pelvis along the first frame's
    facing (+x of the human frame), which the placement turns toward the robot."""
    return m.keypoints[f"{side}_wrist"][:, 0] - m.keypoints["pelvis"][:, 0]


def working_windows(
    m: HumanMotion, side: str, slow: float, min_s: float = 1.5
) -> list[tuple[float, float]]:
    """Time windows in which the wrist works slowly in front of the body."""
    dt = float(np.median(np.diff(m.t)))
    w = m.keypoints[f"{side}_wrist"]
    speed = np.linalg.norm(np.gradient(w, dt, axis=0), axis=1)
    k = max(1, int(round(1.0 / dt)))
    smooth = np.convolve(speed, np.ones(k) / k, mode="same")
    ok = (smooth < slow) & (forward_offsets(m, side) > 0.15) & (w[:, 2] > 0.7) & (w[:, 2] < 1.5)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    wins = [(float(m.t[a]), float(m.t[b - 1])) for a, b in zip(edges[::2], edges[1::2])]
    return [(a, b) for a, b in wins if b - a >= min_s]


def box_distance(p: np.ndarray, box: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Euclidean distance of points ``(..., 3)`` to an axis-aligned box (0 inside)."""
    lo, hi = box
    return np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0), axis=-1)


def placement_for(
    m: HumanMotion, side: str, window: tuple[float, float], target: np.ndarray
) -> HumanPlacement:
    """Yaw 180, in place, looping, started at the window: the window's mean wrist at target."""
    probe = place(m, HumanPlacement(yaw_deg=180.0, arm=side, loop=True, root_motion=False))
    tt = np.linspace(window[0], window[1], 200) - float(m.t[0])
    mean = probe.positions_many(tt)[:, probe.names.index("wrist")].mean(axis=0)
    off = target - mean
    off[2] = FLOOR_Z
    return HumanPlacement(
        offset=(float(off[0]), float(off[1]), float(off[2])),
        yaw_deg=180.0,
        arm=side,
        time_offset=float(window[0] - m.t[0]),
        speed=1.0,
        loop=True,
        root_motion=False,
    )


def _range(d: np.ndarray) -> str:
    return f"{d.min():.2f} / {np.median(d):.2f} / {d.max():.2f}"


def analyse(label: str, m: HumanMotion, slow: float, target: np.ndarray) -> list[dict]:
    """One row per arm that has a working window."""
    rows = []
    for side in ("right", "left"):
        wins = working_windows(m, side, slow)
        if not wins:
            rows.append({"motion": label, "arm": side, "windows": []})
            continue
        best = max(wins, key=lambda w: w[1] - w[0])
        pl = placement_for(m, side, best, target)
        placed = place(m, pl)
        period = placed.period
        tt = np.arange(0.0, period, 0.01)
        pos = placed.positions_many(tt)
        wrist = pos[:, placed.names.index("wrist")]
        body = np.delete(pos, placed.names.index("wrist"), axis=1)
        in_win = tt <= best[1] - best[0]
        stats = motion_stats(placed)
        j = list(stats.keypoints).index("wrist")
        win_grid = (stats.grid >= 0.0) & (stats.grid <= best[1] - best[0])  # env time
        rows.append(
            {
                "motion": label,
                "arm": side,
                "windows": [[round(a, 2), round(b, 2)] for a, b in wins],
                "window": [round(best[0], 2), round(best[1], 2)],
                "placement": {
                    "offset": [round(c, 3) for c in pl.offset],
                    "yaw_deg": pl.yaw_deg,
                    "arm": side,
                    "time_offset": round(pl.time_offset, 2),
                    "speed": pl.speed,
                    "loop": True,
                    "root_motion": False,
                },
                "wrist_speed_window": [
                    float(np.mean(stats.speed[win_grid, j])),
                    float(np.max(stats.speed[win_grid, j])),
                ],
                "wrist_accel_window_max": float(np.max(stats.accel[win_grid, j])),
                "wrist_speed_loop_max": stats.keypoints["wrist"].speed_max,
                "wrist_accel_loop_max": stats.keypoints["wrist"].accel_max,
                "wrist_to_plane_window": _range(wrist[in_win, 0] - 0.5),
                "wrist_to_letter_window": _range(box_distance(wrist[in_win], LETTER_BOX)),
                "wrist_to_letter_loop": _range(box_distance(wrist, LETTER_BOX)),
                "wrist_y_window": [float(wrist[in_win, 1].min()), float(wrist[in_win, 1].max())],
                "wrist_z_window": [float(wrist[in_win, 2].min()), float(wrist[in_win, 2].max())],
                "body_to_letter_loop_min": float(box_distance(body, LETTER_BOX).min()),
                "body_to_workspace_loop_min": float(box_distance(body, WORKSPACE).min()),
                "wrist_in_workspace_window": float(
                    np.mean(box_distance(wrist[in_win], WORKSPACE) == 0.0)
                ),
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--slow", type=float, default=0.5, help="working: wrist speed below (m/s)")
    ap.add_argument(
        "--target", type=float, nargs=3, default=(0.68, 0.22, 0.0),
        help="world point (m) for the working wrist's mean; z is the wrist's own height",
    )  # fmt: skip
    args = ap.parse_args()
    target = np.asarray(args.target, dtype=float)
    mocap = args.data / "mocap"
    cands = [(p.name, load_motion(p)) for p in sorted((mocap / "vicon_csv").glob("*.csv"))]
    cands += [(p.name, load_motion(p)) for p in sorted((mocap / "bvh").glob("*.bvh"))]
    cands += [(f"deepmimic:{c}", load_motion(f"deepmimic:{c}")) for c in CLIPS]
    rows = [r for label, m in cands for r in analyse(label, m, args.slow, target)]
    print(
        "| motion | arm | working windows (s) | placement (offset; time_offset) | wrist speed in "
        "window mean / max | wrist a max window / loop | wrist-plane (m) window min/med/max "
        "| wrist-letter box window | wrist-letter box loop | body-letter box min |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if not r["windows"]:
            print(f"| {r['motion']} | {r['arm']} | none | | | | | | | |")
            continue
        p = r["placement"]
        print(
            f"| {r['motion']} | {r['arm']} | {r['windows']} | {p['offset']}; {p['time_offset']} "
            f"| {r['wrist_speed_window'][0]:.2f} / {r['wrist_speed_window'][1]:.2f} "
            f"| {r['wrist_accel_window_max']:.3g} / {r['wrist_accel_loop_max']:.3g} "
            f"| {r['wrist_to_plane_window']} | {r['wrist_to_letter_window']} "
            f"| {r['wrist_to_letter_loop']} | {r['body_to_letter_loop_min']:.2f} |"
        )
    emit({"rows": rows, "target": target.tolist(), "slow": args.slow})


if __name__ == "__main__":
    main()
