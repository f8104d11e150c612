"""RL baselines: tiny shielded PPO/SAC runs, Ctrl-C + resume, the executed-action replay buffer,
config validation, ``safeshield evaluate`` output, and rl_zoo3-style ``--gym-packages`` import.

Runs are a few hundred to a couple of thousand steps with 16-unit networks: they check that the
machinery works (files, counts, statistics), not that anything learns.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback

from policies.jobs.cli import main as cli_main
from policies.jobs.rl import checkpoints
from policies.jobs.rl import config as rl_config
from policies.jobs.rl import train as rl_train
from policies.jobs.rl.evaluate import SUMMARY_KEYS, evaluate
from policies.learners import buffers, envs
from safeshield_env import ENV_ID, SHIELDED_ENV_ID
from safeshield_env.errors import ConfigError, SafeShieldError
from tests.conftest import REPO

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

TINY_NET = "dict(net_arch=[16, 16])"


def write_config(
    path: Path,
    algo: str,
    hyper: dict,
    shield: dict | None = None,
    train: dict | None = None,
    env: dict | None = None,
) -> Path:
    base = {"n_timesteps": 512, "policy": "MlpPolicy", "n_envs": 1, "policy_kwargs": TINY_NET}
    if algo == "ppo":
        base.update(n_steps=128, batch_size=64, n_epochs=1)
    else:
        base.update(buffer_size=2000, learning_starts=100, batch_size=32)
    data = {
        ENV_ID: {**base, **hyper},
        "env": {"letter": "C", **(env or {})},
        "shield": {"enabled": True, **(shield or {})},
        "train": {"eval_freq": 0, "checkpoint_freq": 0, "log_interval": 1, **(train or {})},
    }
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


class InterruptAt(BaseCallback):
    """Raises KeyboardInterrupt (as Ctrl-C does) once ``num_timesteps`` reaches ``at``."""

    def __init__(self, at: int):
        super().__init__()
        self.at = at

    def _on_training_start(self) -> None:
        # learn() has reset the env already, so the statistics include that one observation
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            self.start_rms = copy.deepcopy(vn.obs_rms)
            self.reset_obs = vn.get_original_obs().copy()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True


class RecordBufferWrites(BaseCallback):
    """Off-policy: on_step runs right before the transition is stored at ``replay_buffer.pos``;
    remember what should land there (the buffer action, or the executed one on interventions)."""

    def __init__(self):
        super().__init__()
        self.rows: dict[int, tuple[bool, np.ndarray, np.ndarray]] = {}

    def _on_step(self) -> bool:
        info = self.locals["infos"][0]
        pos = self.model.replay_buffer.pos
        sh = info["shield"]
        self.rows[pos] = (
            bool(sh["intervened"]),
            self.locals["buffer_actions"][0].copy(),
            np.asarray(sh["executed_action"], dtype=np.float32),
        )
        return True


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory) -> rl_train.TrainResult:
    """Shielded PPO, 2 envs in subprocesses, VecNormalize, periodic eval and checkpoints."""
    d = tmp_path_factory.mktemp("ppo")
    cfg = write_config(
        d / "ppo.yaml",
        "ppo",
        {"n_timesteps": 2048, "n_envs": 2, "n_steps": 512, "normalize": True},
        train={"eval_freq": 1024, "eval_episodes": 1, "checkpoint_freq": 1024},
    )
    return rl_train.train("ppo", cfg, out=d / "run")


def test_ppo_shielded_run_writes_loadable_model(ppo_run):
    run = ppo_run.run_dir
    assert ppo_run.num_timesteps == 2048
    for f in (
        "config.yaml",
        "final_model.zip",
        "final_model_vecnormalize.pkl",
        "best_model.zip",
        "best_model_vecnormalize.pkl",
        "evaluations.json",
        "train_summary.json",
    ):
        assert (run / f).is_file(), f
    assert [h["timesteps"] for h in json.loads((run / "evaluations.json").read_text())] == [
        1024,
        2048,
    ]
    assert [c.steps for c in checkpoints.list_checkpoints(run / "checkpoints")] == [1024, 2048]
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = set(EventAccumulator(str(run / "tb")).Reload().Tags()["scalars"])
    assert {
        "shield/interventions",
        "shield/stops",
        "safety/contacts_while_moving",
        "safety/contacts_while_moving_total",
        "rollout/success",
        "eval/return_mean",
        "eval/contacts_while_moving",
        "eval/interventions_mean",
    } <= tags
    header = (run / "monitor" / "0.monitor.csv").read_text().splitlines()[1]
    assert header.split(",")[3:] == list(envs.EPISODE_KEYS)

    trained = checkpoints.load_trained(run / "final_model.zip")
    assert trained.algo == "ppo" and isinstance(trained.policy.model, PPO)
    assert trained.vecnormalize == run / "final_model_vecnormalize.pkl"
    assert trained.config is not None and trained.config.shield.enabled
    obs = np.zeros(32, dtype=np.float32)
    action, _ = trained.policy.predict(obs)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1)
    # the saved statistics are applied: normalised input differs from the raw one
    assert not np.allclose(trained.policy.vec_normalize.normalize_obs(obs), obs)


def test_evaluate_model_cli_json_last_line(ppo_run, capsys):
    model = ppo_run.run_dir / "final_model.zip"
    assert cli_main(["evaluate", "--model", str(model), "--episodes", "2", "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    summary = json.loads(lines[-1])
    assert set(SUMMARY_KEYS) <= set(summary)
    assert summary["episodes"] == 2 and summary["shield"] is True  # as trained
    assert summary["contacts_while_moving"] == 0
    rows = [ln for ln in lines if ln.split()[:1] in (["0"], ["1"])]
    assert len(rows) == 2  # one table row per episode


def test_evaluate_takes_a_run_folder(ppo_run, capsys):
    # --model RUN_DIR: the run's final_model.zip, as train wrote it
    argv = ["evaluate", "--model", str(ppo_run.run_dir), "--episodes", "1", "--json"]
    assert cli_main(argv) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["episodes"] == 1 and summary["shield"] is True  # the run's config was read
    assert checkpoints.run_model(ppo_run.run_dir) == ppo_run.model_path


def test_stochastic_evaluate_is_reproducible_from_its_seed(ppo_run):
    model = ppo_run.run_dir / "final_model.zip"

    def returns(seed: int) -> list[float]:
        ev = evaluate(model=model, episodes=1, seed=seed, deterministic=False)
        return [e.return_ for e in ev.episodes]

    first = returns(5)
    assert returns(5) == first  # the same sampled actions from the same seed
    assert returns(6) != first


def test_evaluate_named_policy_and_out_file(tmp_path, capsys):
    out = tmp_path / "ev.json"
    argv = [
        "evaluate",
        "--policy",
        "random",
        "--no-shield",
        "--episodes",
        "2",
        "--letter",
        "S",
        "--seed",
        "3",
        "--json",
        "--out",
        str(out),
    ]
    assert cli_main(argv) == 0
    last = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    saved = json.loads(out.read_text())
    assert saved["summary"] == last and last["shield"] is False and last["policy"] == "random"
    assert [e["seed"] for e in saved["episodes"]] == [3, 4]
    assert saved["env_kwargs"] == {"letter": "S"}
    assert last["return_mean"] == pytest.approx(np.mean([e["return"] for e in saved["episodes"]]))


def test_hsmm_mpc_policy_is_imported_lazily(monkeypatch):
    import types

    from policies.jobs.rl import evaluate as ev
    from policies.scripted import zero_policy

    monkeypatch.setitem(sys.modules, "policies.hsmm_mpc", None)  # import fails
    with pytest.raises(ImportError, match="policies.hsmm_mpc"):
        ev.evaluate(policy="hsmm-mpc", shield=False, episodes=1)

    built = []

    class Fake:
        @classmethod
        def from_env(cls, env):
            built.append(env.unwrapped.cfg.task.letter)
            return zero_policy

    monkeypatch.setitem(sys.modules, "policies.hsmm_mpc", types.SimpleNamespace(HSMMMPCPolicy=Fake))
    res = ev.evaluate(policy="hsmm-mpc", shield=False, episodes=1, env_kwargs={"letter": "C"})
    assert built == ["C"] and res.summary["episodes"] == 1


def test_evaluate_errors_are_one_line(capsys, tmp_path):
    assert cli_main(["evaluate", "--model", str(tmp_path / "nope.zip")]) == 2
    assert "no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.zip"
    bad.write_text("not a zip")
    assert cli_main(["evaluate", "--model", str(bad)]) == 2
    assert "not a stable-baselines3 model" in capsys.readouterr().err


def test_rl_zoo3_model_folder_is_understood(ppo_run, tmp_path):
    # rl_zoo3's layout: <log>/<env>.zip, <log>/<env>/vecnormalize.pkl, <log>/<env>/args.yml
    # (an OrderedDict dumped with yaml.dump); no safeshield config.yaml.
    import shutil
    from collections import OrderedDict

    src = ppo_run.run_dir
    assert checkpoints.detect_algo(src / "final_model.zip") == "ppo"
    sub = tmp_path / "SafeShield-DrawLetter-v0"
    sub.mkdir()
    shutil.copy(src / "final_model.zip", tmp_path / "SafeShield-DrawLetter-v0.zip")
    shutil.copy(src / "final_model_vecnormalize.pkl", sub / "vecnormalize.pkl")
    args = OrderedDict(algo="ppo", env=ENV_ID, env_kwargs={"letter": "S"})
    (sub / "args.yml").write_text(yaml.dump(args))
    trained = checkpoints.load_trained(tmp_path / "SafeShield-DrawLetter-v0.zip")
    assert trained.config is None and trained.algo == "ppo"
    assert trained.vecnormalize == sub / "vecnormalize.pkl"
    assert trained.env_kwargs == {"letter": "S"} and trained.shield is False


def test_model_without_its_vecnormalize_is_refused(ppo_run, tmp_path):
    import shutil

    shutil.copy(ppo_run.run_dir / "config.yaml", tmp_path / "config.yaml")
    shutil.copy(ppo_run.run_dir / "final_model.zip", tmp_path / "m.zip")
    with pytest.raises(SafeShieldError, match="vecnormalize.pkl is missing"):
        checkpoints.load_trained(tmp_path / "m.zip")


def test_ppo_ctrl_c_checkpoint_and_resume_keeps_vecnormalize(tmp_path):
    cfg = write_config(tmp_path / "ppo.yaml", "ppo", {"n_timesteps": 1024, "normalize": True})
    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        rl_train.train("ppo", cfg, out=run, callbacks=[InterruptAt(512)])
    ckpts = checkpoints.list_checkpoints(run / "checkpoints")
    assert [c.steps for c in ckpts] == [512]
    with open(checkpoints.companion(ckpts[0].model, "vecnormalize.pkl"), "rb") as f:
        saved = pickle.load(f)
    assert saved.obs_rms.count > 512  # steps plus reset observations

    with pytest.raises(SafeShieldError, match="already holds a run"):
        rl_train.train("ppo", cfg, out=run)
    with pytest.raises(SafeShieldError, match="cannot change"):
        rl_train.train("ppo", out=run, resume=True, shield=False)

    probe = InterruptAt(10**9)
    res = rl_train.train("ppo", out=run, resume=True, callbacks=[probe])
    assert res.num_timesteps == 1024
    # resumed with the checkpoint's statistics (plus the reset observation), not fresh ones
    expected = copy.deepcopy(saved.obs_rms)
    expected.update(probe.reset_obs)
    assert probe.start_rms.count == expected.count == saved.obs_rms.count + 1
    np.testing.assert_allclose(probe.start_rms.mean, expected.mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(probe.start_rms.var, expected.var, rtol=0, atol=1e-12)
    with open(run / "final_model_vecnormalize.pkl", "rb") as f:
        final = pickle.load(f)
    assert final.obs_rms.count >= saved.obs_rms.count + 512
    assert PPO.load(run / "final_model.zip").num_timesteps == 1024
    assert sorted(p.name for p in (run / "logs").glob("progress_*.csv")) == [
        "progress_000000000.csv",
        "progress_000000512.csv",
    ]


class TerminateAt(BaseCallback):
    """Sends this process SIGTERM (as ``kill`` or a scheduler does) at ``at`` steps."""

    def __init__(self, at: int):
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps == self.at:
            os.kill(os.getpid(), signal.SIGTERM)
        return True


def test_sigterm_saves_a_checkpoint_and_the_run_resumes(tmp_path):
    cfg = write_config(tmp_path / "ppo.yaml", "ppo", {"n_timesteps": 512})
    run = tmp_path / "run"
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        rl_train.train("ppo", cfg, out=run, callbacks=[TerminateAt(256)])
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is only set while learning
    # learning stops at the next step (the handler only sets a flag), then the checkpoint
    (ckpt,) = checkpoints.list_checkpoints(run / "checkpoints")
    assert ckpt.steps in (256, 257)
    # PPO continues in whole rollouts: from 257 steps it ends one rollout past 512
    assert 512 <= rl_train.train("ppo", out=run, resume=True).num_timesteps <= 512 + 256


def test_sac_shielded_executed_actions_and_resume_with_replay_buffer(tmp_path):
    cfg = write_config(
        tmp_path / "sac.yaml",
        "sac",
        {"n_timesteps": 600, "normalize": "dict(norm_obs=True, norm_reward=False)"},
        shield={"store_executed_action": True},
    )
    run = tmp_path / "run"
    rec = RecordBufferWrites()
    with pytest.raises(KeyboardInterrupt):
        rl_train.train("sac", cfg, out=run, callbacks=[rec, InterruptAt(300)])
    ckpt = checkpoints.list_checkpoints(run / "checkpoints")[-1]
    assert ckpt.steps == 300
    assert checkpoints.companion(ckpt.model, "replay_buffer.pkl").is_file()
    res = rl_train.train("sac", out=run, resume=True, callbacks=[rec])
    assert res.num_timesteps == 600

    model = SAC.load(run / "final_model.zip")
    last = checkpoints.list_checkpoints(run / "checkpoints")[-1]
    model.load_replay_buffer(checkpoints.companion(last.model, "replay_buffer.pkl"))
    buf = model.replay_buffer
    assert isinstance(buf, buffers.ExecutedActionReplayBuffer)
    # the interrupted step (300) was never stored; everything else was, across the resume
    assert buf.size() == 599
    intervened = 0
    for pos, (iv, proposed, executed) in rec.rows.items():
        if pos >= buf.size():
            continue
        stored = buf.actions[pos, 0]
        np.testing.assert_allclose(stored, executed if iv else proposed, atol=1e-6)
        intervened += iv
    assert intervened > 0, "the random warm-up actions never met the shield: test is void"
    assert buf.substituted > 0


def test_td3_tiny_run_with_zoo_action_noise(tmp_path):
    cfg = write_config(
        tmp_path / "td3.yaml", "td3", {"n_timesteps": 300, "noise_type": "normal", "noise_std": 0.1}
    )
    res = rl_train.train("td3", cfg, out=tmp_path / "run")
    assert res.num_timesteps == 300
    trained = checkpoints.load_trained(res.model_path)
    assert trained.algo == "td3" and trained.vecnormalize is None
    assert checkpoints.detect_algo(res.model_path) == "td3"


def test_default_learns_from_proposed_action(tmp_path):
    cfg = rl_config.load_train_config("sac", write_config(tmp_path / "s.yaml", "sac", {}))
    venv = rl_train.make_vec_env(cfg)
    try:
        assert rl_train.build_model(cfg, venv).replay_buffer_class is ReplayBuffer
    finally:
        venv.close()


def test_executed_buffer_actions_scaling():
    space = gym.spaces.Box(np.array([-2, 0, -1], np.float32), np.array([2, 4, 1], np.float32))
    buffer = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], dtype=np.float32)
    infos = [
        {"shield": {"intervened": True, "executed_action": np.array([1.0, 1.0, 5.0])}},
        {"shield": {"intervened": False, "executed_action": np.zeros(3)}},
    ]
    out = buffers.executed_buffer_actions(buffer, infos, space)
    np.testing.assert_allclose(out[0], [0.5, -0.5, 1.0])  # SB3's scale_action, clipped
    np.testing.assert_array_equal(out[1], buffer[1])  # no intervention: unchanged
    np.testing.assert_array_equal(buffers.executed_buffer_actions(buffer, [{}, {}], space), buffer)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_shipped_configs_are_valid_and_zoo_shaped(algo):
    path = REPO / "configs" / "train" / f"{algo}.yaml"
    data = yaml.safe_load(path.read_text())
    assert data[ENV_ID] == data[SHIELDED_ENV_ID]  # rl_zoo3 finds either id
    for shield in (True, False):
        cfg = rl_config.load_train_config(algo, shield=shield)
        assert cfg.shield.enabled is shield and cfg.n_timesteps >= 10_000
        kw = cfg.algo_kwargs()
        assert kw["policy"] == "MlpPolicy" and isinstance(kw["policy_kwargs"], dict)
    assert rl_config.load_train_config(algo).shield.config == "default"


@pytest.mark.parametrize(
    ("hyper", "extra", "match"),
    [
        ({"n_stepz": 8}, {}, r"unknown hyperparameter 'n_stepz' for PPO"),
        ({"n_steps": "many"}, {}, r"SafeShield/DrawLetter-v0\.n_steps: expected an integer"),
        ({"learning_rate": "lin_x"}, {}, r"learning_rate: expected a number or 'lin_<number>'"),
        ({"policy_kwargs": "__import__('os').system('true')"}, {}, "unsupported expression"),
        ({"policy_kwargs": "dict(activation_fn=nn.NotAThing)"}, {}, "is not a torch class"),
        ({"normalize": "dict(norm_obz=True)"}, {}, "unknown VecNormalize option 'norm_obz'"),
        ({"frame_stack": 4}, {}, "not supported by safeshield train"),
        ({"seed": 3}, {}, "set by safeshield train"),
        ({"n_timesteps": 1.5}, {}, "n_timesteps: expected an integer"),
        ({}, {"shield": {"store_executed_action": True}}, "off-policy"),
        ({}, {"shield": {"intervention_penalty": -1.0}}, "intervention_penalty: must be >= 0"),
        ({}, {"shield": {"enabeld": True}}, "unknown config key shield.'enabeld'"),
        ({}, {"train": {"eval_freq": "often"}}, r"train\.eval_freq: expected an integer"),
        ({}, {"env": {"leter": "M"}}, "unknown config key env.'leter'"),
        ({}, {"extra": 1}, "unknown top-level key 'extra'"),
    ],
)
def test_bad_train_config_names_file_and_field(tmp_path, hyper, extra, match):
    data = {ENV_ID: {"n_timesteps": 100, "policy": "MlpPolicy", **hyper}, **extra}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=match) as err:
        rl_config.load_train_config("ppo", path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("best_by", ["return", "success"])
def test_best_model_rule_and_resumed_history(tmp_path, best_by):
    from policies.jobs.rl.callbacks import PeriodicEval

    path = write_config(tmp_path / "c.yaml", "sac", {}, train={"eval_episodes": 10})
    cfg = rl_config.load_train_config("sac", path)
    cfg = dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, best_by=best_by))
    history = [
        {"episodes": 5, "success_rate": 1.0, "return_mean": -0.5},  # other size: not compared
        {"episodes": 10, "success_rate": 0.8, "return_mean": -6.0},
        {"episodes": 10, "success_rate": 0.6, "return_mean": -2.0},
    ]
    cb = PeriodicEval(cfg, tmp_path, history)
    best = history[1] if best_by == "success" else history[2]
    assert cb.best == cb._score(best)
    stops_short = {"episodes": 10, "success_rate": 0.7, "return_mean": -1.0}
    assert (cb._score(stops_short) > cb.best) == (best_by == "return")
    if best_by == "success":  # equal success: the return decides
        assert cb._score({**history[1], "return_mean": -5.0}) > cb.best


@pytest.mark.parametrize(
    "name", sorted(p.stem for p in (REPO / "configs" / "train").glob("*.yaml")), ids=str
)
def test_every_train_config_loads_with_a_valid_env(name):
    cfg = rl_config.load_train_config(name.split("_")[0], name)
    # an env field misspelt in a variant is named here, not in a run (env_id: the id's version)
    rl_config.env_config(cfg.env, name)


def test_best_by_is_checked(tmp_path):
    path = write_config(tmp_path / "c.yaml", "sac", {}, train={"best_by": "luck"})
    with pytest.raises(ConfigError, match="best_by: must be return or success; got 'luck'"):
        rl_config.load_train_config("sac", path)


def test_base_config_variant_changes_only_what_it_states(tmp_path):
    base = rl_config.load_train_config("td3", "td3_M_shield")
    for name, changed in (
        ("td3_M_shield_proposed", {"store_executed_action": False}),
        ("td3_M_shield_penalty", {"intervention_penalty": 0.01}),
    ):
        cfg = rl_config.load_train_config("td3", name)
        assert cfg.shield == dataclasses.replace(base.shield, **changed)
        assert cfg.to_dict() | {"shield": None} == base.to_dict() | {"shield": None}
    # a relative YAML path is read beside the including file; nested sections merge key by key
    write_config(tmp_path / "b.yaml", "sac", {"batch_size": 16}, env={"letter": "S"})
    (tmp_path / "v.yaml").write_text(
        yaml.safe_dump({"base": "b.yaml", ENV_ID: {"batch_size": 8}, "train": {"seed": 4}})
    )
    cfg = rl_config.load_train_config("sac", tmp_path / "v.yaml")
    assert cfg.algo_kwargs()["batch_size"] == 8
    assert cfg.algo_kwargs()["learning_starts"] == 100
    assert (cfg.env["letter"], cfg.train.seed, cfg.train.log_interval) == ("S", 4, 1)


@pytest.mark.parametrize(
    "files, match",
    [
        ({"a.yaml": {"base": "nowhere"}}, "base: unknown train config 'nowhere'"),
        ({"a.yaml": {"base": "b.yaml"}}, r"base: train config file .*b\.yaml does not exist"),
        ({"a.yaml": {"base": 3}}, "base: expected a config name or a YAML path, got 3"),
        ({"a.yaml": {"base": "b.yaml"}, "b.yaml": {"base": "a.yaml"}}, "include each other"),
    ],
)
def test_bad_base_names_the_file(tmp_path, files, match):
    for name, data in files.items():
        (tmp_path / name).write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=match) as err:
        rl_config.load_train_config("td3", tmp_path / "a.yaml")
    assert str(tmp_path / "a.yaml") in str(err.value)


def test_zoo_conventions_are_converted(tmp_path):
    hyper = {
        "learning_rate": "lin_1e-3",
        "train_freq": [2, "episode"],
        "noise_type": "normal",
        "noise_std": 0.2,
        "buffer_size": 1e4,
        "policy_kwargs": "dict(net_arch=[8], activation_fn=nn.Tanh)",
    }
    cfg = rl_config.load_train_config("td3", write_config(tmp_path / "t.yaml", "td3", hyper))
    kw = cfg.algo_kwargs()
    assert kw["learning_rate"](1.0) == pytest.approx(1e-3)
    assert kw["learning_rate"](0.5) == pytest.approx(5e-4)
    assert kw["train_freq"] == (2, "episode") and kw["buffer_size"] == 10_000
    assert kw["action_noise"]._sigma.tolist() == [0.2, 0.2, 0.2]
    import torch

    assert kw["policy_kwargs"]["activation_fn"] is torch.nn.Tanh


def test_policy_kwargs_as_mapping_and_normalize_as_mapping(tmp_path):
    import torch

    hyper = {
        "policy_kwargs": {"net_arch": [8, 8], "activation_fn": "th.nn.ReLU"},
        "normalize": {"norm_obs": True, "norm_reward": False},
        "gamma": 0.9,
    }
    cfg = rl_config.load_train_config("sac", write_config(tmp_path / "s.yaml", "sac", hyper))
    assert cfg.algo_kwargs()["policy_kwargs"] == {
        "net_arch": [8, 8],
        "activation_fn": torch.nn.ReLU,
    }
    # rl_zoo3's rule: VecNormalize discounts with the algorithm's gamma
    assert cfg.normalize_kwargs == {"norm_obs": True, "norm_reward": False, "gamma": 0.9}


def test_gym_packages_style_import_registers_ids():
    # rl_zoo3 --gym-packages safeshield_env: importlib.import_module, then gym.make(--env)
    code = textwrap.dedent(f"""
        import importlib, gymnasium as gym
        assert {ENV_ID!r} not in gym.registry
        importlib.import_module("safeshield_env")
        for env_id in ({ENV_ID!r}, {SHIELDED_ENV_ID!r}):
            env = gym.make(env_id, letter="S")
            obs, _ = env.reset(seed=0)
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            assert obs.shape == env.observation_space.shape, env_id
            env.close()
        print("ok")
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "ok"
