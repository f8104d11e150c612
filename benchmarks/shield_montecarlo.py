"""Monte-Carlo soundness of the shield against reactive adversarial humans within the model bounds
(issue 3 item 7, the full version of ``tests/test_shield_montecarlo.py``).

Conditions, each with its own episodes (episode ``i`` uses strategy ``i mod S`` and alternates the
policy, a :class:`~policies.scripted.TrackingController` or uniform random actions, by rounds of
the strategies):

``body``
    The default shield (whole-body model) against every strategy of
    :class:`~safeshield_env.testing.adversary.ChasingHuman`, ``--episodes`` of them.
``arm``
    The arm-only shield (``paper``) against the strategies that attack with the tracked arm only
    (:data:`~safeshield_env.testing.adversary.ARM_STRATEGIES`): the arm model does not protect the
    trunk, head and other arm, so the whole-body ``lunge`` is not meaningful for it.
``noisy``
    The default shield with sensor latency 0.05 s, dropout 0.3 and position noise 0.004 m.
``unshielded``
    The same adversary without a shield (the converse: contacts must happen).
``robot_elbow``
    The default shield against ``elbow``: the arm chases the robot's elbow link instead of the
    EE. The shield's robot model is a ball around the hand and the last links; this condition
    measures what that leaves unprotected and is reported apart from the headline figures.

Shielded episodes do not terminate on contact, so every contact step is counted. Each contact step
is classified by the commanded (double-integrator) motion: ``commanded_moving`` (the plan moved
during the step) or ``settling`` (commanded at rest, but the physical arm's EE still faster than
the monitor's 1 mm/s at the substep of the contact), with the number of commanded-rest steps
before it and the measured EE speed at the step's start and end. The robot links and human parts
within 5 mm at the end of the step are recorded, and the first contacts are listed as reproducers
(``--reproduce condition:strategy:seed:policy`` replays one with a per-step log on stderr).

Progress goes to stderr; the last line of stdout is one JSON object.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from typing import Any

import numpy as np

from policies.scripted import TrackingController
from safeshield_env.envs.draw_letter import MOVING_SPEED, DrawLetterEnv
from safeshield_env.shield import ShieldWrapper
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.testing.adversary import (
    ARM_STRATEGIES,
    FOREARM,
    STRATEGIES,
    ChasingHuman,
)

try:
    import _timing
except ImportError:  # run as a module from the repo root
    from benchmarks import _timing

#: Per condition: shield config (None: no shield), strategies, sensor, seed offset.
CONDITIONS: dict[str, dict[str, Any]] = {
    "body": {"shield": "default", "strategies": STRATEGIES, "sensor": {}, "seed": 0},
    "arm": {"shield": "paper", "strategies": ARM_STRATEGIES, "sensor": {}, "seed": 100_000},
    "noisy": {
        "shield": "default",
        "strategies": STRATEGIES,
        "sensor": {"latency": 0.05, "dropout": 0.3, "pos_noise": 0.004},
        "seed": 200_000,
        # Stale measurements grow the sets so much that a human starting within ~1.5 m keeps the
        # robot still from the first step: start further off so that it moves, then must stop.
        "adversary": {"start_distance": (2.0, 3.0)},
    },
    "unshielded": {"shield": None, "strategies": STRATEGIES, "sensor": {}, "seed": 300_000},
    # Not part of the headline figures: the robot ball covers the hand and the last links only.
    "robot_elbow": {"shield": "default", "strategies": ("elbow",), "sensor": {}, "seed": 400_000},
}
#: Reproducers listed per condition.
MAX_REPRODUCERS = 10


class RandomPolicy:
    """Uniform random actions from a generator seeded with the episode's seed."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, 3)


def make_env(condition: str) -> tuple[Any, ChasingHuman]:
    """The env of ``condition`` (shielded or not) and its adversary."""
    c = CONDITIONS[condition]
    shield_cfg = ShieldConfig.load(c["shield"] or "default")
    # The adversary always takes the whole-body config's bounds (the same for the arm parts).
    adv = ChasingHuman(
        ShieldConfig.load("default").reachable.by_class(), c["strategies"], **c.get("adversary", {})
    )
    env = DrawLetterEnv(motion=adv, sensor=c["sensor"], terminate_on_collision=c["shield"] is None)
    if c["shield"] is not None:
        env = ShieldWrapper(env, config=shield_cfg)
    return env, adv


def policy_for(name: str, seed: int, a_max: float):
    """``tracking`` or ``random`` (seeded with the episode seed)."""
    return TrackingController(a_max) if name == "tracking" else RandomPolicy(seed)


def episode_plan(condition: str, i: int, base_seed: int) -> tuple[str, int, str]:
    """Strategy, seed and policy name of episode ``i`` of ``condition``."""
    strategies = CONDITIONS[condition]["strategies"]
    strategy = strategies[i % len(strategies)]
    policy = "tracking" if (i // len(strategies)) % 2 == 0 else "random"
    return strategy, base_seed + CONDITIONS[condition]["seed"] + i, policy


def run_episode(
    env: Any, adv: ChasingHuman, strategy: str, seed: int, policy: str, steps: int,
    log: bool = False,
) -> dict[str, Any]:  # fmt: skip
    """One episode; its figures and contact records."""
    base = env.unwrapped
    adv.strategies = (strategy,)
    act = policy_for(policy, seed, base.cfg.robot.a_max)
    obs, info = env.reset(seed=seed)
    sim = base.sim
    contacts = []
    n = moving = 0
    rest_since = 0  # first step of the current commanded rest
    tracking_max = 0.0  # commanded vs measured EE, m
    for k in range(steps):
        v0 = base.plan_state()[1]
        speed0 = float(np.linalg.norm(base.arm.ee_state()[1]))
        obs, _, term, trunc, info = env.step(act(obs))
        n += 1
        v1 = base.plan_state()[1]
        sh = info.get("shield", {})
        executed = np.asarray(sh.get("executed_action", np.ones(3)))
        cmd_moving = bool(np.any(v0) or np.any(v1) or np.any(executed))
        speed = float(np.linalg.norm(base.arm.ee_state()[1]))
        if cmd_moving:
            rest_since = k + 1
            moving += 1
        if log:
            print(
                f"step {k:3d} t={base.time:.3f} reason={sh.get('reason', '-')} "
                f"|v_cmd|={np.linalg.norm(v1):.3f} |v_ee|={speed:.4f} cost={info['cost']}",
                file=sys.stderr,
            )
        if info["cost"]:
            links, parts = set(), set()
            for part, body in zip(base.human.parts, base.human.bodies):
                for pt in sim.closest_points(base.arm.body, body, 0.005):
                    links.add(pt.link_a)
                    parts.add(part.name)
            contacts.append(
                {"step": k, "commanded_moving": cmd_moving, "rest_steps": k + 1 - rest_since,
                 "ee_speed_start": speed0, "ee_speed_end": speed,
                 "links": sorted(links), "parts": sorted(parts)}
            )  # fmt: skip
        tracking_max = max(tracking_max, float(info["ee_tracking_error"]))
        if term or trunc:
            break
    tr = adv.trajectory()
    acc = np.linalg.norm(tr["acc"], axis=-1) / adv.a_max
    pos = tr["pos"]
    return {
        "steps": n,
        "moving_steps": moving,
        "contacts": contacts,
        "interventions": int(info.get("shield", {}).get("interventions", 0)),
        "stops": int(info.get("shield", {}).get("stops", 0)),
        "tracking_error_max": tracking_max,
        "accel_over_bound": float(acc.max()),
        "wrist_at_bound": float(np.mean(acc[:, 2] >= 0.99)),
        "any_at_bound": float(np.mean(acc.max(axis=1) >= 0.99)),
        "min_forearm": float(np.linalg.norm(pos[:, 2] - pos[:, 1], axis=-1).min()),
        "max_wrist_speed": float(np.linalg.norm(tr["vel"][:, 2], axis=-1).max()),
    }


def run_condition(condition: str, episodes: int, steps: int, base_seed: int) -> dict[str, Any]:
    """Summary of ``episodes`` episodes of ``condition``."""
    env, adv = make_env(condition)
    t0 = time.perf_counter()
    res: list[tuple[str, int, str, dict]] = []
    for i in range(episodes):
        strategy, seed, policy = episode_plan(condition, i, base_seed)
        res.append((strategy, seed, policy, run_episode(env, adv, strategy, seed, policy, steps)))
        if (i + 1) % 50 == 0 or i + 1 == episodes:
            hit = sum(bool(r[3]["contacts"]) for r in res)
            print(
                f"[{condition}] {i + 1}/{episodes} episodes, {hit} with contact, "
                f"{time.perf_counter() - t0:.0f} s",
                file=sys.stderr, flush=True,
            )  # fmt: skip
    env.close()
    all_contacts = [c for r in res for c in r[3]["contacts"]]
    by_strategy = {}
    for s in CONDITIONS[condition]["strategies"]:
        rs = [r[3] for r in res if r[0] == s]
        by_strategy[s] = {
            "episodes": len(rs),
            "episodes_with_contact": sum(bool(r["contacts"]) for r in rs),
            "contacts_while_moving": sum(len(r["contacts"]) for r in rs),
            "interventions_mean": float(np.mean([r["interventions"] for r in rs])) if rs else 0.0,
        }
    links = Counter(link for c in all_contacts for link in c["links"])
    parts = Counter(part for c in all_contacts for part in c["parts"])
    reproducers = [
        {"condition": condition, "strategy": s, "seed": seed, "policy": pol, **c}
        for s, seed, pol, r in res
        for c in r["contacts"][:1]
    ][:MAX_REPRODUCERS]
    stats = [r[3] for r in res]
    return {
        "episodes": len(res),
        "steps": int(sum(r["steps"] for r in stats)),
        "contacts_while_moving": len(all_contacts),
        "episodes_with_contact": sum(bool(r["contacts"]) for r in stats),
        "contacts_commanded_moving": sum(c["commanded_moving"] for c in all_contacts),
        "contacts_settling": sum(not c["commanded_moving"] for c in all_contacts),
        # EE speed at the start of the settling contact steps (it decays within the step)
        "settling_ee_speed_max": max(
            [c["ee_speed_start"] for c in all_contacts if not c["commanded_moving"]], default=0.0
        ),
        # commanded-rest steps before a settling contact (the contact step included)
        "settling_rest_steps": sorted(
            {c["rest_steps"] for c in all_contacts if not c["commanded_moving"]}
        ),
        "ee_tracking_error_max": max(r["tracking_error_max"] for r in stats),
        # steps whose commanded motion was not at rest: the robot did move (not vacuous)
        "moving_steps_mean": float(np.mean([r["moving_steps"] for r in stats])),
        "interventions_mean": float(np.mean([r["interventions"] for r in stats])),
        "stops_mean": float(np.mean([r["stops"] for r in stats])),
        "contact_robot_links": {str(k): v for k, v in sorted(links.items())},
        "contact_human_parts": dict(sorted(parts.items())),
        "by_strategy": by_strategy,
        "adversary": {
            "accel_over_bound_max": max(r["accel_over_bound"] for r in stats),
            "wrist_at_bound_fraction": float(np.mean([r["wrist_at_bound"] for r in stats])),
            "some_keypoint_at_bound_fraction": float(np.mean([r["any_at_bound"] for r in stats])),
            "forearm_min": min(r["min_forearm"] for r in stats),
            "forearm_controlled": FOREARM,
            "wrist_speed_max": max(r["max_wrist_speed"] for r in stats),
        },
        "reproducers": reproducers,
        "wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--episodes", type=int, default=1000, help="body-model episodes (>= 1000)")
    ap.add_argument("--arm-episodes", type=int, default=300)
    ap.add_argument("--noisy-episodes", type=int, default=200)
    ap.add_argument("--unshielded", type=int, default=200, help="episodes without the shield")
    ap.add_argument("--elbow-episodes", type=int, default=100, help="attacks on the robot elbow")
    ap.add_argument("--steps", type=int, default=90, help="control steps per episode (60 Hz)")
    ap.add_argument("--seed", type=int, default=0, help="base seed")
    ap.add_argument(
        "--reproduce", metavar="COND:STRATEGY:SEED:POLICY",
        help="replay one episode with a per-step log on stderr (seed as in 'reproducers')",
    )  # fmt: skip
    args = ap.parse_args()
    if args.episodes < 1 or args.steps < 1:
        ap.error("--episodes and --steps must be >= 1")
    if args.reproduce:
        cond, strategy, seed, policy = args.reproduce.split(":")
        env, adv = make_env(cond)
        r = run_episode(env, adv, strategy, int(seed), policy, args.steps, log=True)
        env.close()
        r.pop("contacts")
        _timing.emit({"reproduce": args.reproduce, **r})
        return
    t0 = time.perf_counter()
    body = run_condition("body", args.episodes, args.steps, args.seed)

    def optional(condition: str, episodes: int) -> dict[str, Any] | None:
        return run_condition(condition, episodes, args.steps, args.seed) if episodes else None

    arm = optional("arm", args.arm_episodes)
    noisy = optional("noisy", args.noisy_episodes)
    free = optional("unshielded", args.unshielded)
    elbow = optional("robot_elbow", args.elbow_episodes)
    result = {
        **{k: v for k, v in body.items() if k != "wall_s"},
        "moving_speed_threshold": MOVING_SPEED,
        "arm": arm,
        "noisy": noisy,
        "unshielded": None if free is None else {
            "episodes": free["episodes"],
            "episodes_with_contact": free["episodes_with_contact"],
            "by_strategy": {
                s: {k: v[k] for k in ("episodes", "episodes_with_contact")}
                for s, v in free["by_strategy"].items()
            },
        },
        "robot_elbow": elbow,
        "wall_s": time.perf_counter() - t0,
    }  # fmt: skip
    _timing.emit(result)


if __name__ == "__main__":
    main()
