"""The ceiling (``policies.oracle``) on the scenario test pools: how many episodes a robot
knowing the people's true future could complete along the letter's path, how fast, and how far
it gets otherwise, per scenario, speed cap and margin.

``SafeShield/DrawLetter-v1``, letter M, ``scenario_pool="test"``, seeds 50000-50009 (by
default); margins 0 / 2 / 5 cm for both caps and also 8 / 12 / 20 cm for ``"robot"``. Per
cell: ``complete`` (count), ``mean_time_s`` (incomplete episodes count as the 10 s limit),
``mean_progress``, and the oracle's seconds per episode: ``oracle_s_per_episode`` what one
``oracle_episode`` call costs (``prepare``, the reset and the episode's clearance table, plus
``solve``, the search), ``solve_s`` the search alone (the benchmark prepares each episode once
for all its cells). Prints one JSON object as the last line.

    PYTHONPATH=. python benchmarks/oracle_ceiling.py [--seeds 10] [--scenarios reaching,placed]
"""

from __future__ import annotations

import argparse
import time
import warnings

import gymnasium as gym
import numpy as np

import safeshield_env  # noqa: F401  (registers the envs)
from benchmarks._timing import emit
from policies.oracle import prepare, solve

SCENARIOS = ("reaching", "placed", "two_people")
MARGINS = {"reference": (0.0, 0.02, 0.05), "robot": (0.0, 0.02, 0.05, 0.08, 0.12, 0.20)}
FIRST_SEED = 50000


def run(scenarios: tuple[str, ...], seeds: range, letter: str = "M") -> dict:
    cells = [(cap, m) for cap, ms in MARGINS.items() for m in ms]
    cut = max(m for _, m in cells) + 0.05
    out: dict = {"letter": letter, "pool": "test", "seeds": [seeds.start, seeds.stop - 1]}
    for scenario in scenarios:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            env = gym.make(
                "SafeShield/DrawLetter-v1", letter=letter, scenario=scenario, scenario_pool="test"
            )
        rows: dict = {f"{cap}@{m:.2f}": {"t": [], "p": [], "c": 0, "s": []} for cap, m in cells}
        prep_s = []
        for seed in seeds:
            t0 = time.perf_counter()
            problem = prepare(env, seed, cut=cut)
            prep_s.append(time.perf_counter() - t0)
            for cap, m in cells:
                t0 = time.perf_counter()
                r = solve(problem, m, cap)
                row = rows[f"{cap}@{m:.2f}"]
                row["s"].append(time.perf_counter() - t0)
                row["t"].append(r.time_s)
                row["p"].append(r.progress)
                row["c"] += int(r.complete)
        env.close()
        prep = float(np.mean(prep_s))
        out[scenario] = {
            "prepare_s_per_episode": round(prep, 3),
            "cells": {
                key: {
                    "complete": row["c"],
                    "episodes": len(seeds),
                    "mean_time_s": round(float(np.mean(row["t"])), 3),
                    "mean_progress": round(float(np.mean(row["p"])), 3),
                    "solve_s": round(float(np.mean(row["s"])), 3),
                    "oracle_s_per_episode": round(float(np.mean(row["s"])) + prep, 3),
                }
                for key, row in rows.items()
            },
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--letter", default="M")
    args = ap.parse_args()
    scenarios = tuple(s for s in args.scenarios.split(",") if s)
    emit(run(scenarios, range(FIRST_SEED, FIRST_SEED + args.seeds), args.letter))


if __name__ == "__main__":
    main()
