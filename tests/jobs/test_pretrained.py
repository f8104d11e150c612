"""The shipped agents (``policies/pretrained/``): each loads with its normalisation statistics
and run config, and one of them draws M under the shield, without a contact while moving."""

from __future__ import annotations

import pytest

from policies.jobs.rl.checkpoints import PRETRAINED_DIR, load_trained
from policies.jobs.rl.evaluate import evaluate

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

SHIPPED = sorted(p.stem for p in PRETRAINED_DIR.glob("*.zip"))


V1 = [n for n in SHIPPED if n.endswith("_v1")]


def test_agents_are_shipped():
    assert {"ppo_M", "sac_M"} <= set(SHIPPED)
    # the benchmark's choice per task (safeshield benchmark --suite main --ship)
    assert {n.rsplit("_", 2)[-2] for n in V1} == {"M", "reach"}


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_agent_loads_with_its_statistics(name):
    trained = load_trained(f"pretrained:{name}")
    assert trained.vecnormalize is not None  # found beside the model, not given
    assert trained.shield is True
    if name in V1:  # trained by the benchmark beside the reaching co-worker's train pool
        env = trained.env_kwargs
        assert env["env_id"].endswith("-v1") and env["scenario"] == "reaching"
        assert env["scenario_pool"] == "train"
        assert (PRETRAINED_DIR / f"{name}_benchmark.json").is_file()
    else:
        assert trained.env_kwargs["letter"] == "M"
        assert "human_jitter" in trained.env_kwargs  # evaluated on varied placements


@pytest.mark.parametrize("name", V1)
def test_v1_agent_plays_the_test_pool_under_the_shield(name):
    ev = evaluate(model=f"pretrained:{name}", episodes=1, seed=50000,
                  env_kwargs={"scenario_pool": "test"})  # fmt: skip
    assert ev.summary["shield"] is True and ev.summary["contacts_while_moving"] == 0


# one evaluation episode each (of reset seeds 0-9, on which PPO and SAC had 10 successes each)
@pytest.mark.parametrize("name, seed", [("ppo_M", 1), ("sac_M", 0)])
def test_shipped_agent_draws_m_under_the_shield(name, seed):
    ev = evaluate(model=f"pretrained:{name}", episodes=1, seed=seed)
    s = ev.summary
    assert s["shield"] is True  # as trained
    assert s["contacts_while_moving"] == 0
    assert s["success_rate"] == 1.0
