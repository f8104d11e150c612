"""``pip install safeshield-hrc`` without extras: every env id, the shield and HSMM-MPC work with
torch, stable-baselines3 and tensorboard absent (blocked in a fresh interpreter), and the RL
commands say which extra they need."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

#: minutes, not seconds: left out of `make test-fast` (pytest -m 'not slow')
pytestmark = pytest.mark.slow

# A finder first on sys.meta_path that refuses the RL packages, as if they were not installed
# (sys.modules[name] = None would also block them, but scipy's array-API check then reads
# attributes of that None).
BLOCK = """
import sys

BLOCKED = ("torch", "stable_baselines3", "tensorboard")


class NotInstalled:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)")
        return None


sys.meta_path.insert(0, NotInstalled)
"""

SMOKE = (
    BLOCK
    + """
import gymnasium as gym
import numpy as np
import safeshield_env
from safeshield_env.shield import ShieldWrapper
from safeshield_env.envs.make import make_env
from policies.hsmm_mpc import HSMMMPCPolicy
from policies.models import load_policy_config

ids = sorted(k for k in gym.registry if k.startswith("SafeShield/"))
assert safeshield_env.ENV_ID in ids and safeshield_env.SHIELDED_ENV_ID in ids, ids
for env_id in ids:
    env = gym.make(env_id, human_motion=None)
    env.reset(seed=0)
    env.step(env.action_space.sample() * 0)
    env.close()
env = make_env("default", letter="C")
assert isinstance(env, ShieldWrapper)
quick = load_policy_config("C", n_restarts=1, max_iter=20)
policy = HSMMMPCPolicy.from_env(env, replanning="shield", policy_config=quick)
obs, _ = env.reset(seed=0)
for _ in range(5):
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    assert "shield" in info
env.close()
assert not [m for m in sys.modules if m.split(".")[0] in BLOCKED], "an RL package was imported"
print("ok")
"""
)

CLI = (
    BLOCK
    + """
from policies.jobs.cli import main
code = main(sys.argv[1:])
print("exit", code)
"""
)


def _run(code: str, *args: str, tmp_path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "SAFESHIELD_CACHE_DIR": str(tmp_path)}
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900,
    )  # fmt: skip


def test_env_shield_and_hsmm_mpc_work_without_torch(tmp_path):
    out = _run(SMOKE, tmp_path=tmp_path)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-3000:]


def test_rl_commands_name_the_extra_without_torch(tmp_path):
    for argv in (["train", "--algo", "ppo"], ["evaluate", "--model", "pretrained:ppo_M"]):
        out = _run(CLI, *argv, tmp_path=tmp_path)
        assert out.stdout.strip().endswith("exit 2"), (argv, out.stdout, out.stderr[-2000:])
        (line,) = out.stderr.strip().splitlines()[-1:]
        assert "safeshield-hrc[rl]" in line and "torch" in line, line
