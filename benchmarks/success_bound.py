"""Figures behind ``drawing_tolerance`` (v1 DrawLetter success): the drawing error of policies
that draw the letter and of one that goes straight to the end point and waits.

Policies: the PD tracker ``a = clip((100 (x_ref - x) + 20 (v_ref - v)) / a_max)`` on
``SafeShield/DrawLetter-v1`` without and with the default shield (the default co-worker,
``human_jitter`` 5 cm / 2 s per seed); the same PD aimed at the end point (``v_ref = 0``): the
end-point-and-wait policy; HSMM-MPC as ``safeshield reproduce`` runs it (default experiment,
C0 and C1). Prints one JSON line per episode and a summary as the last line.

    PYTHONPATH=. python benchmarks/success_bound.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from benchmarks._timing import emit
from policies.jobs.experiments.reproduce import load_experiment, run_cell
from safeshield_env import DRAW_LETTER_V1_ID
from safeshield_env.envs.layout import OBS
from safeshield_env.envs.make import make_env
from safeshield_env.task.draw_letter import drawing_error

JITTER = {"offset_xy": 0.05, "time_offset": 2.0}


def pd_episode(letter: str, shield: bool, seed: int, endpoint: bool) -> dict:
    env = make_env(shield, env_id=DRAW_LETTER_V1_ID, letter=letter, human_jitter=JITTER)
    base = env.unwrapped
    obs, _ = env.reset(seed=seed)
    a_max, end = base.cfg.robot.a_max, base.ref[-1, :3]
    interventions = 0
    while True:
        x, v = obs[OBS["ee_pos"]], obs[OBS["ee_vel"]]
        xr, vr = (end, np.zeros(3)) if endpoint else (obs[OBS["ref_pos"]], obs[OBS["ref_vel"]])
        a = np.clip((100 * (xr - x) + 20 * (vr - v)) / a_max, -1, 1).astype(np.float32)
        obs, _, term, trunc, info = env.step(a)
        interventions += int(info["cost_intervention"])
        if term or trunc:
            break
    env.close()
    return {
        "policy": "endpoint_wait" if endpoint else "pd",
        "letter": letter,
        "shield": shield,
        "seed": seed,
        "drawing_error_m": info["drawing_error"],
        "success_v1": bool(info["is_success"]),
        "time_s": info["time"],
        "interventions": interventions,
    }


def hsmm_episode(letter: str, condition: str, seed: int) -> dict:
    env = make_env(None, env_id=DRAW_LETTER_V1_ID, letter=letter, human_motion=None)
    ref = env.unwrapped.ref
    env.close()
    cell = run_cell(load_experiment(), letter, condition, seed)
    return {
        "policy": f"hsmm_mpc_{condition}",
        "letter": letter,
        "shield": condition != "C0",
        "seed": seed,
        "drawing_error_m": drawing_error(ref, np.asarray(cell["ee"])[1:]),
        "completed": cell["completed"],
        "time_s": cell["time_s"],
        "interventions": cell["interventions"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    rows = []
    for letter in "SMC":
        for shield in (False, True):
            for seed in range(args.seeds):
                for endpoint in (False, True):
                    rows.append(pd_episode(letter, shield, seed, endpoint))
                    print(json.dumps(rows[-1]), flush=True)
        for condition in ("C0", "C1"):
            for seed in range(args.seeds):
                rows.append(hsmm_episode(letter, condition, seed))
                print(json.dumps(rows[-1]), flush=True)
    drawers = [r["drawing_error_m"] for r in rows if r["policy"] != "endpoint_wait"]
    waiters = [r["drawing_error_m"] for r in rows if r["policy"] == "endpoint_wait"]
    emit(
        {
            "drawing_error_max_of_drawing_policies_m": max(drawers),
            "drawing_error_min_of_endpoint_wait_m": min(waiters),
            "episodes": len(rows),
        }
    )


if __name__ == "__main__":
    main()
