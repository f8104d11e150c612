"""Is ``robot.control: dynamic`` usable beside a person? Kinematic vs dynamic control of the
same shielded task, the figures behind the choice of the v1 ids' default control.

``SafeShield/DrawLetterShielded-v1`` (letter ``--letter``, default M) with the ``reaching``
scenario's ``test`` pool, the default shield, a PD tracker of the letter's reference
(``policies.scripted.TrackingController``), reset seeds ``--seed`` .. ``--seed + episodes -
1``, at most ``--steps`` control steps (600: 10 s) per episode. Per robot and control mode:

``verified``
    control steps the shield verified (``info["shield"]["verified"]``), summed;
``completions``
    episodes ending in success (``info["is_success"]``);
``mean_time_s``
    mean completion time, a failure counted at ``steps / 60`` s;
``contacts``
    control steps with a contact while moving (``info["cost"]``), summed;
``bound_exceeded``
    control steps whose tracking check failed (``info["tracking_bound_exceeded"]``).

``--bound ROBOT=M`` and ``--settle ROBOT=S`` pass a tracking bound and settle time for a
robot's dynamic runs explicitly (``RobotConfig(tracking_bound=..., settle_time=...)``, e.g. a
new measurement of ``benchmarks/tracking_bound.py``); unset, the robot's ``DYNAMIC_TRACKING``
figures apply. Last line: one JSON object.

Measured (M, 10 episodes, seed 50000, 600 steps; dynamic with the figures of the ramped
reference stopping on the path, ``benchmarks/tracking_bound.py --episodes 100 --steps 600
--seed 1``; ``--bound panda=0.034 iiwa=0.0023 --settle panda=0.038 iiwa=0.013``):

=========================  ========  ===========  ===========  ========  ==============
robot, control             verified  completions  mean time s  contacts  bound exceeded
=========================  ========  ===========  ===========  ========  ==============
Panda, kinematic           1635      7            7.64         0         0
Panda, dynamic             927       2            9.49         0         0
iiwa, kinematic            1558      7            7.76         0         0
iiwa, dynamic              1335      7            7.79         0         0
=========================  ========  ===========  ===========  ========  ==============

With the stop planned from the arm's measured state (``SimRobot._stop_at_end``, ``_stop``;
``benchmarks/tracking_bound.py`` then: Panda link max 0.0221 m, settle max 0.0125 s, iiwa
0.0015 m, settle 0; proposed 1.5x, ``--bound panda=0.034 iiwa=0.0023 --settle panda=0.019
iiwa=0.0042``, the iiwa's one physics step as a floor over its measured 0):

=========================  ========  ===========  ===========  ========  ==============
robot, control             verified  completions  mean time s  contacts  bound exceeded
=========================  ========  ===========  ===========  ========  ==============
Panda, kinematic           1635      7            7.64         0         0
Panda, dynamic             1125      3            8.82         0         0
iiwa, kinematic            1558      7            7.76         0         0
iiwa, dynamic              1461      7            7.76         0         0
=========================  ========  ===========  ===========  ========  ==============

Panda dynamic at other figures (verified / completions): bound 0.034 m with settle 0: 1368 /
7; 0.0125 s (the measured, no margin): 1160 / 4; 0.015 s: 1112 / 4; bound 0.005 m with settle
0.019 s: 1285 / 5, 0.015 s: 1362 / 6, 0: 1585 / 7 (none flagged). Any settle interval costs
the Panda beside a reaching person, and more the larger the bound; the iiwa at settle 0: 1526
/ 7.

What costs the Panda is the shield's settle interval more than the bound: kinematic control
with the dynamic figures put into the shield by hand does as the dynamic arm does (Panda,
completions: 5 mm and 0.044 s: 3; 5 mm, no settle time: 7; 0 m and 0.044 s: 3; 5 mm and
0.025 s: 4; 0 m and 0.015 s: 7).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

try:
    import _timing
except ImportError:  # run as a module from the repo root
    from benchmarks import _timing


def _pairs(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        out[name] = float(value)
    return out


def run(robot: str, control: str, args: argparse.Namespace) -> dict:
    import gymnasium as gym

    import safeshield_env  # noqa: F401
    from policies.scripted import TrackingController

    rcfg: dict = {"name": robot, "control": control}
    if control == "dynamic":
        if robot in args.bound:
            rcfg["tracking_bound"] = args.bound[robot]
        if robot in args.settle:
            rcfg["settle_time"] = args.settle[robot]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(
            "SafeShield/DrawLetterShielded-v1",
            letter=args.letter,
            scenario="reaching",
            scenario_pool="test",
            robot=rcfg,
        )
    policy = TrackingController(env.unwrapped.cfg.robot.a_max)
    verified = completions = contacts = exceeded = steps = 0
    times = []
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ep in range(args.episodes):
            obs, info = env.reset(seed=args.seed + ep)
            done_at = None
            for t in range(args.steps):
                obs, _, term, trunc, info = env.step(policy(obs))
                steps += 1
                verified += bool(info["shield"]["verified"])
                contacts += int(info["cost"] > 0)
                exceeded += bool(info["tracking_bound_exceeded"])
                if info["is_success"]:
                    done_at = (t + 1) / 60.0
                    break
                if term or trunc:
                    break
            completions += done_at is not None
            times.append(args.steps / 60.0 if done_at is None else done_at)
    wall = time.perf_counter() - t0
    tracking = env.unwrapped.cfg.robot.tracking()
    env.close()
    return {
        "robot": robot,
        "control": control,
        "tracking_bound_m": tracking[0],
        "settle_time_s": tracking[1],
        "episodes": args.episodes,
        "steps": steps,
        "verified": verified,
        "completions": completions,
        "mean_time_s": float(np.mean(times)),
        "contacts": contacts,
        "bound_exceeded": exceeded,
        "wall_s": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--robots", nargs="+", default=["panda", "iiwa"])
    ap.add_argument("--controls", nargs="+", default=["kinematic", "dynamic"])
    ap.add_argument("--letter", default="M")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=50000)
    ap.add_argument("--steps", type=int, default=600, help="control steps per episode at most")
    ap.add_argument("--bound", nargs="*", default=[], help="ROBOT=M: dynamic tracking bound")
    ap.add_argument("--settle", nargs="*", default=[], help="ROBOT=S: dynamic settle time")
    args = ap.parse_args()
    args.bound, args.settle = _pairs(args.bound), _pairs(args.settle)
    out = {
        f"{robot}/{control}": run(robot, control, args)
        for robot in args.robots
        for control in args.controls
    }
    _timing.emit(out)


if __name__ == "__main__":
    main()
