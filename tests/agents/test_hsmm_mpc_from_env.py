"""``HSMMMPCPolicy.from_env`` on the env's bare defaults, as ``safeshield evaluate --policy
hsmm-mpc`` builds it: it must draw S, M and C to the env's success test, unshielded and under
the default shield, with the settings the reproduction (``safeshield reproduce``) uses.

The bug this pins: ``from_env`` defaulted to C2 (``replanning="paper"``), the paper's baseline
whose via-points around the expected occupancy pull the plan off the letter. Every letter then
timed out (v1, default human: tracking error at the end 0.27 / 0.06 / 0.08 m unshielded,
0.28 / 0.22 / 0.18 m with 292 / 294 / 301 interventions under the default shield), while the
reproduction's C3 drew them all.
"""

from __future__ import annotations

import importlib
import inspect

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env
from policies.hsmm_mpc import DEFAULT_REPLANNING, HSMMMPCPolicy
from policies.models import load_policy_config
from safeshield_env import (
    DRAW_LETTER_V1_ID,
)
from safeshield_env.envs.make import make_env
from safeshield_env.rollout import run_episodes

LETTERS = ("S", "M", "C")


def _reproduce():
    """The reproduction's module (policies.jobs.experiments; policies.experiments before)."""
    for name in ("policies.jobs.experiments.reproduce", "policies.experiments.reproduce"):
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError:
            continue
    pytest.skip("the reproduction's module is not importable")


# -- fast: the defaults are the reproduction's -----------------------------------------------
def test_from_env_defaults_to_the_reproductions_c3():
    """One source of truth: from_env's default replanning is the reproduction's C3 mode."""
    reproduce = _reproduce()
    default = inspect.signature(HSMMMPCPolicy.from_env).parameters["replanning"].default
    assert default == DEFAULT_REPLANNING == reproduce.REPLANNING["C3"] == "shield"


@pytest.mark.parametrize("letter", LETTERS)
def test_from_env_loads_the_policy_config_the_reproduction_uses(letter):
    """from_env loads ``load_policy_config(letter)``; the reproduction the same with its
    experiment's overrides (none in the default experiment)."""
    reproduce = _reproduce()
    cfg = reproduce.load_experiment()
    assert load_policy_config(letter, **cfg.policy) == load_policy_config(letter)


# -- slow: one episode per letter and setting (an HSMM fit of 5-9 s each, then shield kernels) --
@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("models"))


def _episode(env, policy) -> tuple[dict, int, int, bool]:
    """One episode from reset(seed=0): the last info, steps, interventions, terminated."""
    obs, _ = env.reset(seed=0)
    policy.reset()
    steps = interventions = 0
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        steps += 1
        interventions += int(info.get("cost_intervention", 0.0) > 0.0)
        if terminated or truncated:
            return info, steps, interventions, bool(terminated)


SETTINGS = {
    # evaluate --no-shield on the v1 id
    "v1": lambda letter: gym.make(safeshield_env.DRAW_LETTER_V1_ID, letter=letter),
    # the v1 shielded id with the default shield
    "v1-shielded": lambda letter: gym.make(
        safeshield_env.DRAW_LETTER_SHIELDED_V1_ID, letter=letter
    ),
    # evaluate --policy hsmm-mpc (make_env's default id, v0; the shield on for --policy)
    "v0-shielded": lambda letter: make_env(
        shield=True, env_id=safeshield_env.ENV_ID, letter=letter
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("setting", list(SETTINGS))
@pytest.mark.parametrize("letter", LETTERS)
def test_from_env_on_the_env_defaults_draws_the_letter(letter, setting, cache):
    env = SETTINGS[setting](letter)
    try:
        policy = HSMMMPCPolicy.from_env(env, cache_dir=cache)
        assert policy.replanning == DEFAULT_REPLANNING
        assert policy.config == load_policy_config(letter)
        info, steps, interventions, terminated = _episode(env, policy)
    finally:
        env.close()
    assert terminated and info["is_success"], (
        f"{letter} {setting}: no success after {steps} steps, tracking error "
        f"{info['tracking_error']:.3f} m, {interventions} interventions"
    )
    assert info["tracking_error"] < 0.03  # at the letter's end point (success_tolerance)
    if "drawing_error" in info:  # v1 tests the drawing too
        assert np.isfinite(info["drawing_error"]) and info["drawing_error"] < 0.04


# -- v1: the reproduction's policy passes the drawing test ---------------------------------------


# C1 runs a whole shielded episode (~35 s): `make test` only; C0 stays in `make test-fast`
@pytest.mark.parametrize("condition", ["C0", pytest.param("C1", marks=pytest.mark.slow)])
def test_hsmm_mpc_passes_the_v1_drawing_test(condition):
    """The nominal policy, as ``safeshield reproduce`` builds it (seed 2: 123 interventions on C
    under the shield), meets v1's success, drawing test included."""
    from policies.hsmm_mpc import HSMMMPCPolicy
    from policies.jobs.experiments.reproduce import REPLANNING, _placement, load_experiment
    from policies.models import load_policy_config

    cfg = load_experiment()
    kw = {**cfg.env, "letter": "C"}
    if condition == "C0":
        kw["human_motion"] = None
        kw.pop("human_placement", None)
    else:
        kw["human_motion"] = cfg.human_motion
        kw["human_placement"] = _placement(cfg, 2)
    shield = None if condition == "C0" else {"config": cfg.shield}
    env = make_env(shield, env_id=DRAW_LETTER_V1_ID, **kw)
    policy = HSMMMPCPolicy.from_env(
        env,
        replanning=REPLANNING[condition],
        policy_config=load_policy_config("C", **cfg.policy),
    )
    infos = []
    (stats,) = run_episodes(
        env, policy, seed=cfg.seed + 2, on_step=lambda step: infos.append(step.info) and False
    )
    env.close()
    info = infos[-1]
    interventions = sum(int(i["cost_intervention"]) for i in infos)
    assert stats.steps < 600 and info["is_success"] and info["drawing_error"] < 0.01
    assert (interventions > 0) == (condition == "C1")
