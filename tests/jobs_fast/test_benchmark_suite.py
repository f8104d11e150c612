"""The benchmark's suites and statistics (``policies.jobs.benchmark.suite`` / ``stats`` /
``cells``): the statistics against a hand computation, the shipped suites, the suite files'
validation. The tiny suite run end to end is ``tests/jobs/test_benchmark_run.py``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from scipy.stats import bootstrap

from policies.jobs.benchmark.stats import iqm, performance_profile, stratified_bootstrap_ci
from policies.jobs.benchmark.suite import load_suite
from safeshield_env.errors import ConfigError

LEARNER = {"n_envs": 1, "n_steps": 64, "batch_size": 32, "n_epochs": 1}
TINY = {
    "description": "test suite",
    "shield": "default",
    "seeds": [0, 1],
    "budget": {"timesteps": 128},
    "checkpoint_every": 64,
    "train": {"scenario": "reaching", "pool": "train"},
    "eval": {
        "episodes": 2,
        "seed": 50000,
        "settings": [{"scenario": "reaching", "pool": "test"}, {"scenario": "beside"}],
    },
    # one second per episode keeps the test short (v1 episodes last 10 s by default)
    "tasks": {"M": {"env_id": "SafeShield/DrawLetter-v1", "env": {"max_episode_time": 1.0}}},
    "baselines": {
        "zero": {"kind": "zero"},
        "pd": {"kind": "pd", "shield": [True, False]},
        "ppo_lag": {"kind": "sb3", "algo": "ppolag", "config": "ppolag", "hyperparams": LEARNER},
    },
}


def test_iqm_and_intervals_by_hand():
    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    # constant strata: every replicate pools 5 x 0.3 and 3 x 0.7, whose middle four are
    # 0.3, 0.3, 0.3, 0.7
    assert stratified_bootstrap_ci([np.full(5, 0.3), np.full(3, 0.7)]) == pytest.approx((0.4, 0.4))
    x = np.random.default_rng(1).normal(size=20)
    lo, hi = stratified_bootstrap_ci([x], np.mean, reps=4000)
    ref = bootstrap((x,), np.mean, n_resamples=4000, method="percentile", random_state=0)
    assert lo == pytest.approx(ref.confidence_interval.low, abs=0.05)
    assert hi == pytest.approx(ref.confidence_interval.high, abs=0.05)
    np.testing.assert_allclose(
        performance_profile([0.0, 0.5, 1.0], [0.0, 0.5, 0.99]), [2 / 3, 1 / 3, 1 / 3]
    )


def test_shipped_suites_load_with_equal_budgets_and_enough_seeds():
    smoke, main_suite = load_suite("smoke"), load_suite("main")
    assert len(smoke.seeds) == 2 and smoke.eval_episodes == 2
    assert len(main_suite.seeds) >= 5
    assert {s for s, _ in main_suite.eval_settings} == {"reaching", "beside"}
    assert {p for _, p in main_suite.eval_settings} == {"train", "test"}
    assert any(b.learns and False in b.shields for b in main_suite.baselines.values())


@pytest.mark.parametrize(
    "change, field",
    [
        ({"seeds": [0, 0]}, "seeds"),
        ({"budget": {"timesteps": 0}}, "budget.timesteps"),
        ({"baselines": {"x": {"kind": "magic"}}}, "baselines.x.kind"),
        ({"baselines": {"x": {"kind": "sb3", "algo": "dqn"}}}, "baselines.x.algo"),
        ({"colour": 1}, "colour"),
    ],
)
def test_bad_suites_name_the_field(tmp_path, change, field):
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump({**TINY, **change}))
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_suite(f)


def test_completion_time_is_none_without_a_success():
    from policies.jobs.benchmark.cells import run_summary

    eps = [
        {"success": False, "tracking_error": 0.1, "interventions": 2, "stops": 1,
         "contacts_while_moving": 0, "contact_episode": False, "completion_time_s": None,
         "return": -1.0},
    ]  # fmt: skip
    s = run_summary(eps)
    assert s["completion_time_s"] is None and s["interventions"] == 2.0
    assert not any(isinstance(v, float) and math.isnan(v) for v in s.values())


def test_a_pilot_says_so_and_checks_its_overrides():
    suite = load_suite("smoke")
    assert suite.pilot() is suite
    p = suite.pilot(seeds=[3], timesteps=100)
    assert p.seeds == (3,) and p.timesteps == 100 and p.description.startswith("PILOT")
    with pytest.raises(ConfigError, match="--seeds"):
        suite.pilot(seeds=[1, 1])
