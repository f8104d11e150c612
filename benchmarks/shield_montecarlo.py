"""Monte-Carlo soundness of the shield against reactive adversarial humans within the model bounds
(the full version of ``tests/shield/test_soundness_montecarlo.py``).

Every episode runs through the one episode loop (:func:`safeshield_env.rollout.run_episodes`,
a hook records the contacts) for ``--steps`` control steps (default 90: 1.5 s at 60 Hz; the
adversaries start 0.75-1.3 m from the EE and reach it well within that). Episode ``i`` of a
condition uses strategy ``i mod S`` and alternates the robot's policy (a
:class:`~policies.scripted.TrackingController` or uniform random actions) by rounds of the
strategies. Shielded episodes do not terminate on contact, so every contact step is counted.

Conditions (all adversaries within the shield preset's bounds, :func:`model_bounds`):

``body``
    The default shield (whole body, every robot link, acceleration + combined models) against
    every strategy of :class:`~safeshield_env.testing.adversary.ChasingHuman` at the bounds
    (``--episodes``).
``links``
    The default shield against ``elbow``, the arm chasing a robot link other than the EE: the
    target cycles over the Panda's links 1-6 (``--links-episodes``).
``slow``
    The default shield against the same strategies at a fifth of the acceleration bounds and
    0.1-0.3 m/s: slow humans, the dangerous ones for a partial robot model (``--slow-episodes``).
``arm``
    The paper's shield (tracked arm, acceleration model) against the strategies that attack with
    the tracked arm only (``--arm-episodes``).
``noisy``
    The default shield with sensor latency 0.05 s, dropout 0.3 and position noise 0.004 m.
``unshielded``
    The body and link adversaries without a shield (the converse: contacts must happen).

The headline is the shielded total of ``body``, ``links`` and ``slow`` (1,000 by default).
Progress goes to stderr; the last line of stdout is one JSON object.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from typing import Any

import numpy as np

from policies.scripted import RandomPolicy, TrackingController
from safeshield_env.envs.draw_letter import DrawLetterEnv
from safeshield_env.rollout import Step, run_episodes
from safeshield_env.shield import ShieldWrapper
from safeshield_env.shield.config import ShieldConfig
from safeshield_env.testing import model_bounds
from safeshield_env.testing.adversary import ARM_STRATEGIES, STRATEGIES, ChasingHuman

try:
    import _timing
except ImportError:  # run as a module from the repo root
    from benchmarks import _timing

#: PyBullet link indices of the Panda's links 1-6 (``elbow``'s ``target_link``).
TARGET_LINKS: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
_NOISY = {"latency": 0.05, "dropout": 0.3, "pos_noise": 0.004}
#: Per condition: shield preset (None: no shield), strategies, adversary options, sensor, seed
#: offset, and whether ``elbow`` cycles its target link.
CONDITIONS: dict[str, dict[str, Any]] = {
    "body": {"shield": "default", "strategies": STRATEGIES, "seed": 0},
    "links": {"shield": "default", "strategies": ("elbow",), "links": True, "seed": 100_000},
    "slow": {
        "shield": "default",
        "strategies": STRATEGIES,
        "adversary": {"bound_scale": 0.2, "speed_cap": (0.1, 0.3)},
        "seed": 200_000,
    },
    "arm": {"shield": "paper", "strategies": ARM_STRATEGIES, "seed": 300_000},
    "noisy": {
        "shield": "default",
        "strategies": STRATEGIES,
        "sensor": _NOISY,
        # Stale measurements grow the sets so much that a human starting within ~1.5 m keeps the
        # robot still from the first step: start further off so that it moves, then must stop.
        "adversary": {"start_distance": (2.0, 3.0)},
        "seed": 400_000,
    },
    "unshielded": {
        "shield": None,
        "strategies": STRATEGIES + ("elbow",),
        "links": True,
        "seed": 500_000,
    },
}
#: Reproducers listed per condition.
MAX_REPRODUCERS = 10


def make_env(
    condition: str, robot: str = "panda", control: str = "kinematic"
) -> tuple[Any, ChasingHuman]:
    """The env of ``condition`` (shielded or not) for ``robot`` under ``control``, and its
    adversary."""
    c = CONDITIONS[condition]
    preset = ShieldConfig.load(c["shield"] or "default")
    adv = ChasingHuman(**model_bounds(preset), strategies=c["strategies"], **c.get("adversary", {}))
    env = DrawLetterEnv(
        motion=adv,
        sensor=c.get("sensor", {}),
        terminate_on_collision=c["shield"] is None,
        robot={"name": robot, "control": control},
    )
    if c["shield"] is not None:
        env = ShieldWrapper(env, config=preset)
    return env, adv


def episode_plan(condition: str, i: int, base_seed: int) -> tuple[str, int, str, int]:
    """Strategy, seed, policy name and target link of episode ``i`` of ``condition``."""
    c = CONDITIONS[condition]
    strategies = c["strategies"]
    strategy = strategies[i % len(strategies)]
    policy = "tracking" if (i // len(strategies)) % 2 == 0 else "random"
    link = TARGET_LINKS[(i // len(strategies)) % len(TARGET_LINKS)] if c.get("links") else 3
    return strategy, base_seed + c["seed"] + i, policy, link


class _Contacts:
    """Hook of :func:`run_episodes`: the robot links and human parts of every contact step."""

    def __init__(self) -> None:
        self.steps: list[dict[str, Any]] = []
        self.moving = 0  # steps on which the joints moved: the robot did move (not vacuous)
        self.bound_exceeded = 0  # steps on which the tracking bound failed (dynamic control)
        self._q: np.ndarray | None = None

    def __call__(self, step: Step) -> None:
        base = step.env.unwrapped
        q, self._q = self._q, base.arm.q.copy()
        if step.t == 0:
            return
        self.moving += bool(np.any(self._q != q))
        self.bound_exceeded += bool(step.info.get("tracking_bound_exceeded", False))
        if not step.info["cost"]:  # cost: a contact while the joints moved
            return
        links, parts = set(), set()
        for part, pt in base.human.closest_points(0.005):
            links.add(int(pt.link_a))  # PyBullet link index (-1: the base)
            parts.add(part.name)
        self.steps.append({"step": step.t, "links": sorted(links), "parts": sorted(parts)})


def run_episode(
    env: Any, adv: ChasingHuman, strategy: str, seed: int, policy: str, link: int, steps: int
) -> dict[str, Any]:
    """One episode of at most ``steps`` steps; its figures and contact records."""
    adv.strategies = (strategy,)
    adv.target_link = link
    a_max = env.unwrapped.cfg.robot.a_max
    act = TrackingController(a_max) if policy == "tracking" else RandomPolicy(seed=seed)
    hook = _Contacts()
    (ep,) = run_episodes(env, act, seed=seed, on_step=lambda s: hook(s) or s.t >= steps)
    tr = adv.trajectory()
    acc = np.linalg.norm(tr["acc"], axis=-1) / adv.a_max
    speed = np.linalg.norm(tr["vel"], axis=-1) / adv.v_max
    return {
        "steps": ep.steps,
        "moving_steps": hook.moving,
        "tracking_bound_exceeded_steps": hook.bound_exceeded,
        "contacts_while_moving": ep.contacts_while_moving,
        "contacts": hook.steps,
        "interventions": ep.interventions,
        "stops": ep.stops,
        "accel_over_bound": float(acc.max()),
        "speed_over_bound": float(speed.max()) if np.all(np.isfinite(adv.v_max)) else None,
        "max_wrist_speed": float(np.linalg.norm(tr["vel"][:, 2], axis=-1).max()),
    }


def run_condition(
    condition: str,
    episodes: int,
    steps: int,
    base_seed: int,
    robots: tuple[str, ...] = ("panda",),
    control: str = "kinematic",
) -> dict[str, Any]:
    """Summary of ``episodes`` episodes of ``condition``, split evenly over ``robots`` (episode
    ``i`` on robot ``i mod len(robots)``)."""
    made = {r: make_env(condition, r, control) for r in robots}
    t0 = time.perf_counter()
    res: list[tuple[tuple[str, int, str, int], dict[str, Any]]] = []
    for i in range(episodes):
        plan = episode_plan(condition, i, base_seed)
        env, adv = made[robots[i % len(robots)]]
        res.append((plan, run_episode(env, adv, *plan, steps)))
        if (i + 1) % 50 == 0 or i + 1 == episodes:
            hit = sum(r["contacts_while_moving"] > 0 for _, r in res)
            print(
                f"[{condition}] {i + 1}/{episodes} episodes, {hit} with contact while moving, "
                f"{time.perf_counter() - t0:.0f} s",
                file=sys.stderr, flush=True,
            )  # fmt: skip
    for env, _ in made.values():
        env.close()
    stats = [r for _, r in res]
    by_strategy = {}
    for s in CONDITIONS[condition]["strategies"]:
        rs = [r for (p, r) in res if p[0] == s]
        by_strategy[s] = {
            "episodes": len(rs),
            "episodes_with_contact": sum(r["contacts_while_moving"] > 0 for r in rs),
            "contacts_while_moving": sum(r["contacts_while_moving"] for r in rs),
        }
    contacts = [c for r in stats for c in r["contacts"]]
    speeds = [r["speed_over_bound"] for r in stats if r["speed_over_bound"] is not None]
    return {
        "episodes": len(res),
        "steps": int(sum(r["steps"] for r in stats)),
        "contacts_while_moving": int(sum(r["contacts_while_moving"] for r in stats)),
        "episodes_with_contact": sum(r["contacts_while_moving"] > 0 for r in stats),
        "moving_steps_mean": float(np.mean([r["moving_steps"] for r in stats])),
        "episodes_robot_moved": sum(r["moving_steps"] > 0 for r in stats),
        "tracking_bound_exceeded_steps": int(
            sum(r["tracking_bound_exceeded_steps"] for r in stats)
        ),
        "interventions_mean": float(np.mean([r["interventions"] for r in stats])),
        "stops_mean": float(np.mean([r["stops"] for r in stats])),
        "contact_robot_links": {
            str(k): v for k, v in Counter(x for c in contacts for x in c["links"]).items()
        },
        "contact_human_parts": dict(Counter(x for c in contacts for x in c["parts"])),
        "by_strategy": by_strategy,
        "adversary": {
            "accel_over_bound_max": max(r["accel_over_bound"] for r in stats),
            "speed_over_bound_max": max(speeds, default=None),
            "wrist_speed_max": max(r["max_wrist_speed"] for r in stats),
        },
        "reproducers": [
            {"strategy": p[0], "seed": p[1], "policy": p[2], "target_link": p[3], **c}
            for p, r in res
            if r["contacts_while_moving"]
            for c in r["contacts"][:1]
        ][:MAX_REPRODUCERS],
        "wall_s": time.perf_counter() - t0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--episodes", type=int, default=600, help="body episodes")
    ap.add_argument("--links-episodes", type=int, default=240)
    ap.add_argument("--slow-episodes", type=int, default=160)
    ap.add_argument("--arm-episodes", type=int, default=200)
    ap.add_argument("--noisy-episodes", type=int, default=100)
    ap.add_argument("--unshielded", type=int, default=140, help="episodes without the shield")
    ap.add_argument("--steps", type=int, default=90, help="control steps per episode (60 Hz)")
    ap.add_argument("--seed", type=int, default=0, help="base seed")
    ap.add_argument("--robots", nargs="+", default=["panda"], help="episodes split over them")
    ap.add_argument("--control", choices=("kinematic", "dynamic"), default="kinematic")
    args = ap.parse_args()
    counts = {
        "body": args.episodes,
        "links": args.links_episodes,
        "slow": args.slow_episodes,
        "arm": args.arm_episodes,
        "noisy": args.noisy_episodes,
        "unshielded": args.unshielded,
    }
    if args.steps < 1 or min(counts.values()) < 0:
        ap.error("--steps must be >= 1 and episode counts >= 0")
    t0 = time.perf_counter()
    robots = tuple(args.robots)
    out = {
        name: run_condition(name, n, args.steps, args.seed, robots, args.control)
        for name, n in counts.items()
        if n
    }
    shielded = [out[k] for k in ("body", "links", "slow") if k in out]
    _timing.emit(
        {
            "shielded_episodes": sum(c["episodes"] for c in shielded),
            "shielded_contacts_while_moving": sum(c["contacts_while_moving"] for c in shielded),
            "steps_per_episode": args.steps,
            "robots": list(robots),
            "control": args.control,
            "tracking_bound_exceeded_steps": sum(
                c["tracking_bound_exceeded_steps"] for c in out.values()
            ),
            "conditions": out,
            "wall_s": time.perf_counter() - t0,
        }
    )


if __name__ == "__main__":
    main()
