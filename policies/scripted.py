"""Scripted and trivial policies (``obs -> action``): PD tracking of the env's reference, uniform
random actions, and no action at all."""

from __future__ import annotations

import numpy as np

from safeshield_env.envs.layout import OBS


class TrackingController:
    """``obs -> action``: ``a = kp (x_ref - x) + kd (v_ref - v)``, normalised by ``a_max``.

    Parameters
    ----------
    a_max : float
        The env's EE acceleration limit (action 1.0), m/s^2.
    kp, kd : float
        Position (1/s^2) and velocity (1/s) gains; the defaults are critically damped
        (``kd = 2 sqrt(kp)``) and stable at the 60 Hz control rate.
    """

    def __init__(self, a_max: float, kp: float = 100.0, kd: float = 20.0):
        self.a_max, self.kp, self.kd = a_max, kp, kd

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Normalised action in [-1, 1]^3 for one observation (or a batch)."""
        obs = np.asarray(obs, dtype=float)
        e = obs[..., OBS["ref_pos"]] - obs[..., OBS["ee_pos"]]
        de = obs[..., OBS["ref_vel"]] - obs[..., OBS["ee_vel"]]
        return np.clip((self.kp * e + self.kd * de) / self.a_max, -1.0, 1.0).astype(np.float32)


class RandomPolicy:
    """Uniform random actions in ``[-1, 1]^dim`` (float32) from its own generator.

    Parameters
    ----------
    seed : int
        Seed of the generator (``numpy.random.default_rng``); two policies with one seed give
        the same actions.
    dim : int
        Action dimension.
    """

    def __init__(self, seed: int = 0, dim: int = 3):
        self.rng = np.random.default_rng(seed)
        self.dim = int(dim)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """The next random action (the observation is ignored)."""
        return self.rng.uniform(-1.0, 1.0, self.dim).astype(np.float32)


def zero_policy(obs: np.ndarray) -> np.ndarray:
    """No acceleration: the EE keeps its (initially zero) velocity."""
    return np.zeros(3, dtype=np.float32)
