"""The done-when of the shared workspace: the PD tracker (reading only the observation) touches
the people while moving in many episodes without the shield, and in none with it.

For each scenario x robot x shield setting: ``--episodes`` episodes (reset seeds ``--seed``,
``--seed + 1``, ...) of the letter M, each as long as the letter needs (its reference plus 1 s)
and ended early on success or at the first contact while moving
(:func:`policies.jobs.experiments.workspace.run_pd`). Prints one line per setting and ONE JSON
object as the last line: ``{"results": [...], "wall_s": ...}``.

    PYTHONPATH=. python benchmarks/shared_workspace.py --episodes 100
"""

from __future__ import annotations

import argparse
import time

from _timing import emit

from policies.jobs.experiments.workspace import as_dict, run_pd


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="reaching,two_people")
    ap.add_argument("--robots", default="panda,iiwa")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pool", default="train")
    ap.add_argument("--letter", default="M")
    args = ap.parse_args()
    t0 = time.perf_counter()
    results = []
    for scenario in args.scenarios.split(","):
        for robot in args.robots.split(","):
            for shield in (False, True):
                t = time.perf_counter()
                r = run_pd(
                    scenario, robot, shield=shield, episodes=args.episodes, seed=args.seed,
                    letter=args.letter, pool=args.pool,
                )  # fmt: skip
                row = as_dict(r) | {"wall_s": round(time.perf_counter() - t, 1)}
                results.append(row)
                print(
                    f"{scenario:10s} {robot:5s} shield={shield!s:5s} contact episodes "
                    f"{100 * r.contact_episodes:5.1f}%  success {100 * r.success:5.1f}%  "
                    f"interventions {r.mean_interventions:6.1f}  stops {r.mean_stops:4.1f}  "
                    f"({row['wall_s']} s)",
                    flush=True,
                )
    emit({"results": results, "wall_s": round(time.perf_counter() - t0, 1)})


if __name__ == "__main__":
    main()
