"""``safeshield train`` trains on the v1 ids by default, with ``--scenario`` / ``--pool`` (env
``scenario=`` / ``scenario_pool=``) and ``--env-id``; the configs that reproduce a shipped v0
agent stay on v0; ``safeshield evaluate`` takes ``--scenario`` / ``--pool`` too."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import yaml

from policies.jobs.cli import POOLS, TRAIN_ENV_IDS, build_parser, main
from safeshield_env import DRAW_LETTER_V1_ID, ENV_ID, REACH_V1_ID, SHIELDED_IDS
from safeshield_env.config import CONFIG_DIR, config_names

#: Train configs that reproduce a shipped v0 agent (policies/pretrained/*_config.yaml name them:
#: ppo_M from ppo_M_shield, sac_M from sac_M_shield_blind, whose base is sac_M_shield).
V0_CONFIGS = {"ppo_M_shield", "sac_M_shield", "sac_M_shield_blind"}


def _env_id(name: str) -> str:
    from policies.jobs.rl.config import read_train_yaml

    return read_train_yaml(CONFIG_DIR / "train" / f"{name}.yaml")["env"].get("env_id", ENV_ID)


def test_shipped_train_configs_are_v1_but_those_of_the_shipped_v0_agents():
    for name in config_names("train"):
        want = ENV_ID if name in V0_CONFIGS else DRAW_LETTER_V1_ID
        assert _env_id(name) == want, name


def test_the_shipped_v0_agents_name_a_config_that_stays_v0():
    from policies.pretrained import PRETRAINED_DIR

    for f in PRETRAINED_DIR.glob("*_config.yaml"):
        data = yaml.safe_load(f.read_text())
        if data["env"].get("env_id", ENV_ID) == ENV_ID:  # a v0 agent
            first = f.read_text().splitlines()[0]
            assert any(f"--config {c} " in first for c in V0_CONFIGS), f


def test_train_parses_scenario_pool_and_env_id():
    args = build_parser().parse_args(
        ["train", "--algo", "ppo", "--scenario", "reaching", "--pool", "test", "--letter", "S"]
    )
    assert (args.scenario, args.pool, args.env_id) == ("reaching", "test", None)
    args = build_parser().parse_args(["train", "--algo", "sac", "--env-id", REACH_V1_ID])
    assert args.env_id == REACH_V1_ID and args.scenario is None
    assert set(POOLS) == {"train", "test", "all"}
    assert set(TRAIN_ENV_IDS) <= set(SHIELDED_IDS)
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--algo", "ppo", "--pool", "validation"])


@pytest.fixture
def captured(monkeypatch):
    """``train`` / ``evaluate`` replaced by recorders of their keyword arguments."""
    pytest.importorskip("stable_baselines3")
    import policies.jobs.rl.evaluate as rl_evaluate
    import policies.jobs.rl.train as rl_train

    calls: dict[str, dict] = {}

    def fake_train(algo, config, **kw):
        calls["train"] = {"algo": algo, "config": config, **kw}
        return SimpleNamespace(
            run_dir="r", model_path="m", num_timesteps=0, training={}, last_eval=None
        )

    def fake_evaluate(**kw):
        calls["evaluate"] = kw
        raise SystemExit(0)  # the table needs a real evaluation: stop here

    monkeypatch.setattr(rl_train, "train", fake_train)
    monkeypatch.setattr(rl_evaluate, "evaluate", fake_evaluate)
    return calls


def test_train_cli_passes_the_scenario_to_the_env(captured):
    assert main(["train", "--algo", "ppo", "--scenario", "reaching", "--pool", "test"]) == 0
    assert captured["train"]["env_overrides"] == {"scenario": "reaching", "scenario_pool": "test"}
    assert captured["train"]["config"] is None  # configs/train/ppo.yaml: v1
    main(["train", "--algo", "ppo", "--env-id", REACH_V1_ID, "--pool", "all"])
    assert captured["train"]["env_overrides"] == {"env_id": REACH_V1_ID, "scenario_pool": "all"}


def test_evaluate_cli_passes_the_scenario_to_the_env(captured):
    with pytest.raises(SystemExit):
        main(["evaluate", "--policy", "zero", "--scenario", "placed", "--pool", "test"])
    assert captured["evaluate"]["env_kwargs"] == {"scenario": "placed", "scenario_pool": "test"}


@pytest.mark.parametrize(
    ("env_id", "shield", "built"),
    [
        (None, True, "SafeShield/DrawLetterShielded-v1"),
        (None, False, DRAW_LETTER_V1_ID),
        (REACH_V1_ID, True, "SafeShield/ReachShielded-v1"),
    ],
)
def test_the_default_train_config_builds_a_v1_env_with_the_scenario(env_id, shield, built):
    pytest.importorskip("stable_baselines3")
    from policies.jobs.rl.config import load_train_config
    from policies.learners.envs import training_env_fn

    over = {"scenario": "reaching", "scenario_pool": "test"}
    if env_id:
        over["env_id"] = env_id
    cfg = load_train_config("ppo", shield=shield, env_overrides=over)
    env = training_env_fn(cfg.env, cfg.shield.shield_arg())()
    try:
        assert env.spec.id == built
        human = env.unwrapped.cfg.human
        assert (human.scenario, human.pool) == ("reaching", "test")
        env.reset(seed=0)
    finally:
        env.close()


@pytest.mark.slow
def test_a_tiny_v1_run_with_a_scenario(tmp_path):
    """64 PPO steps on SafeShield/DrawLetterShielded-v1 beside the reaching scenario's test
    pool: the run's config records the v1 id and the scenario (``--resume`` reads them)."""
    pytest.importorskip("stable_baselines3")
    from policies.jobs.rl.train import train

    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "base: ppo\n"
        f"{ENV_ID}: {{n_timesteps: 64, n_envs: 1, n_steps: 64, batch_size: 32, n_epochs: 1,"
        ' policy_kwargs: "dict(net_arch=[8])"}\n'
        f"{SHIELDED_IDS[ENV_ID]}: {{n_timesteps: 64, n_envs: 1, n_steps: 64, batch_size: 32,"
        ' n_epochs: 1, policy_kwargs: "dict(net_arch=[8])"}\n'
        "train: {eval_freq: 0, checkpoint_freq: 0}\n"
    )
    over = {"scenario": "reaching", "scenario_pool": "test"}
    res = train("ppo", cfg, out=tmp_path / "run", env_overrides=over)
    assert res.num_timesteps == 64
    saved = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["env"]
    assert saved["env_id"] == DRAW_LETTER_V1_ID and saved["scenario_pool"] == "test"
