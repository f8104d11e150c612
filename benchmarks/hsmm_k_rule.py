"""How many HSMM states K a letter needs: BIC and geometric rules against the closed loop.

For each letter (generated demonstrations, seed 0; ``--demos PATH`` for a file's) and K on a
grid, the HSMM is fitted with the letter's policy config (``configs/policy/hsmm_<L>.yaml``, or
``hsmm_M``'s for other letters) but ``n_states = K``, and measured by

- BIC = -2 log L + p ln N (log L the HMM data log-likelihood, p the free parameters: K Gaussians
  over [x, xdot], K - 1 priors, K (K - 1) transitions, 2 K duration parameters; N samples);
- the closed-loop reproduction without a human: the HSMM + MPC on the double integrator from
  the reference's first state until the final state is reached at rest (as
  tests/agents/test_mpc.py), mean / max distance of the path to the reference, coverage
  (largest distance of a reference point to the path) and duration relative to the reference.

It also prints the reference's geometry that candidate rules use: path length, total turning
(integral of |curvature| ds, corners included) and the number of speed minima (strokes).
Prints a table, then ONE JSON object as the last line: ``{"rows": [...], "geometry": {...}}``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _timing import emit

from policies.hsmm import HSMM
from policies.models import load_policy_config, make_mpc
from safeshield_env.task.letters import LETTERS, make_demos, reference

GRID = (4, 6, 8, 10, 12, 14, 16)


def n_parameters(k: int, dim: int) -> int:
    """Free parameters of a K-state HSMM with full-covariance Gaussians over ``dim``."""
    return k * (dim + dim * (dim + 1) // 2) + (k - 1) + k * (k - 1) + 2 * k


def geometry(ref: np.ndarray, dt: float) -> dict[str, float]:
    """Length (m), total turning (deg) and speed minima of a reference path ``(T, 6)``."""
    x, v = ref[:, :3], ref[:, 3:]
    speed = np.linalg.norm(v, axis=1)
    seg = np.diff(x, axis=0)
    keep = np.linalg.norm(seg, axis=1) > 1e-6
    u = seg[keep] / np.linalg.norm(seg[keep], axis=1, keepdims=True)
    turn = np.degrees(np.arccos(np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0))).sum()
    # Slow-downs between the first and the last fast sample: corners and stroke ends.
    fast = np.flatnonzero(speed > 0.2 * speed.max())
    s = speed[fast[0] : fast[-1] + 1]
    dip = (s[1:-1] < s[:-2]) & (s[1:-1] <= s[2:]) & (s[1:-1] < 0.5 * speed.max())
    return {
        "length_m": float(np.linalg.norm(seg, axis=1).sum()),
        "turning_deg": float(turn),
        "speed_minima": int(dip.sum()),
        "duration_s": float((len(ref) - 1) * dt),
    }


def closed_loop(model: HSMM, mpc, ref: np.ndarray, horizon: int) -> np.ndarray:
    """States of HSMM + MPC on the double integrator until the final state at rest."""
    f = model.filter()
    xi, path = ref[0].copy(), [ref[0].copy()]
    for _ in range(2 * len(ref)):
        f.update(xi)
        u0, _, _ = mpc.solve(xi, f.predict(horizon))
        xi = mpc.A @ xi + mpc.B @ u0
        path.append(xi)
        at_rest = np.linalg.norm(xi[3:]) < 5e-3
        if f.state_probabilities[model.final_state_] > 0.9 and at_rest:
            break
    return np.array(path)


def deviation(path: np.ndarray, ref: np.ndarray) -> tuple[float, float, float]:
    """Mean / max nearest-point distance of the path to the reference, and coverage (m)."""
    d = np.linalg.norm(path[:, None, :3] - ref[None, :, :3], axis=2)
    return float(d.min(axis=1).mean()), float(d.min(axis=1).max()), float(d.min(axis=0).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--letters", default=",".join(LETTERS))
    ap.add_argument("--demos", type=Path, default=None, help=".npz of demonstrations")
    ap.add_argument("--grid", default=",".join(map(str, GRID)))
    args = ap.parse_args()
    rows, geo = [], {}
    print("letter K  BIC         mean_mm max_mm cover_mm duration fit_s  (config K)")
    for letter in args.letters.split(","):
        cfg = load_policy_config(letter if letter in LETTERS else "M")
        demos = make_demos(letter, source=args.demos)
        ref, _ = reference(demos)
        geo[letter] = geometry(ref, demos.dt)
        n = sum(len(d) for d in demos)
        for k in map(int, args.grid.split(",")):
            t0 = time.perf_counter()
            model = HSMM(k, **cfg.hsmm_kwargs()).fit(demos)
            fit_s = time.perf_counter() - t0
            bic = -2 * model.log_likelihood_ + n_parameters(k, 6) * np.log(n)
            path = closed_loop(model, make_mpc(model, cfg), ref, cfg.horizon)
            mean, worst, cover = deviation(path, ref)
            finished = len(path) <= 2 * len(ref)
            row = {
                "letter": letter,
                "k": k,
                "bic": float(bic),
                "mean_mm": 1e3 * mean,
                "max_mm": 1e3 * worst,
                "coverage_mm": 1e3 * cover,
                "duration_ratio": (len(path) - 1) / (len(ref) - 1),
                "finished": bool(finished),
                "fit_s": fit_s,
            }
            rows.append(row)
            mark = " *" if k == cfg.n_states and letter in LETTERS else ""
            print(
                f"{letter}      {k:<2d} {bic:11.1f} {row['mean_mm']:7.2f} {row['max_mm']:6.2f} "
                f"{row['coverage_mm']:8.2f} {row['duration_ratio']:8.2f} {fit_s:5.1f}{mark}",
                flush=True,
            )
        print(letter, geo[letter], flush=True)
    emit({"rows": rows, "geometry": geo, "demos": str(args.demos) if args.demos else None})


if __name__ == "__main__":
    main()
