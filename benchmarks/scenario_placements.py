"""Placements of the scenarios' bodies (configs/scenarios/*.yaml): for each recorded body, the
offset of its human frame that puts a keypoint's mean position (over the clip, played in place
and looped) at a target point in the world's x-y plane (the floor stays at the robot pedestal's
-0.45 m).

``reaching`` and ``two_people`` put the tracked shoulder 0.39 m behind the wrist targets' centre
plane (x = 0.97 m facing the robot, or at (0.60, 0.70) m for the person at the robot's side);
``placed`` puts the tracked wrist 0.18 m in front of the letter plane (x = 0.68 m), as
``configs/experiments/coworker_*.yaml`` place the shared recordings.

Prints ONE JSON object: ``{scenario: [{motion, arm, speed, yaw_deg, keypoint, offset}]}``.
"""

from __future__ import annotations

import json

from safeshield_env.human.loaders import load_motion
from safeshield_env.human.motion import HumanPlacement, place

FLOOR_Z = -0.45
#: (scenario, motion, arm, speed, yaw_deg, keypoint, target x, target y)
CASES = (
    ("reaching", "embedded:cmu_62_07", "left", 1.0, 180.0, "shoulder", 0.97, 0.10),
    ("reaching", "deepmimic:walk", "right", 0.5, 180.0, "shoulder", 0.97, 0.10),
    ("reaching", "embedded:cmu_62_07", "right", 1.0, 180.0, "shoulder", 0.97, 0.10),
    ("reaching", "deepmimic:dance_b", "right", 0.5, 180.0, "shoulder", 0.97, 0.10),
    ("side", "embedded:cmu_62_07", "right", 1.0, 270.0, "shoulder", 0.60, 0.70),
    ("side", "embedded:cmu_62_07", "left", 1.0, 270.0, "shoulder", 0.60, 0.70),
    ("side", "deepmimic:dance_b", "left", 0.5, 270.0, "shoulder", 0.60, 0.70),
    ("placed", "embedded:cmu_62_07", "left", 1.0, 180.0, "wrist", 0.68, 0.0),
    ("placed", "embedded:cmu_62_07", "right", 1.0, 180.0, "wrist", 0.68, 0.0),
    ("placed", "deepmimic:dance_b", "right", 0.5, 180.0, "wrist", 0.68, 0.0),
    ("placed", "deepmimic:punch", "right", 0.35, 180.0, "wrist", 0.68, 0.0),
)


def main() -> None:
    out: dict[str, list] = {}
    for scen, spec, arm, speed, yaw, key, tx, ty in CASES:
        raw = load_motion(spec)
        probe = HumanPlacement(
            offset=(0.0, 0.0, FLOOR_Z), yaw_deg=yaw, arm=arm, speed=speed, root_motion=False
        )
        mean = place(raw, probe).keypoints[key].mean(axis=0)
        offset = [round(tx - float(mean[0]), 3), round(ty - float(mean[1]), 3), FLOOR_Z]
        out.setdefault(scen, []).append(
            {
                "motion": spec,
                "arm": arm,
                "speed": speed,
                "yaw_deg": yaw,
                "keypoint": key,
                "offset": offset,
            }
        )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
