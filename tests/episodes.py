"""Episode helpers shared by the env, task and shield tests (from the v1 API's tests): the
issue's PD tracker reading only the observation, one episode's infos and rewards, a person
standing still, and the wrapper chain of an assembled env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from safeshield_env import DRAW_LETTER_V1_ID
from safeshield_env.envs.layout import OBS

A_MAX = 10.0
DT = 1 / 60


def pd(obs: np.ndarray, target: np.ndarray | None = None) -> np.ndarray:
    """The issue's PD tracker, reading only the observation (``target``: a fixed point)."""
    x, v = obs[OBS["ee_pos"]], obs[OBS["ee_vel"]]
    if target is None:
        xr, vr = obs[OBS["ref_pos"]], obs[OBS["ref_vel"]]
    else:
        xr, vr = target, np.zeros(3)
    return np.clip((100 * (xr - x) + 20 * (vr - v)) / A_MAX, -1, 1).astype(np.float32)


def episode(env, policy, seed=0, max_steps=2000):
    obs, info = env.reset(seed=seed)
    infos, rewards = [info], []
    for _ in range(max_steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        infos.append(info)
        rewards.append(r)
        if term or trunc:
            break
    return obs, infos, np.array(rewards), term, trunc


def still_human(tmp_path, at, name="human.npz") -> str:
    """A person standing still with the wrist at ``at`` (world frame), body behind it (+x)."""
    o = np.asarray(at, dtype=float)
    t = np.linspace(0.0, 60.0, 7)
    one = np.ones((t.size, 1))
    kp = {
        "shoulder": o + [0.55, 0.0, 0.35],
        "elbow": o + [0.3, 0.0, 0.1],
        "wrist": o,
        "other_shoulder": o + [0.55, 0.4, 0.35],
        "other_elbow": o + [0.55, 0.45, 0.05],
        "other_wrist": o + [0.55, 0.45, -0.2],
        "pelvis": o + [0.6, 0.2, -0.2],
        "neck": o + [0.6, 0.2, 0.4],
        "head": o + [0.6, 0.2, 0.6],
    }
    path = tmp_path / name
    np.savez(path, t=t, **{k: one * v for k, v in kp.items()})
    return str(path)


def into_person(tmp_path, **kw):
    """A v1 env whose PD-driven EE runs into a still person standing on the letter."""
    env = gym.make(DRAW_LETTER_V1_ID, human_motion=None)
    mid = env.unwrapped.ref[len(env.unwrapped.ref) // 2, :3]
    env.close()
    return still_human(tmp_path, mid), kw


def wrapper_chain(env) -> list[str]:
    names = []
    while env is not None:
        names.append(type(env).__name__)
        env = getattr(env, "env", None)
    return names
