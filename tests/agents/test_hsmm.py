"""HSMM: EM, recovery of a known model, forward variable, prediction, persistence, cache."""

from __future__ import annotations

import json

import numpy as np
import pytest

from policies.hsmm import HSMM
from policies.models import (
    HSMMPolicyConfig,
    get_model,
    load_policy_config,
    model_key,
)
from safeshield_env.errors import ConfigError, DemoDataError, SafeShieldError
from safeshield_env.task.letters import LETTERS, Demos, LetterTaskConfig, generate_demos

# A known left-to-right HSMM in 2-D: three well separated Gaussians, Gaussian durations.
KNOWN = {
    "means": np.array([[0.0, 0.0], [3.0, 1.0], [6.0, 0.0]]),
    "covariances": np.array(
        [
            [[0.30, 0.10], [0.10, 0.20]],
            [[0.20, -0.05], [-0.05, 0.25]],
            [[0.25, 0.0], [0.0, 0.15]],
        ]
    ),
    "priors": np.array([1.0, 0.0, 0.0]),
    "transitions": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]),
    "duration_means": np.array([20.0, 30.0, 25.0]),
    "duration_stds": np.array([2.0, 3.0, 2.0]),
}


@pytest.fixture(scope="module")
def known() -> HSMM:
    return HSMM.from_params(**KNOWN, observe="state")


@pytest.fixture(scope="module")
def known_data(known) -> tuple[list[np.ndarray], list[np.ndarray]]:
    rng = np.random.default_rng(11)
    draws = [known.sample(rng) for _ in range(40)]
    return [x for x, _ in draws], [s for _, s in draws]


@pytest.fixture(scope="module")
def letter_c():
    demos = generate_demos("C", seed=0)
    return demos, HSMM(6, n_restarts=2, reg=3e-3, seed=0).fit(demos)


def _stepwise(model: HSMM, alpha: np.ndarray, n: int) -> np.ndarray:
    """Reference prediction: the duration-buffer recursion run step by step."""
    p, a = model.duration_pmf, model.transitions_
    out = []
    for _ in range(n):
        nxt = np.zeros_like(alpha)
        nxt[:, :-1] = alpha[:, 1:]
        nxt += (alpha[:, 0] @ a)[:, None] * p
        alpha = nxt
        out.append(alpha.sum(1))
    return np.array(out)


# --- learning ------------------------------------------------------------------------------


def test_em_never_lowers_the_penalised_log_likelihood():
    demos = generate_demos("S", seed=1)
    model = HSMM(8, n_restarts=2, max_iter=60, tol=0.0, reg=3e-3, seed=3).fit(demos)
    hist = np.array(model.history_)
    assert len(hist) >= 30
    assert np.all(np.diff(hist) >= -1e-6 * np.abs(hist[1:]))
    assert hist[-1] > hist[0] + 100  # it does improve, not just stay flat
    assert len(model.restart_log_likelihoods_) == 2
    assert model.log_likelihood_ == max(model.restart_log_likelihoods_)
    assert model.log_likelihood_ == pytest.approx(model.hmm_log_likelihood(demos), rel=1e-9)


def test_plain_maximum_likelihood_em_is_monotone(known_data):
    xs, _ = known_data
    model = HSMM(3, n_restarts=1, max_iter=40, tol=0.0, reg=0.0, observe="state", seed=0)
    model.fit(xs, starts_at_rest=[True] * len(xs), ends_at_rest=[True] * len(xs))
    hist = np.array(model.history_)  # with reg = 0 this is the data log-likelihood itself
    assert np.all(np.diff(hist) >= -1e-6 * np.abs(hist[1:]))
    assert hist[-1] == pytest.approx(model.log_likelihood_)


def test_parameters_of_a_known_hsmm_are_recovered(known_data):
    xs, _ = known_data
    model = HSMM(3, n_restarts=3, reg=1e-4, observe="state", seed=0)
    model.fit(xs, starts_at_rest=[True] * len(xs), ends_at_rest=[True] * len(xs))
    n_per_state = 40 * np.array([20, 30, 25])
    for k in range(3):  # states come out in time order, so no permutation to undo
        se = np.sqrt(np.diag(KNOWN["covariances"][k]) / n_per_state[k])
        assert np.all(np.abs(model.means_[k] - KNOWN["means"][k]) < 5 * se + 1e-3)
        assert np.allclose(model.covariances_[k], KNOWN["covariances"][k], atol=0.04)
    assert np.allclose(model.duration_means_, KNOWN["duration_means"], atol=1.5)
    # The fitted spread adds the duration_reg prior in quadrature: compare what remains.
    bare = np.sqrt(np.maximum(model.duration_stds_**2 - (0.1 * model.duration_means_) ** 2 - 1, 0))
    assert np.allclose(bare, KNOWN["duration_stds"], atol=1.0)
    assert np.allclose(model.transitions_, KNOWN["transitions"], atol=1e-6)
    assert model.final_state_ == 2
    assert model.priors_[0] > 0.99
    assert model.d_max_ >= np.max(model.duration_means_ + 4 * model.duration_stds_)


def test_bad_inputs_name_the_input():
    with pytest.raises(ConfigError, match="n_states"):
        HSMM(0)
    with pytest.raises(ConfigError, match="reg"):
        HSMM(3, reg=-1.0)
    with pytest.raises(ConfigError, match="observe"):
        HSMM(3, observe="velocity")
    with pytest.raises(DemoDataError, match="no demonstrations"):
        HSMM(3).fit([])
    with pytest.raises(DemoDataError, match=r"demos\[1\]: dimension 4"):
        HSMM(2).fit([np.zeros((10, 6)), np.zeros((10, 4))])
    bad = np.ones((10, 6))
    bad[3, 2] = np.nan
    with pytest.raises(DemoDataError, match=r"demos\[0\]: NaN"):
        HSMM(2).fit([bad])
    with pytest.raises(DemoDataError, match="starts_at_rest"):
        HSMM(2).fit([np.random.default_rng(0).normal(size=(20, 6))], starts_at_rest=[True, True])
    with pytest.raises(SafeShieldError, match="not fitted"):
        HSMM(3).filter()


def test_from_params_validates(known):
    with pytest.raises(SafeShieldError, match="'transitions'"):
        HSMM.from_params(**{**KNOWN, "transitions": np.full((3, 3), 1 / 3)})
    with pytest.raises(SafeShieldError, match="'covariances'"):
        HSMM.from_params(**{**KNOWN, "covariances": -KNOWN["covariances"]})
    with pytest.raises(SafeShieldError, match="'priors'"):
        HSMM.from_params(**{**KNOWN, "priors": np.array([0.5, 0.0, 0.0])})
    odd = {**KNOWN, "means": np.zeros((3, 3)), "covariances": np.stack([np.eye(3)] * 3)}
    with pytest.raises(SafeShieldError, match="even dimension"):
        HSMM.from_params(**odd)  # observing 'position' needs xi = [x, xdot]
    assert HSMM.from_params(**odd, observe="state").dim == 3
    assert known.final_state_ == 2


# --- forward variable ------------------------------------------------------------------------


def test_forward_variable_sums_to_one_and_follows_the_states_in_order(letter_c):
    demos, model = letter_c
    for demo in demos.full:
        probs, loglik = model.forward(demo)
        assert np.allclose(probs.sum(1), 1.0, atol=1e-12)
        assert np.isfinite(loglik)
        s = probs.argmax(1)
        assert s[0] == 0 and s[-1] == model.final_state_
        assert np.all(np.diff(s) >= 0)  # moves through the states in order
        assert len(np.unique(s)) >= model.n_states - 1


def test_forward_variable_tracks_the_true_states_of_a_known_hsmm(known, known_data):
    xs, states = known_data
    hits = total = 0
    for x, s in zip(xs[:10], states[:10]):
        probs, _ = known.forward(x)
        hits += int(np.sum(probs.argmax(1) == s))
        total += len(s)
    assert hits / total > 0.97


def test_prediction_equals_the_stepwise_recursion(known, letter_c):
    _, model = letter_c
    for m, demo in ((known, known.sample(np.random.default_rng(0))[0]), (model, None)):
        f = m.filter()
        p0 = f.predict_probabilities(40)
        alpha0 = m.priors_[:, None] * m.duration_pmf
        ref0 = np.concatenate([m.priors_[None], _stepwise(m, alpha0, 39)])
        assert np.allclose(p0, ref0, atol=1e-12)
        xs = demo if demo is not None else letter_c[0].full[0]
        for x in xs[:25]:
            f.update(x)
        for n in (1, 7, 50, m.d_max_ + 30):
            assert np.allclose(f.predict_probabilities(n), _stepwise(m, f.alpha, n), atol=1e-12)
        assert np.array_equal(f.predict(50), _stepwise(m, f.alpha, 50).argmax(1))


def test_prediction_switches_states_after_their_durations(known):
    f = known.filter()
    f.update(KNOWN["means"][0])  # at the start of state 0
    seq = f.predict(70)
    switch01 = int(np.argmax(seq == 1))
    switch12 = int(np.argmax(seq == 2))
    assert abs(switch01 + 1 - 20) <= 2  # state 0 lasts ~20 steps (it began one step ago)
    assert abs(switch12 - switch01 - 30) <= 3


def _numpy_update(m: HSMM, alpha, xi):
    """Reference of HSMMFilter.update (the numpy recursion it compiles)."""
    p, a = m.duration_pmf, m.transitions_
    if alpha is None:
        pred = m.priors_[:, None] * p
    else:
        pred = np.zeros_like(alpha)
        pred[:, :-1] = alpha[:, 1:]
        pred += (alpha[:, 0] @ a)[:, None] * p
    marg = pred.sum(1)
    if not np.all(np.isfinite(xi)):
        return pred / marg.sum()
    maha2 = m.mahalanobis2(xi)
    ll = m.log_likelihoods(xi)
    near = m.gate is None or maha2.min() <= m.gate**2
    w = np.exp(ll - ll.max())
    s = marg @ w
    if near and ll.max() >= m.min_loglik and s > 0:
        return pred * (w / s)[:, None]
    return pred / marg.sum()


def test_update_equals_the_numpy_recursion(letter_c):
    demos, model = letter_c
    rng = np.random.default_rng(3)
    for gate in (None, 3.0):
        m = HSMM.from_params(
            **{
                k: getattr(model, k + "_")
                for k in (
                    "means",
                    "covariances",
                    "priors",
                    "transitions",
                    "duration_means",
                    "duration_stds",
                )
            },
            gate=gate,
        )
        xs = list(demos.full[0][::3]) + [rng.normal(0, 1, 6), np.full(6, np.nan)]
        xs += list(demos.full[1][::5] + rng.normal(0, 0.01, demos.full[1][::5].shape))
        f = m.filter()
        alpha = None
        for x in xs:
            want = _numpy_update(m, alpha, x)
            got = f.update(x)
            np.testing.assert_allclose(f.alpha, want, rtol=1e-10, atol=1e-15)
            np.testing.assert_allclose(got, want.sum(1), rtol=1e-10, atol=1e-15)
            alpha = f.alpha


def test_pause_freezes_the_forward_variable(letter_c):
    demos, model = letter_c
    f = model.filter()
    for x in demos.full[0][:30]:
        f.update(x)
    before, seq = f.alpha, f.predict(50)
    f.paused = True
    for x in demos.full[0][30:60]:
        f.update(x)
    assert np.array_equal(f.alpha, before)
    assert np.array_equal(f.predict(50), seq)
    f.paused = False
    f.update(demos.full[0][30])
    assert not np.array_equal(f.alpha, before)
    f.reset()
    assert f.alpha is None and not f.paused
    assert model.filter().alpha is None  # the state is the filter's, not the model's


def test_far_or_invalid_measurement_keeps_the_prediction(letter_c):
    demos, model = letter_c
    f = model.filter()
    for x in demos.full[0][:40]:
        f.update(x)
    expect = _stepwise(model, f.alpha, 1)[0]
    alpha = f.alpha
    f.update(demos.full[0][40] + np.array([5.0, 5.0, 5.0, 0, 0, 0]))  # far from every state
    assert np.allclose(f.state_probabilities, expect, atol=1e-12)
    f.set_alpha(alpha)
    f.update(np.full(6, np.nan))
    assert np.allclose(f.state_probabilities, expect, atol=1e-12)
    # Without the gate, a likelihood that underflows everywhere falls back as well.
    model.gate = None
    f.set_alpha(alpha)
    f.update(demos.full[0][40] + 1e3)
    assert np.allclose(f.state_probabilities, expect, atol=1e-12)
    assert np.all(np.isfinite(f.alpha))
    model.gate = 8.0


def test_set_alpha_validates(letter_c):
    _, model = letter_c
    f = model.filter()
    with pytest.raises(SafeShieldError, match="alpha"):
        f.set_alpha(np.ones((2, 2)))
    with pytest.raises(SafeShieldError, match="alpha"):
        f.set_alpha(-np.ones((model.n_states, model.d_max_)))
    f.set_alpha(None)
    assert f.alpha is None


# --- persistence -----------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_save_load_round_trip(tmp_path, letter_c, suffix):
    demos, model = letter_c
    path = model.save(tmp_path / f"model{suffix}")
    loaded = HSMM.load(path)
    for name in (
        "means",
        "covariances",
        "priors",
        "transitions",
        "hmm_transitions",
        "duration_means",
        "duration_stds",
    ):
        assert np.array_equal(getattr(loaded, name + "_"), getattr(model, name + "_")), name
    assert loaded.final_state_ == model.final_state_ and loaded.d_max_ == model.d_max_
    assert loaded.history_ == model.history_
    assert loaded.log_likelihood_ == model.log_likelihood_
    assert (loaded.observe, loaded.gate, loaded.reg) == (model.observe, model.gate, model.reg)
    filters = [model.filter(), loaded.filter()]
    for f in filters:
        for x in demos.full[1][:50]:
            f.update(x)
    assert np.array_equal(filters[1].predict(50), filters[0].predict(50))
    assert np.allclose(filters[1].alpha, filters[0].alpha, atol=1e-14)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:  # readable without pickle
            assert json.loads(str(z["meta"]))["n_states"] == model.n_states


def test_load_errors_name_the_file_and_entry(tmp_path, letter_c):
    _, model = letter_c
    with pytest.raises(SafeShieldError, match="missing.npz not found"):
        HSMM.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, meta=np.array(json.dumps({"format": 1})), means=model.means_)
    with pytest.raises(SafeShieldError, match=r"bad.npz: array 'covariances' missing"):
        HSMM.load(bad)
    data = model.to_dict()
    data["transitions"] = [[1.0]]
    js = tmp_path / "bad.json"
    js.write_text(json.dumps(data))
    with pytest.raises(SafeShieldError, match=r"bad.json.*'transitions'"):
        HSMM.load(js)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"junk")
    with pytest.raises(SafeShieldError, match="junk.npz"):
        HSMM.load(junk)


# --- configs and the model cache -------------------------------------------------------------


@pytest.mark.parametrize("letter", LETTERS)
def test_policy_configs_load(letter):
    cfg = load_policy_config(letter)
    assert cfg.letter == letter and cfg.horizon == 50 and cfg.R == 1e-8
    assert cfg.c_x == 2e-3 and cfg.c_xdot == 0.0 and cfg.via_steps == (10, 20)
    assert load_policy_config(letter, n_states=4).n_states == 4


def test_policy_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="policy.*bogus"):
        load_policy_config("S", bogus=1)
    with pytest.raises(ConfigError, match="policy.n_states"):
        load_policy_config("S", n_states="many")
    with pytest.raises(ConfigError, match="via_steps"):
        HSMMPolicyConfig(letter="S", n_states=5, via_steps=(10, 60))
    with pytest.raises(ConfigError, match="letter"):
        HSMMPolicyConfig(letter="Z_1", n_states=5)
    with pytest.raises(ConfigError, match="n_states"):
        HSMMPolicyConfig(letter="Z", n_states=1)
    with pytest.raises(ConfigError, match="unknown policy config"):
        load_policy_config("no_such_config")


def test_get_model_fits_once_then_loads_from_the_cache(tmp_path, monkeypatch):
    cfg = HSMMPolicyConfig(letter="C", n_states=5, n_restarts=1, max_iter=15)
    demos = generate_demos("C")
    first = get_model(demos, cfg, cache_dir=tmp_path)
    files = sorted(tmp_path.iterdir())
    assert len(files) == 1 and files[0].name == f"hsmm_C_{model_key(cfg, demos)}.npz"

    def no_fit(self, *args, **kwargs):
        raise AssertionError("fitted again instead of loading the cache")

    monkeypatch.setattr(HSMM, "fit", no_fit)
    again = get_model(generate_demos("C"), cfg, cache_dir=tmp_path)  # equal content: cached
    assert np.array_equal(again.means_, first.means_)
    monkeypatch.undo()
    # Anything the fit depends on changes the key: another file, not a stale model.
    other_task = generate_demos("C", LetterTaskConfig(height=0.2))
    assert model_key(cfg, other_task) != model_key(cfg, demos)
    nudged = Demos([d.copy() for d in demos], "C", demos.is_full, demos.dt, "test")
    nudged[1][5, 0] += 1e-9
    assert model_key(cfg, nudged) != model_key(cfg, demos)
    assert model_key(HSMMPolicyConfig(letter="C", n_states=6), demos) != model_key(cfg, demos)
    quick = HSMMPolicyConfig(letter="C", n_states=4, n_restarts=1, max_iter=5)
    get_model(demos, quick, cache_dir=tmp_path)
    assert len(list(tmp_path.iterdir())) == 2
    with pytest.raises(SafeShieldError, match="letter 'C'"):
        get_model(generate_demos("S"), cfg, cache_dir=tmp_path)


def test_fit_on_the_real_handwriting(shared_data):
    """pbdlib's handwritten letters (../shared/data/letters) fit and decode like generated ones."""
    from safeshield_env.task.letters import load_demo_file

    demos = load_demo_file("C", shared_data / "letters" / "pbdlib_2Dletters_SMC.npz")
    model = HSMM(6, n_restarts=1, max_iter=30, seed=0).fit(demos)
    assert np.isfinite(model.log_likelihood_)
    probs, loglik = model.forward(demos[0])
    np.testing.assert_allclose(probs.sum(axis=1), 1.0, atol=1e-9)
    states = probs.argmax(axis=1)
    assert states[0] == 0 and np.all(np.diff(states) >= 0)  # left to right through the letter
    assert np.isfinite(loglik)
