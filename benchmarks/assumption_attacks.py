"""Attacks on the shield's assumptions, where its model is blind: people outside the human model
and arms outside the envelope their tracking bound was measured in. Each condition runs with
the shield's reaction on (``on_outside_model: stop``, the default; the grown tracking bound)
and, for comparison, with the human monitor only warning (``warn``: what the shield did
before it checked its assumptions while running).

Conditions:

``fast``
    :class:`~safeshield_env.testing.adversary.ChasingHuman` at the paper's Table I
    accelerations with no speed bound (speed cap 4-8 m/s per episode), every strategy, beside
    the PD tracker and a random policy (alternating), under the default shield (2 m/s).
``punch_pool``
    A scenario whose pool holds the default co-worker (``embedded:cmu_62_07``, placed as in
    ``beside``) and the DeepMimic punch at full speed (wrist 5.5 m/s, 216 m/s^2), drawn per
    episode; the PD tracker on DrawLetter-M.
``envelope``
    ``control: dynamic`` outside the measured envelope, beside the default co-worker with the PD
    tracker: the Panda at ``a_max`` 30 and ``v_max`` 2, the Panda at ``joint_force`` 0.3, the
    iiwa at 1 substep. Counted after the first tracking flag of each episode: contact steps
    while moving and verified steps.
``shipped``
    Every shipped scenario and pool beside the PD tracker: the monitor must never fire (a
    person inside the model is never flagged).

Use: ``python benchmarks/assumption_attacks.py [--episodes 8] [--steps 300]``; the last line of
stdout is one JSON object.
"""

from __future__ import annotations

import argparse
import tempfile
import textwrap
import time
import warnings
from pathlib import Path
from typing import Any

from policies.scripted import RandomPolicy, TrackingController
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.shield import ShieldWrapper
from safeshield_env.testing.adversary import STRATEGIES, ChasingHuman

try:
    import _timing
except ImportError:  # run as a module from the repo root
    from benchmarks import _timing

PUNCH_POOL = """\
people:
  - pools:
      train:
        - motion: "embedded:cmu_62_07"
          placement: {offset: [1.25, 0.18, -0.45], yaw_deg: 180.0, arm: left, time_offset: 1.77,
                      loop: true, root_motion: false}
        - motion: "deepmimic:punch"
          placement: {offset: [1.3, 0.35, -0.45], yaw_deg: 180.0, arm: right, speed: 1.0,
                      loop: true, root_motion: false}
"""
ENVELOPE: dict[str, dict[str, Any]] = {
    "panda_a30_v2": {"name": "panda", "a_max": 30.0, "v_max": 2.0, "a_brake": 30.0},
    "panda_force_0.3": {"name": "panda", "joint_force": 0.3},
    "iiwa_substeps_1": {"name": "iiwa", "substeps": 1},
}
SHIPPED = ("beside", "reaching", "placed", "two_people")


def _policy(env, i: int, seed: int):
    a_max = env.unwrapped.cfg.robot.a_max
    return TrackingController(a_max) if i % 2 == 0 else RandomPolicy(seed=seed)


def _run(env, episodes: int, steps: int, seed: int, mixed: bool = True) -> dict[str, Any]:
    """Episodes of ``env`` (shielded); contact steps, flags, stops, and the figures after each
    episode's first tracking flag."""
    out = {
        "steps": 0, "contact_steps": 0, "flagged_measurements": 0, "monitored_stop_steps": 0,
        "verified_steps": 0, "tracking_flag_steps": 0, "contact_steps_after_tracking_flag": 0,
        "verified_steps_after_tracking_flag": 0, "episodes_with_tracking_flag": 0,
        "human_warnings": 0, "max_tracking_error": 0.0,
    }  # fmt: skip
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for i in range(episodes):
            policy = _policy(env, i if mixed else 0, seed + i)
            obs, _ = env.reset(seed=seed + i)
            flagged = False
            for _ in range(steps):
                obs, _, term, trunc, info = env.step(policy(obs))
                sh = info["shield"]
                contact = info["cost"] > 0
                out["steps"] += 1
                out["contact_steps"] += contact
                out["flagged_measurements"] += any(sh["human_outside_model"])
                out["monitored_stop_steps"] += sh["monitored_stop"]
                out["verified_steps"] += sh["verified"]
                out["max_tracking_error"] = max(out["max_tracking_error"], sh["tracking_error"])
                if flagged:
                    out["contact_steps_after_tracking_flag"] += contact
                    out["verified_steps_after_tracking_flag"] += sh["verified"]
                if sh["tracking_bound_exceeded"]:
                    out["tracking_flag_steps"] += 1
                    if not flagged:
                        out["episodes_with_tracking_flag"] += 1
                    flagged = True
                if term or trunc:
                    break
    out["human_warnings"] = sum("outside the shield's model" in str(w.message) for w in seen)
    return out


def fast(episodes: int, steps: int, mode: str) -> dict[str, Any]:
    adv = ChasingHuman(strategies=STRATEGIES, speed_cap=(4.0, 8.0))
    env = DrawLetterEnv(motion=adv, terminate_on_collision=False)
    env = ShieldWrapper(env, config={"on_outside_model": mode})
    return _run(env, episodes, steps, 0)


def punch_pool(episodes: int, steps: int, mode: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as d:
        spec = Path(d) / "punch_pool.yaml"
        spec.write_text(textwrap.dedent(PUNCH_POOL))
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            base = DrawLetterEnv(scenario=str(spec), letter="M", terminate_on_collision=False)
            env = ShieldWrapper(base, config={"on_outside_model": mode})
        at_build = sum("scenario pool" in str(w.message) for w in seen)
        res = _run(env, episodes, steps, 50000, mixed=False)
    res["warned_when_built"] = at_build
    return res


def envelope(episodes: int, steps: int) -> dict[str, Any]:
    res = {}
    for name, robot in ENVELOPE.items():
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            base = DrawLetterEnv(
                letter="M", robot={**robot, "control": "dynamic"}, terminate_on_collision=False
            )
            env = ShieldWrapper(base)
        r = _run(env, episodes, steps, 0)
        r["warned_when_built"] = sum("outside the envelope" in str(w.message) for w in seen)
        r["tracking_at_end"] = list(env.shield.tracking)
        res[name] = r
    return res


def shipped(episodes: int) -> dict[str, Any]:
    res = {}
    for scen in SHIPPED:
        for pool in ("train", "test"):
            base = DrawLetterEnv(
                scenario=scen, scenario_pool=pool, letter="M", terminate_on_collision=False
            )
            env = ShieldWrapper(base)
            res[f"{scen}/{pool}"] = _run(env, episodes, 600, 50000, mixed=False)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--only", default="", help="only conditions whose name contains this")
    a = ap.parse_args()
    t0 = time.perf_counter()
    out: dict[str, Any] = {"episodes": a.episodes, "steps": a.steps}
    if a.only in "fast":
        out["fast"] = {m: fast(a.episodes, a.steps, m) for m in ("stop", "warn")}
    if a.only in "punch_pool":
        out["punch_pool"] = {m: punch_pool(a.episodes, a.steps, m) for m in ("stop", "warn")}
    if a.only in "envelope":
        out["envelope"] = envelope(a.episodes, a.steps)
    if a.only in "shipped":
        out["shipped"] = shipped(max(1, a.episodes // 4))
    out["wall_s"] = time.perf_counter() - t0
    _timing.emit(out)


if __name__ == "__main__":
    main()
