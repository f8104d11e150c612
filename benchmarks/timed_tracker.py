"""What the timed tracker does and costs beside people (``policies.timing.TimedTracker``).

For each scenario (DrawLetter-M, test pool, the benchmark's first evaluation seeds 50000-50009,
default shield) and each env version (v1: the reference runs on time; v2: the reference waits),
runs the timed tracker and the PD tracker and prints, per (scenario, version, policy):
completions, the mean time with failures counted at the 10 s limit, the mean progress, the stops,
the proposals refused, contact steps while moving, and the tracker's step time (its choice with
every shield query it makes): median, p99 and max in ms after the first ``WARM_UP`` calls (which
load the compiled kernels, reported as ``warm_up_ms``), and shield queries per step. The last
line is one JSON object with those figures.

Usage: ``python benchmarks/timed_tracker.py [--scenarios reaching placed two_people]
[--versions 1 2] [--episodes 10]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from _timing import emit  # noqa: E402

from policies.scripted import TrackingController  # noqa: E402
from policies.timing import TimedTracker  # noqa: E402
from safeshield_env.envs.make import make_env  # noqa: E402
from safeshield_env.rollout import run_episodes  # noqa: E402

SEED = 50000
#: Steps of the first episode whose time includes loading compiled kernels (reported apart).
WARM_UP = 2


def run(scenario: str, version: int, kind: str, episodes: int) -> dict:
    env = make_env(
        {"config": "default"},
        env_id=f"SafeShield/DrawLetter-v{version}",
        letter="M",
        scenario=scenario,
        scenario_pool="test",
    )
    base = env.unwrapped
    if kind == "timed":
        policy = TimedTracker(env)
        wrapper = env
        calls = {"n": 0}
        real = wrapper.would_verify

        def counted(action):
            calls["n"] += 1
            return real(action)

        wrapper.would_verify = counted  # count the queries, on this instance only
    else:
        policy = TrackingController(base.robot_config.a_max)
    t0 = time.process_time()
    stats = run_episodes(env, policy, episodes=episodes, seed=SEED)
    cpu = time.process_time() - t0
    limit = base.max_episode_steps * base.dt
    env.close()
    times = [s.time_s if s.success else limit for s in stats]
    out = {
        "completed": int(sum(s.success for s in stats)),
        "episodes": len(stats),
        "time_s_mean": float(np.mean(times)),
        "progress_mean": float(np.mean([s.progress for s in stats])),
        "stops_mean": float(np.mean([s.stops for s in stats])),
        "refused_mean": float(np.mean([s.interventions for s in stats])),
        "contacts_while_moving": int(sum(s.contacts_while_moving for s in stats)),
        "cpu_s": cpu,
    }
    if kind == "timed":
        all_ms = np.asarray(policy.timings_ns, dtype=float) / 1e6
        # the first calls load the shield's compiled kernels (numba's cache): reported apart
        warm, ms = all_ms[:WARM_UP], all_ms[WARM_UP:]
        steps = sum(s.steps for s in stats)
        out.update(
            warm_up_ms=warm.tolist(),
            step_median_ms=float(np.median(ms)),
            step_p99_ms=float(np.percentile(ms, 99)),
            step_max_ms=float(ms.max()),
            queries_per_step=calls["n"] / max(steps, 1),
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=["reaching", "placed", "two_people"])
    ap.add_argument("--versions", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--episodes", type=int, default=10)
    args = ap.parse_args()
    result: dict = {}
    for scenario in args.scenarios:
        for version in args.versions:
            for kind in ("timed", "pd"):
                r = run(scenario, version, kind, args.episodes)
                result[f"{scenario}/v{version}/{kind}"] = r
                print(
                    f"{scenario:11s} v{version} {kind:5s} {r['completed']}/{r['episodes']} "
                    f"time {r['time_s_mean']:.2f} s progress {r['progress_mean']:.2f} "
                    f"stops {r['stops_mean']:.1f} refused {r['refused_mean']:.1f} "
                    f"contacts {r['contacts_while_moving']}"
                    + (
                        f" step {r['step_median_ms']:.2f}/{r['step_max_ms']:.2f} ms"
                        if kind == "timed"
                        else ""
                    ),
                    flush=True,
                )
    emit(result)


if __name__ == "__main__":
    main()
