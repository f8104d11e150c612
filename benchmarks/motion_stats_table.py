"""Speed and acceleration of every shared motion against the paper's and SaRA's human bounds.

Regenerates ``/work/notes/motion_stats.md``::

    python benchmarks/motion_stats_table.py --data ../shared/data --out motion_stats.md

Motions: the shared Vicon CSVs (human-robot-gym's recordings, 100 Hz) and CMU BVH files
(120 Hz), cleaned as the env cleans them by default (glitch rejection, 8 Hz zero-phase
low-pass), and the 15 DeepMimic clips of the pybullet wheel. Each is measured as played with a
placement of speed 1.0 that keeps the root motion and does not loop (the recorded motion
itself); a column gives the largest acceleration when it is looped in place instead (the 0.5 s
blend back to the first frame, and the pelvis travel removed), and the punch is measured also
as ``configs/env/default.yaml`` plays it (speed 0.9, looping, in place). Sections: the presets
and their sources, what the cleaning changed per file (raw vs cleaned, rejected samples), the
evidence for the cutoff, a summary verdict per motion and preset, and the per-keypoint tables.

Prints the markdown (or writes it to ``--out``) and ONE JSON object as the last line of stdout:
``{"motions": n, "fit": {"paper": [...], "sara": [...]}, "rejected": {file: samples}}``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _timing import emit

from safeshield_env.human.loaders import DEEPMIMIC_CLIPS, load_motion, load_motion_with_report
from safeshield_env.human.loaders.cleaning import HumanFilterConfig, lowpass, residual_cutoff
from safeshield_env.human.motion import HumanMotion, HumanPlacement, place
from safeshield_env.human.stats import (
    BoundCheck,
    MotionStats,
    check_bounds,
    format_stats,
    keypoint_class,
    motion_stats,
)

REPO = Path(__file__).resolve().parents[1]

#: Paper Table I (reachable occupancy): hand 189, elbow 163 m/s^2; the paper gives no other
#: figure, the shield uses the elbow's for shoulder, trunk and head; no speed bound.
PAPER = {
    "hand": {"a_max": 189.0},
    "elbow": {"a_max": 163.0},
    "shoulder": {"a_max": 163.0},
    "trunk": {"a_max": 163.0},
    "head": {"a_max": 163.0},
}
#: sara-shield ``safety_shield/config/mujoco_mocap.yaml`` (JakobThumm/sara-shield, commit
#: 14d98b9; the config human-robot-gym's MuJoCo humans use): joint_v_max 2 m/s for every
#: joint; joint_a_max 50 m/s^2 for shoulders, elbows, wrists and hands, 20 for the pelvis
#: ("Torso"), 25 for the neck and head.
SARA = {
    "hand": {"v_max": 2.0, "a_max": 50.0},
    "elbow": {"v_max": 2.0, "a_max": 50.0},
    "shoulder": {"v_max": 2.0, "a_max": 50.0},
    "pelvis": {"v_max": 2.0, "a_max": 20.0},
    "neck": {"v_max": 2.0, "a_max": 25.0},
    "head": {"v_max": 2.0, "a_max": 25.0},
}
PRESETS = {"paper": PAPER, "sara": SARA}
CUTOFFS = (6.0, 8.0, 10.0, 12.0, 15.0)


def recorded_files(data: Path) -> list[Path]:
    """The shared Vicon and BVH files."""
    mocap = data / "mocap"
    return sorted((mocap / "vicon_csv").glob("*.csv")) + sorted((mocap / "bvh").glob("*.bvh"))


#: The recorded motion itself: speed 1.0, root motion kept, no loop.
AS_RECORDED = HumanPlacement(speed=1.0, loop=False, root_motion=True)
#: Looped in place, as the env plays its default human (at speed 1.0).
LOOPED = HumanPlacement(speed=1.0, loop=True, root_motion=False)
#: ``configs/env/default.yaml``'s punch.
ENV_DEFAULT_PUNCH = HumanPlacement(speed=0.9, loop=True, root_motion=False)


def _f(x: float) -> str:
    return f"{x:.3g}"


def cleaning_section(path: Path) -> tuple[list[str], int]:
    """Raw vs cleaned acceleration and speed of one recorded file, as recorded (not looped)."""
    raw = load_motion(path, cleaning=None)
    clean, report = load_motion_with_report(path)
    assert report is not None
    a, b = motion_stats(raw), motion_stats(clean)
    q = f"p{a.quantile:g}"
    lines = [
        f"**{path.name}** ({1 / (raw.t[1] - raw.t[0]):.0f} Hz, {raw.duration:.1f} s): "
        f"{report.total_rejected} samples rejected as glitches, {report.total_trimmed} filled "
        "next to lost samples",
        "",
        f"| keypoint | jumps | rejected | next to lost | a max raw -> clean "
        f"| a {q} raw -> clean | v max raw -> clean | v {q} raw -> clean |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n in raw.names:
        x, y = a.keypoints[n], b.keypoints[n]
        lines.append(
            f"| {n} | {report.glitches.get(n, 0)} | {report.rejected.get(n, 0)} "
            f"| {report.trimmed.get(n, 0)} "
            f"| {_f(x.accel_max)} -> {_f(y.accel_max)} | {_f(x.accel_q)} -> {_f(y.accel_q)} "
            f"| {_f(x.speed_max)} -> {_f(y.speed_max)} | {_f(x.speed_q)} -> {_f(y.speed_q)} |"
        )
    return lines, report.total_rejected


def cutoff_section(paths: list[Path]) -> list[str]:
    """Winter's residual cutoff per keypoint, and the peak acceleration against the cutoff."""
    head = " | ".join(f"{c:g} Hz" for c in CUTOFFS)
    out = [
        "| file | residual cutoff (Hz) per keypoint: min / median / max | wrist, elbow |",
        "|---|---|---|",
    ]
    sens = [
        f"| file | keypoint | a max at {head} |",
        "|---|---|" + "---|" * len(CUTOFFS),
    ]
    no_lowpass = HumanFilterConfig(cutoff_hz=None)
    for path in paths:
        m = load_motion(path, cleaning=no_lowpass)
        fs = 1.0 / float(m.t[1] - m.t[0])
        cut = {n: residual_cutoff(m.keypoints[n], fs)[0] for n in m.names}
        limbs = [cut[n] for n in m.names if keypoint_class(n) in ("hand", "elbow")]
        vals = np.array(list(cut.values()))
        out.append(
            f"| {path.name} | {np.nanmin(vals):.1f} / {np.nanmedian(vals):.1f} / "
            f"{np.nanmax(vals):.1f} | {', '.join(f'{c:.1f}' for c in limbs)} |"
        )
        for n in ("left_wrist", "right_wrist"):
            peaks = []
            for c in CUTOFFS:
                lp = HumanMotion(m.t, {n: lowpass(m.keypoints[n], fs, c)})
                peaks.append(_f(motion_stats(lp).keypoints[n].accel_max))
            sens.append(f"| {path.name} | {n} | " + " | ".join(peaks) + " |")
    return out + [""] + sens


def summarize(
    label: str, stats: MotionStats, looped: MotionStats | None, checks: list[BoundCheck]
) -> str:
    """One summary row: worst speed and acceleration per class, looped peak, verdicts."""
    cells = [label]
    for cls in ("hand", "elbow", "shoulder", "trunk", "head"):
        ks = [k for n, k in stats.keypoints.items() if keypoint_class(n) == cls]
        if not ks:
            cells.append("-")
            continue
        v = max(k.speed_max for k in ks)
        a = max(k.accel_max for k in ks)
        cells.append(f"{v:.2g} / {a:.3g}")
    if looped is None:
        cells.append("-")
    else:
        worst = max(looped.keypoints.values(), key=lambda k: k.accel_max)
        cells.append(f"{_f(worst.accel_max)} ({worst.name})")
    for c in checks:
        if c.ok:
            cells.append("fits")
        else:
            worst = max(c.exceedances, key=lambda e: e.ratio)
            n = len({e.keypoint for e in c.exceedances})
            cells.append(
                f"{n} keypoint(s); worst {worst.keypoint} {worst.quantity[0]} {worst.ratio:.2f}x"
            )
    return "| " + " | ".join(cells) + " |"


def motions(data: Path) -> list[tuple[str, HumanMotion, HumanPlacement]]:
    """(label, canonical motion, placement) of every row of the table."""
    out = [(p.name, load_motion(p), AS_RECORDED) for p in recorded_files(data)]
    for clip in DEEPMIMIC_CLIPS:
        spec = f"deepmimic:{clip}"
        out.append((spec, load_motion(spec), AS_RECORDED))
        if clip == "punch":
            out.append((f"{spec} as the env default plays it", out[-1][1], ENV_DEFAULT_PUNCH))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--out", type=Path, default=None, help="write the markdown here")
    args = ap.parse_args()
    files = recorded_files(args.data)

    md = [
        "# Motion statistics of the shared motions",
        "",
        "Generated by `benchmarks/motion_stats_table.py` (speed m/s, acceleration m/s^2, of the "
        "trajectory as the env plays it back: the cubic spline through the samples).",
        "",
        "## Presets",
        "",
        "- **paper** (Table I, reachable occupancy): a_max hand 189, elbow 163; the paper gives "
        "no other figure, the shield uses the elbow's 163 for shoulder, trunk and head; no speed "
        "bound.",
        "- **sara**: sara-shield `safety_shield/config/mujoco_mocap.yaml` (commit 14d98b9, the "
        "human model of human-robot-gym's MuJoCo humans): `joint_v_max` 2 m/s for every joint; "
        "`joint_a_max` 50 for shoulders, elbows, wrists and hands, 20 for the pelvis "
        "(`Torso`), 25 for neck and head; `use_combined_model: true`; thicknesses (DIN "
        "33402-2:2020-12, 95th percentiles): hand 0.206 (hand length), lower arm 0.132 (lower "
        "leg diameter: the standard has no forearm figure), upper arm 0.2 (upper leg), torso "
        "and head 0.434 (shoulder width); `measurement_error_pos` 0.0, "
        "`measurement_error_vel` 0.1.",
        "",
        "## Cleaning of the recorded files (as recorded, not looped)",
        "",
    ]
    rejected = {}
    for path in files:
        lines, n = cleaning_section(path)
        rejected[path.name] = n
        md += lines + [""]
    md += [
        "## Cutoff",
        "",
        "Winter's residual analysis per keypoint (after glitch rejection), and the wrists' "
        "peak acceleration for several cutoffs:",
        "",
    ]
    md += cutoff_section(files) + [""]

    checks_all: dict[str, dict[str, BoundCheck]] = {}
    tables, summary = [], []
    for label, motion, where in motions(args.data):
        stats = motion_stats(place(motion, where))
        looped = motion_stats(place(motion, LOOPED)) if where is AS_RECORDED else None
        checks = [check_bounds(stats, b, name) for name, b in PRESETS.items()]
        checks_all[label] = {c.name: c for c in checks}
        summary.append(summarize(label, stats, looped, checks))
        how = (
            "as recorded: speed 1, root motion, no loop"
            if where is AS_RECORDED
            else f"speed {where.speed:g}, looping, in place"
        )
        tables += [f"### {label} ({how})", ""]
        tables += [format_stats(stats, checks, "markdown"), ""]
    md += [
        "## Summary",
        "",
        "As recorded (speed 1.0, root motion kept, not looped) unless noted. Per class: largest "
        "speed / acceleration over its keypoints (both arms). 'looped in place': the largest "
        "acceleration (and its keypoint) when the motion is played looping with the pelvis "
        "travel removed, as the env plays its default human; the 0.5 s blend from the last "
        "frame back to the first adds to it. Verdicts: the tracked-arm names are `shoulder`, "
        "`elbow`, `wrist` (right arm), the other arm's `other_*`.",
        "",
        "| motion | hand | elbow | shoulder | trunk | head | looped in place: a max | paper "
        "| sara |",
        "|---|---|---|---|---|---|---|---|---|",
        *summary,
        "",
        *(
            f"- within **{name}** on every keypoint: "
            + (", ".join(m for m, c in checks_all.items() if c[name].ok) or "none")
            for name in PRESETS
        ),
        "",
        "## Per keypoint",
        "",
        *tables,
    ]
    text = "\n".join(md) + "\n"
    if args.out is not None:
        args.out.write_text(text)
    else:
        print(text)
    emit(
        {
            "motions": len(checks_all),
            "fit": {p: sorted(m for m, c in checks_all.items() if c[p].ok) for p in PRESETS},
            "rejected": rejected,
        }
    )


if __name__ == "__main__":
    main()
