"""The resampling check of the contact monitor: does it miss contacts between its
samples?

Unshielded episodes (a PD tracker of the letter, its action replaced by a uniform random one on
20% of the steps, seeded; ``terminate_on_collision`` off so every monitor sees the same
episode) beside the ``reaching`` scenario's co-worker and a *fast* one (the same scenario, its
reaches drawn at 1.5-4 m/s peak wrist speed, up to 5 m/s and 500 m/s^2, half the pauses:
outside the shield's human model), for both robots, kinematic control, at 1 and 4 physics
substeps per control step. In every step three monitors watch the same substeps:

- ``samples``: the monitor at its samples only (``ContactMonitor(between=False)``, the
  monitor before its check between samples);
- ``monitor``: the monitor as built (samples and the check between them);
- ``brute``: ``ResampledContactMonitor``: ``--resample`` instants per substep (default 16),
  no bound between them; ``brute_odd`` the same at ``--odd`` instants (default 23, so that its
  instants are not the monitor's dyadic bisection points).

Counted: control steps with a contact while moving, each way, and the steps a brute-force
monitor flags that the monitor does not (``extra_*``; the goal is 0 at the default 4
substeps). Last line: JSON ``{"rows": [...], "total": {...}}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
import warnings

import gymnasium as gym
import numpy as np

import safeshield_env  # noqa: F401  (registers the ids)
from safeshield_env.human.reaching import SpeedDistribution
from safeshield_env.sim.contact_monitor import ContactMonitor, ResampledContactMonitor


class _Watchers:
    """Several monitors on the same substeps; the env reads the first's ``contact``."""

    def __init__(self, monitors: dict[str, ContactMonitor]):
        self.monitors = monitors
        self.first = next(iter(monitors.values()))

    @property
    def contact(self) -> bool:
        return self.first.contact

    def begin_step(self, time: float, dt: float) -> None:
        for m in self.monitors.values():
            m.begin_step(time, dt)

    def substep(self, i: int, moving: bool, q=None) -> None:
        for m in self.monitors.values():
            m.substep(i, moving, q)


def fast(env: gym.Env) -> None:
    """Make the env's ``reaching`` co-worker fast (module docstring)."""
    sc = env.unwrapped.people.scenario
    slots = []
    for slot in sc.config.people:
        reach = dataclasses.replace(
            slot.reach,
            speed=SpeedDistribution(median=2.5, sigma=0.3, low=1.5, high=4.0),
            max_speed=5.0,
            max_accel=500.0,
            min_duration=0.12,
            pause_min=0.5,
            pause_mean=1.5,
            first=(0.2, 1.0),
        )
        slots.append(dataclasses.replace(slot, reach=reach))
    sc.config = dataclasses.replace(sc.config, people=tuple(slots))


def run(robot: str, substeps: int, human: str, episodes: int, steps: int, a) -> dict:
    from policies.scripted import TrackingController

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(
            "SafeShield/DrawLetter-v1",
            scenario="reaching",
            robot={"name": robot, "substeps": substeps, "control": a.control},
            terminate_on_collision=False,
            max_episode_time=None,
        )
    u = env.unwrapped
    if human == "fast":
        fast(env)
    args = (u.robot, u.people.body, substeps)
    mons = {
        "monitor": ContactMonitor(*args),
        "samples": ContactMonitor(*args, between=False),
        "brute": ResampledContactMonitor(*args, resample=a.resample),
        "brute_odd": ResampledContactMonitor(*args, resample=a.odd),
    }
    u.monitor = _Watchers(mons)
    pd = TrackingController(u.cfg.robot.a_max)
    rng = np.random.default_rng(7)
    counts = dict.fromkeys(mons, 0)
    extra = {"brute": 0, "brute_odd": 0, "samples": 0}
    total = 0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ep in range(episodes):
            obs, _ = env.reset(seed=1000 + ep)
            for _ in range(steps):
                act = pd(obs)
                if rng.random() < 0.2:
                    act = rng.uniform(-1, 1, 3).astype(np.float32)
                obs, _, term, trunc, _ = env.step(act)
                total += 1
                flags = {k: m.contact for k, m in mons.items()}
                for k, f in flags.items():
                    counts[k] += int(f)
                for k in extra:
                    extra[k] += int(flags[k] and not flags["monitor"])
                if term or trunc:
                    break
    env.close()
    return {
        "robot": robot,
        "control": a.control,
        "substeps": substeps,
        "human": human,
        "steps": total,
        "contact_steps": counts,
        "extra_vs_monitor": extra,
        "monitor_stats": mons["monitor"].stats,
        "seconds": round(time.perf_counter() - t0, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--steps", type=int, default=600, help="steps per episode (10 s)")
    ap.add_argument("--resample", type=int, default=16)
    ap.add_argument("--odd", type=int, default=23)
    ap.add_argument("--control", default="kinematic", choices=["kinematic", "dynamic"])
    ap.add_argument("--robots", default="panda,iiwa")
    ap.add_argument("--substeps", default="1,4")
    ap.add_argument("--humans", default="reaching,fast")
    a = ap.parse_args()
    rows = []
    for robot in a.robots.split(","):
        for n in (int(x) for x in a.substeps.split(",")):
            for human in a.humans.split(","):
                row = run(robot, n, human, a.episodes, a.steps, a)
                print(json.dumps(row), flush=True)
                rows.append(row)
    tot: dict = {}
    for row in rows:
        key = f"substeps={row['substeps']}"
        t = tot.setdefault(key, {"steps": 0, "contact_steps": {}, "extra_vs_monitor": {}})
        t["steps"] += row["steps"]
        for field in ("contact_steps", "extra_vs_monitor"):
            for k, v in row[field].items():
                t[field][k] = t[field].get(k, 0) + v
    print(json.dumps({"rows": rows, "total": tot}))


if __name__ == "__main__":
    main()
