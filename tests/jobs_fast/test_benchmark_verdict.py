"""The benchmark's readings of its rows (``policies.jobs.benchmark.verdict``): the goal check
against the PD tracker and HSMM-MPC C1, and the choice of the agent to ship, which must not look
at the test pool; ``ship`` copies that run's files and heads its config with where it comes from."""

from __future__ import annotations

import json

import pytest
import yaml

from policies.jobs.benchmark.ship import ship
from policies.jobs.benchmark.suite import load_suite
from policies.jobs.benchmark.verdict import beats, choose_shipped, goal_check
from safeshield_env.errors import SafeShieldError
from tests.jobs_fast.test_benchmark_suite import TINY


def row(task, setting, baseline, success, interventions, lo, hi, ret=-10.0, shield=True):
    return {
        "task": task, "setting": setting, "baseline": baseline, "shield": shield,
        "success": success, "interventions": interventions, "interventions_lo": lo,
        "interventions_hi": hi, "return": ret,
    }  # fmt: skip


TEST, TRAIN = "reaching/test", "reaching/train"


def test_beating_needs_success_and_intervals_apart():
    ref = row("M", TEST, "pd", 0.5, 300.0, 280.0, 320.0)
    assert beats(row("M", TEST, "ppo", 0.5, 100.0, 90.0, 279.9), ref)[0]
    assert not beats(row("M", TEST, "ppo", 0.5, 100.0, 90.0, 280.0), ref)[0]  # touching: overlap
    assert not beats(row("M", TEST, "ppo", 0.49, 10.0, 5.0, 20.0), ref)[0]  # fewer successes
    ok, why = beats(row("M", TEST, "ppo", 0.2, 10.0, 5.0, 20.0), ref)
    assert not ok and "completion 0.20 < 0.50" in why


def test_the_goal_needs_every_reference_the_task_has():
    rows = [
        row("M", TEST, "pd", 0.5, 300.0, 280.0, 320.0),
        row("M", TEST, "hsmm_c1", 0.3, 350.0, 330.0, 370.0),
        row("M", TEST, "sac", 0.6, 100.0, 80.0, 270.0),  # beats pd and c1
        row("M", TEST, "ppo", 0.6, 100.0, 80.0, 300.0),  # beats c1, overlaps pd
        row("reach", TEST, "pd", 1.0, 10.0, 5.0, 15.0),  # reach has no hsmm_c1 row
        row("reach", TEST, "sac", 1.0, 1.0, 0.0, 4.0),
    ]
    got = {
        (c["task"], c["learner"]): c for c in goal_check(rows, ["sac", "ppo"], ["M", "reach"], TEST)
    }
    assert got[("M", "sac")]["met"] and set(got[("M", "sac")]["reasons"]) == {"pd", "hsmm_c1"}
    ppo = got[("M", "ppo")]
    assert not ppo["met"] and not ppo["reasons"]["pd"][0] and ppo["reasons"]["hsmm_c1"][0]
    assert got[("reach", "sac")]["met"] and set(got[("reach", "sac")]["reasons"]) == {"pd"}
    assert ("reach", "ppo") not in got  # no row: nothing claimed


def _runs(baseline, train_success, test_success):
    return [
        {
            "name": f"M__{baseline}__shield__s{s}",
            "task": "M",
            "baseline": baseline,
            "shield": True,
            "seed": s,
            "training": {"timesteps": 100},
            "summaries": {
                TRAIN: {
                    "episodes": 2,
                    "success": tr,
                    "interventions": 5.0,
                    "stops": 1.0,
                    "contacts_while_moving": 0.0,
                    "return": -1.0,
                },
                TEST: {
                    "episodes": 2,
                    "success": te,
                    "interventions": 5.0,
                    "stops": 1.0,
                    "contacts_while_moving": 0.0,
                    "return": -1.0,
                },
            },
        }  # fmt: skip
        for s, (tr, te) in enumerate(zip(train_success, test_success))
    ]


def test_the_shipped_agent_is_chosen_on_the_train_pool_only():
    # sac is better on train, ppo on test; within sac, seed 1 is better on train, seed 0 on test
    rows = [
        row("M", TRAIN, "sac", 0.8, 50.0, 40.0, 60.0),
        row("M", TRAIN, "ppo", 0.6, 50.0, 40.0, 60.0),
        row("M", TEST, "sac", 0.1, 50.0, 40.0, 60.0),
        row("M", TEST, "ppo", 0.9, 50.0, 40.0, 60.0),
    ]
    runs = _runs("sac", [0.5, 1.0], [1.0, 0.0]) + _runs("ppo", [0.6, 0.6], [1.0, 1.0])
    chosen = choose_shipped(rows, runs, ["sac", "ppo"], "M", TRAIN)
    assert (chosen["baseline"], chosen["seed"]) == ("sac", 1)
    assert choose_shipped(rows, runs, ["td3"], "M", TRAIN) is None


#: test_benchmark's tiny suite, evaluated on the train pool too (the setting shipping chooses on)
SUITE = dict(
    TINY,
    eval={"episodes": 2, "seed": 50000, "settings": [
        {"scenario": "reaching", "pool": "test"}, {"scenario": "reaching", "pool": "train"}]},
    baselines={"pd": {"kind": "pd"}, "sac": {"kind": "sb3", "algo": "sac", "config": "sac"}},
)  # fmt: skip


def test_ship_copies_the_chosen_run_with_its_provenance(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(SUITE))
    suite = load_suite(f)
    out = tmp_path / "out"
    runs = _runs("sac", [0.5, 1.0], [1.0, 0.0])
    rows = [row("M", TRAIN, "sac", 0.75, 5.0, 5.0, 5.0), row("M", TEST, "sac", 0.5, 5.0, 5.0, 5.0)]
    stamp = {"commit": "abc123", "machine": "m"}
    with pytest.raises(SafeShieldError, match="benchmark.json"):
        ship(suite, out, tmp_path / "dest")
    out.mkdir()
    (out / "benchmark.json").write_text(json.dumps({"stamp": stamp, "rows": rows, "runs": runs}))
    with pytest.raises(SafeShieldError, match="final_model.zip is missing"):
        ship(suite, out, tmp_path / "dest")
    for r in runs:
        d = out / "runs" / r["name"]
        d.mkdir(parents=True)
        (d / "final_model.zip").write_bytes(r["name"].encode())
        (d / "final_model_vecnormalize.pkl").write_bytes(b"stats")
        (d / "config.yaml").write_text("# effective config\nalgo: sac\nenv: {letter: M}\n")
    written = ship(suite, out, tmp_path / "dest")
    assert written == [tmp_path / "dest" / "sac_M_v1.zip"]
    assert written[0].read_bytes() == b"M__sac__shield__s1"  # the train-pool best seed
    cfg = (tmp_path / "dest" / "sac_M_v1_config.yaml").read_text()
    assert "run M__sac__shield__s1" in cfg and "commit abc123" in cfg
    assert "Chosen on reaching/train" in cfg and "reaching/test: success 0.00" in cfg
    assert yaml.safe_load(cfg) == {"algo": "sac", "env": {"letter": "M"}}
    assert (tmp_path / "dest" / "sac_M_v1_vecnormalize.pkl").read_bytes() == b"stats"


def test_ship_needs_a_train_pool_setting(tmp_path):
    spec = dict(SUITE, eval={"episodes": 2, "seed": 0, "settings": [{"scenario": "reaching"}]})
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(spec))
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "benchmark.json").write_text(json.dumps({"rows": [], "runs": []}))
    with pytest.raises(SafeShieldError, match="no train pool"):
        ship(load_suite(f), tmp_path / "out", tmp_path / "dest")
