"""Digests of env traces over a matrix of configurations: the check that a refactor changes
nothing (bit for bit).

Each trace is two episodes (reset seeds 100, 101) of ``--steps`` steps of a PD tracker whose
action is replaced by a uniform random one on 20% of the steps (a seeded generator); every
observation, reward, flag and ``info`` value is hashed exactly (float bytes, dict keys sorted).
The matrix: v0 and v1, Panda and iiwa, kinematic and dynamic control, shielded and not, the
default person beside the letter and the ``reaching`` scenario; Reach-v1 (flat, and the goal
``Dict`` on a dynamic iiwa) and ``two_people``, shielded and not: 38 traces.

Use: ``python benchmarks/trace_digests.py > before.json`` on the old code, then
``python benchmarks/trace_digests.py --compare before.json`` on the new: it prints the new
digests and exits 1 naming every configuration whose trace changed. Digests are for one
machine (floating-point results may differ between CPUs and library builds). ``--ignore KEY``
(repeatable; ``shield.reason`` for a nested key) leaves an ``info`` key out of the hash: to
compare a change that adds keys with a baseline made before they existed.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import warnings

import numpy as np


def _feed(h, v):
    if isinstance(v, dict):
        for k in sorted(v):
            h.update(str(k).encode())
            _feed(h, v[k])
    elif isinstance(v, (list, tuple)):
        for x in v:
            _feed(h, x)
    elif isinstance(v, np.ndarray):
        h.update(str(v.dtype).encode())
        h.update(np.ascontiguousarray(v).tobytes())
    elif isinstance(v, (bool, np.bool_)):
        h.update(b"T" if v else b"F")
    elif isinstance(v, (int, np.integer)):
        h.update(str(int(v)).encode())
    elif isinstance(v, (float, np.floating)):
        h.update(np.float64(v).tobytes())
    else:
        h.update(repr(v).encode())


CONFIGS = {}
for ver in (0, 1):
    for robot in ("panda", "iiwa"):
        for control in ("kinematic", "dynamic"):
            for shield in (False, True):
                for scen in ("beside", "reaching"):
                    CONFIGS[f"v{ver}/{robot}/{control}/{'shield' if shield else 'none'}/{scen}"] = (
                        ver,
                        robot,
                        control,
                        shield,
                        scen,
                    )


for shield in (False, True):
    tag = "shield" if shield else "none"
    CONFIGS[f"reach/panda/kinematic/{tag}/reaching"] = (
        1, "panda", "kinematic", shield, "reaching", "reach"
    )  # fmt: skip
    CONFIGS[f"reachgoal/iiwa/dynamic/{tag}/beside"] = (
        1, "iiwa", "dynamic", shield, "beside", "goal"
    )  # fmt: skip
    CONFIGS[f"v1/panda/kinematic/{tag}/two_people"] = (
        1, "panda", "kinematic", shield, "two_people", "letter"
    )  # fmt: skip


def make(ver, robot, control, shield, scen, task="letter"):
    import gymnasium as gym

    import safeshield_env  # noqa: F401

    base = "SafeShield/Reach" if task != "letter" else "SafeShield/DrawLetter"
    base += "Shielded" if shield else ""
    kw = {"robot": {"name": robot, "control": control}}
    if task == "letter":
        kw["letter"] = "M"
    if task == "goal":
        kw["goal_observation"] = True
    if scen != "beside":
        kw["scenario"] = scen
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return gym.make(f"{base}-v{ver}", **kw)


def _drop(info: dict, ignore: tuple[str, ...]) -> dict:
    out = dict(info)
    for key in ignore:
        head, _, rest = key.partition(".")
        if rest and isinstance(out.get(head), dict):
            out[head] = _drop(out[head], (rest,))
        elif not rest:
            out.pop(head, None)
    return out


def trace(name, steps, ignore: tuple[str, ...] = ()):
    from policies.scripted import TrackingController

    env = make(*CONFIGS[name])
    pd0 = TrackingController(env.unwrapped.cfg.robot.a_max)

    def pd(o):
        return pd0(o["observation"] if isinstance(o, dict) else o)

    rng = np.random.default_rng(7)
    h = hashlib.sha256()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ep in range(2):
            obs, info = env.reset(seed=100 + ep)
            _feed(h, [obs, _drop(info, ignore)])
            for _ in range(steps):
                a = pd(obs)
                if rng.random() < 0.2:
                    a = rng.uniform(-1, 1, 3).astype(np.float32)
                obs, r, term, trunc, info = env.step(a)
                _feed(h, [obs, r, term, trunc, _drop(info, ignore)])
                if term or trunc:
                    break
    env.close()
    return h.hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=300, help="steps per episode (default 300)")
    ap.add_argument("--only", default="", help="only configurations whose name contains this")
    ap.add_argument("--compare", help="a JSON file of digests to compare with")
    ap.add_argument(
        "--ignore", action="append", default=[], help="an info key left out (repeatable)"
    )
    a = ap.parse_args()
    out = {n: trace(n, a.steps, tuple(a.ignore)) for n in CONFIGS if a.only in n}
    print(json.dumps(out, indent=1))
    if a.compare:
        with open(a.compare) as f:
            ref = json.load(f)
        bad = [n for n in out if ref.get(n) != out[n]]
        print("differ:", bad, file=sys.stderr)
        sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
