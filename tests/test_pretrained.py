"""The shipped agents (``policies/pretrained/``): each loads with its normalisation statistics
and run config, and one of them draws M under the shield, without a contact while moving."""

from __future__ import annotations

import pytest

from policies.rl.checkpoints import PRETRAINED_DIR, load_trained
from policies.rl.evaluate import evaluate

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

SHIPPED = sorted(p.stem for p in PRETRAINED_DIR.glob("*.zip"))


def test_agents_are_shipped():
    assert {"ppo_M", "sac_M"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_agent_loads_with_its_statistics(name):
    trained = load_trained(f"pretrained:{name}")
    assert trained.vecnormalize is not None  # found beside the model, not given
    assert trained.shield is True and trained.env_kwargs["letter"] == "M"
    assert "human_jitter" in trained.env_kwargs  # evaluated on varied placements


# one of the README's 10 evaluation episodes each (reset seeds 0-9): PPO and SAC 10 successes each
@pytest.mark.parametrize("name, seed", [("ppo_M", 1), ("sac_M", 0)])
def test_shipped_agent_draws_m_under_the_shield(name, seed):
    ev = evaluate(model=f"pretrained:{name}", episodes=1, seed=seed)
    s = ev.summary
    assert s["shield"] is True  # as trained
    assert s["contacts_while_moving"] == 0
    assert s["success_rate"] == 1.0
