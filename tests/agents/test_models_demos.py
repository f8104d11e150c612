"""The nominal policy on any demonstrations: the env's own (generated or from a file), K from
the letter's config or the path-length rule, the model cache keyed on the demonstrations."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import safeshield_env  # noqa: F401  (registers the env ids)
from policies.hsmm import HSMM
from policies.hsmm_mpc import HSMMMPCPolicy
from policies.jobs.cli import main
from policies.models import (
    N_STATES_RANGE,
    PATH_PER_STATE,
    default_n_states,
    load_policy_config,
    model_key,
    n_states_for,
)
from safeshield_env.task.letters import Demos, LetterTaskConfig, generate_demos, reference
from tests.conftest import write_letters_file

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

QUICK = {"n_restarts": 1, "max_iter": 20}


def _path_length(demos: Demos) -> float:
    ref, _ = reference(demos)
    return float(np.linalg.norm(np.diff(ref[:, :3], axis=0), axis=1).sum())


def test_letters_without_a_config_get_the_default_with_k_from_the_demos():
    cfg = load_policy_config("A")
    assert cfg.letter == "A" and cfg.n_states == "auto"
    shipped = load_policy_config("S")
    assert shipped.n_states == 8  # configs/policy/hsmm_S.yaml
    # the rest of the default equals the shipped letters' settings
    assert cfg.hsmm_kwargs() == shipped.hsmm_kwargs() and cfg.horizon == shipped.horizon
    demos = generate_demos("M")
    assert n_states_for(cfg, demos) == default_n_states(demos)
    assert n_states_for(shipped, demos) == 8


def test_k_rule_follows_the_path_length_within_its_bounds():
    lo, hi = N_STATES_RANGE
    for height, letter in ((0.28, "S"), (0.28, "M"), (0.5, "M"), (0.05, "C"), (2.0, "M")):
        demos = generate_demos(letter, LetterTaskConfig(height=height))
        k = default_n_states(demos)
        assert lo <= k <= hi
        expect = _path_length(demos) / PATH_PER_STATE
        if lo < expect < hi:
            assert abs(k - expect) <= 0.5
        else:
            assert k == (lo if expect <= lo else hi)
    small = default_n_states(generate_demos("M", LetterTaskConfig(height=0.2)))
    large = default_n_states(generate_demos("M", LetterTaskConfig(height=0.4)))
    assert large > small


def test_from_env_fits_on_the_env_demos_and_caches_by_content(tmp_path, monkeypatch):
    monkeypatch.setenv("SAFESHIELD_CACHE_DIR", str(tmp_path / "cache"))
    path = write_letters_file(tmp_path / "letters.npz")
    env = gym.make("SafeShield/DrawLetter-v0", letter="G", demos=str(path), human_motion=None)
    try:
        demos = env.unwrapped.demos
        cfg = load_policy_config("G", **QUICK)
        policy = HSMMMPCPolicy.from_env(env, replanning="none", policy_config=cfg)
        assert policy.model.n_states == default_n_states(demos)
        files = sorted((tmp_path / "cache").iterdir())
        assert [f.name for f in files] == [f"hsmm_G_{model_key(cfg, demos)}.npz"]
        # the HSMM was fitted on these demonstrations: it decodes them left to right
        probs, _ = policy.model.forward(demos[0])
        states = probs.argmax(axis=1)
        assert states[0] == 0 and states[-1] == policy.model.final_state_
        monkeypatch.setattr(HSMM, "fit", lambda *a, **k: pytest.fail("fitted again"))
        again = HSMMMPCPolicy.from_env(env, replanning="none", policy_config=cfg)
        np.testing.assert_array_equal(again.model.means_, policy.model.means_)
    finally:
        env.close()
    # other demonstrations of the same letter: another key, another model
    other = write_letters_file(tmp_path / "other.npz", n_demos=4)
    env = gym.make("SafeShield/DrawLetter-v0", letter="G", demos=str(other), human_motion=None)
    try:
        assert model_key(cfg, env.unwrapped.demos) != model_key(cfg, demos)
    finally:
        env.close()


def test_fit_hsmm_takes_demos_and_from_env_then_loads_that_model(tmp_path, monkeypatch, capsys):
    path = write_letters_file(tmp_path / "letters.npz")
    quick = tmp_path / "quick.yaml"
    quick.write_text("letter: A\nn_restarts: 1\nmax_iter: 20\n")
    argv = ["fit-hsmm", "--letter", "A", "--demos", str(path), "--config", str(quick)]
    assert main(argv + ["--cache-dir", str(tmp_path / "c")]) == 0
    assert "HSMM A" in capsys.readouterr().out
    monkeypatch.setattr(HSMM, "fit", lambda *a, **k: pytest.fail("fitted again"))
    env = gym.make("SafeShield/DrawLetter-v0", letter="A", demos=str(path), human_motion=None)
    try:
        cfg = load_policy_config(str(quick))
        policy = HSMMMPCPolicy.from_env(env, policy_config=cfg, cache_dir=str(tmp_path / "c"))
        assert policy.model.n_states == default_n_states(env.unwrapped.demos)
    finally:
        env.close()
