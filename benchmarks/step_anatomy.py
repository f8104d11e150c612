"""The anatomy of one shielded step: which project files, functions and hops between files one
warm ``SafeShield/DrawLetterShielded-v1`` step runs through (``--scenario reaching`` by default,
where the contact monitor queries), traced with ``sys.setprofile`` (numba kernels are one call:
the profiler does not see inside them). Prints JSON: ``files``, ``functions``, ``hops`` (calls
whose callee is in another file than the previous call's), the files in first-call order, and
``read_path``: the files a reader opens to read the step top to bottom, i.e. the shield
wrapper's and the env's own files and those of every function that code calls directly (the
parts: the shield, the robot, the contact monitor, the people, the observation, the task).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np

import safeshield_env

ROOT = Path(safeshield_env.__file__).resolve().parents[1]


def trace(scenario: str | None) -> dict:
    kw = {} if scenario is None else {"scenario": scenario}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(safeshield_env.DRAW_LETTER_SHIELDED_V1_ID, **kw)
        env.reset(seed=0)
        action = np.array([0.3, 0.1, 0.0], np.float32)
        for _ in range(30):
            env.step(action)
    files: list[str] = []
    funcs: set[str] = set()
    seq: list[str] = []
    read_path: list[str] = []
    steps = {"safeshield_env/shield/wrapper.py", "safeshield_env/envs/core.py"}

    def prof(frame, event, arg):
        if event != "call":
            return
        try:
            rel = Path(frame.f_code.co_filename).resolve().relative_to(ROOT)
        except ValueError:
            return
        if rel.parts[0] not in ("safeshield_env", "policies"):
            return
        funcs.add(f"{rel}:{frame.f_code.co_name}")
        if str(rel) not in files:
            files.append(str(rel))
        seq.append(str(rel))
        caller = frame.f_back
        if caller is not None:
            try:
                where = str(Path(caller.f_code.co_filename).resolve().relative_to(ROOT))
            except ValueError:
                where = ""
            if where in steps:
                for f in (where, str(rel)):
                    if f not in read_path:
                        read_path.append(f)

    sys.setprofile(prof)
    env.step(action)
    sys.setprofile(None)
    env.close()
    hops = sum(a != b for a, b in zip(seq, seq[1:]))
    return {
        "files": len(files),
        "functions": len(funcs),
        "hops": hops,
        "read_path_files": len(read_path),
        "read_path": read_path,
        "list": files,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="reaching", help="'none' for the default person")
    a = ap.parse_args()
    print(json.dumps(trace(None if a.scenario == "none" else a.scenario), indent=1))


if __name__ == "__main__":
    main()
