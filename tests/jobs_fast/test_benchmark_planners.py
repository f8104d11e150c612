"""The benchmark's planner kinds: ``timed`` (the timed tracker) and ``oracle`` (the ceiling,
computed, never run, always unshielded), validated with clear errors; a suite without
learners needs no budget."""

from __future__ import annotations

import copy

import pytest
import yaml

from policies.jobs.benchmark.cells import reference_of, run_cell
from policies.jobs.benchmark.suite import Cell, load_suite
from safeshield_env.errors import ConfigError

SUITE = {
    "description": "planners",
    "shield": "default",
    "seeds": [0],
    "eval": {"episodes": 1, "seed": 50000, "settings": [{"scenario": "beside"}]},
    "tasks": {
        "M": {"env_id": "SafeShield/DrawLetter-v1", "env": {"max_episode_time": 1.0}},
        "reach": {"env_id": "SafeShield/Reach-v1", "env": {"max_episode_time": 1.0}},
    },
    "baselines": {
        "pd": {"kind": "pd", "shield": [True, False]},
        "timed": {"kind": "timed", "detours": [0.04]},
        "oracle": {"kind": "oracle", "margin": 0.02, "speed_cap": "reference"},
    },
}


def _load(tmp_path, data):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(data))
    return load_suite(f)


def test_planner_cells_and_the_oracle_unshielded(tmp_path):
    suite = _load(tmp_path, SUITE)
    assert suite.timesteps == 0  # no learners: no budget
    names = [c.name for c in suite.cells()]
    assert "M__oracle__noshield__s0" in names and "M__timed__shield__s0" in names
    assert not any(n.startswith("reach__") and ("oracle" in n or "timed" in n) for n in names)
    assert suite.baselines["oracle"].shields == (False,)
    assert reference_of(suite, "oracle") == "pd"  # not itself: it is not a run
    assert reference_of(suite, "timed") == "pd"


@pytest.mark.parametrize(
    ("baseline", "field"),
    [
        ({"kind": "oracle", "margin": -0.1}, "margin"),
        ({"kind": "oracle", "speed_cap": "fast"}, "speed_cap"),
        ({"kind": "timed", "detours": [0.0]}, "detours"),
        ({"kind": "timed", "detours": 0.05}, "detours"),
    ],
)
def test_bad_options_name_the_field(tmp_path, baseline, field):
    data = copy.deepcopy(SUITE)
    data["baselines"]["bad"] = baseline
    with pytest.raises(ConfigError, match=rf"baselines\.bad\.{field}"):
        _load(tmp_path, data)


def test_a_suite_with_learners_needs_a_budget(tmp_path):
    data = copy.deepcopy(SUITE)
    data["baselines"]["ppo"] = {"kind": "sb3", "algo": "ppo"}
    with pytest.raises(ConfigError, match="budget.timesteps"):
        _load(tmp_path, data)


def test_oracle_and_timed_cells_run(tmp_path):
    """The oracle's cell is computed from the episode's people: within 1 s the letter cannot be
    finished, so it fails at the limit with part of the path done and no contact; the timed
    tracker's cell runs like any other."""
    suite = _load(tmp_path, SUITE)
    oracle = run_cell(suite, Cell("M", "oracle", False, 0), tmp_path)
    (ep,) = oracle["evals"]["beside/test"]["episodes"]
    assert not ep["success"] and ep["time_s"] == pytest.approx(1.0)
    assert 0.0 < ep["progress"] < 1.0 and ep["contacts_while_moving"] == 0
    assert ep["seed"] == 50000 and oracle["kind"] == "oracle" and oracle["training"] is None
    timed = run_cell(suite, Cell("M", "timed", True, 0), tmp_path)
    (ep,) = timed["evals"]["beside/test"]["episodes"]
    assert ep["steps"] == 60 and 0.0 < ep["progress"] < 1.0
