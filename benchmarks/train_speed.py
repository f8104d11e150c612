"""Training throughput: env steps/s of SB3 training (collection + updates) on
SafeShield/DrawLetter-v0 with and without the shield, for PPO and SAC with the shipped
``configs/train/<algo>.yaml`` hyperparameters (networks, batch sizes, epochs).

Only ``model.learn`` is timed (process start, env and model construction are reported apart as
``setup_s``). SAC's warm-up (``learning_starts``) is shortened so that most timed steps include a
gradient step, as in the bulk of a real run. The shield's overhead is
``no_shield / shield`` (> 1: the shield slows training down).

Last line: ``{"ppo": {"shield_steps_per_s", "no_shield_steps_per_s", "overhead", ...},
"sac": {...}, "n_envs": ..., ...}``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from policies.jobs.rl.config import parse_train_config
from policies.jobs.rl.hyperparams import OFF_POLICY
from policies.jobs.rl.train import build_model, make_vec_env
from safeshield_env import ENV_ID, SHIELDED_ENV_ID
from safeshield_env.config import config_path, load_yaml

try:
    import _timing
except ImportError:  # run as a module from the repo root
    from benchmarks import _timing


def measure(algo: str, shield: bool, steps: int, n_envs: int, seed: int) -> dict[str, float]:
    """Train ``algo`` for ``steps`` env steps; returns steps/s of ``learn`` and setup time."""
    t0 = time.perf_counter()
    data = load_yaml(config_path("train", algo))
    hyper = dict(data[ENV_ID])
    if algo in OFF_POLICY:
        hyper["learning_starts"] = min(int(hyper.get("learning_starts", 100)), steps // 5)
    data[ENV_ID] = hyper
    data.pop(SHIELDED_ENV_ID, None)
    cfg = parse_train_config(
        algo,
        data,
        f"configs/train/{algo}.yaml",
        shield=shield,
        timesteps=steps,
        seed=seed,
        n_envs=n_envs,
    )
    torch.set_num_threads(cfg.train.num_threads)
    venv = make_vec_env(cfg)
    try:
        model = build_model(cfg, venv)
        setup = time.perf_counter() - t0
        t1 = time.perf_counter()
        model.learn(steps)
        elapsed = time.perf_counter() - t1
        done = model.num_timesteps
    finally:
        venv.close()
    return {"steps_per_s": done / elapsed, "steps": done, "learn_s": elapsed, "setup_s": setup}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--algos", default="ppo,sac", help="comma-separated (default ppo,sac)")
    ap.add_argument("--ppo-steps", type=int, default=4096)
    ap.add_argument("--sac-steps", type=int, default=1500)
    ap.add_argument(
        "--n-envs",
        type=int,
        default=1,
        help="parallel envs (default 1: one process, comparable across machines)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--rounds",
        type=int,
        default=1,
        help="alternating shield/no-shield rounds; the median is reported",
    )
    args = ap.parse_args()

    res: dict = {"n_envs": args.n_envs, "torch_threads": 1}
    for algo in [a.strip() for a in args.algos.split(",") if a.strip()]:
        steps = args.ppo_steps if algo == "ppo" else args.sac_steps
        # alternate, so that a burst of load on the shared machine hits both alike
        ons, offs = [], []
        for _ in range(args.rounds):
            ons.append(measure(algo, True, steps, args.n_envs, args.seed))
            offs.append(measure(algo, False, steps, args.n_envs, args.seed))
        on = float(np.median([m["steps_per_s"] for m in ons]))
        off = float(np.median([m["steps_per_s"] for m in offs]))
        res[algo] = {
            "shield_steps_per_s": on,
            "no_shield_steps_per_s": off,
            "overhead": off / on,
            "steps": ons[0]["steps"],
            "rounds": args.rounds,
            "setup_s": {"shield": ons[0]["setup_s"], "no_shield": offs[0]["setup_s"]},
        }
    _timing.emit(res)


if __name__ == "__main__":
    main()
