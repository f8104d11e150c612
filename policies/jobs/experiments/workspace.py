"""Does the scene make safety matter? The PD tracker, with and without the shield, in a scenario.

The tracker ([`TrackingController`][policies.scripted.TrackingController], ``a = clip((100 (x_ref -
x) + 20 (v_ref - v)) / a_max, -1, 1)``) reads only the observation and ignores the people. In a
scenario where people share the workspace it should touch someone while moving in a good share
of the episodes without the shield, and in none with it (``benchmarks/shared_workspace.py``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from policies.scripted import TrackingController
from safeshield_env.envs.make import make_env
from safeshield_env.shield.wrapper import shield_of

#: Steps after the reference ends for the tracker to come to rest at the letter's end.
FINISH_S = 1.0


@dataclass(frozen=True)
class WorkspaceResult:
    """Episodes of the PD tracker in one setting (fractions over the episodes)."""

    scenario: str
    pool: str
    robot: str
    letter: str
    shield: bool
    episodes: int
    seed: int
    contact_episodes: float
    success: float
    mean_interventions: float
    mean_stops: float
    mean_steps: float


def run_pd(
    scenario: str,
    robot: str = "panda",
    shield: bool = False,
    episodes: int = 10,
    seed: int = 0,
    letter: str = "M",
    pool: str = "train",
    **env_kwargs: Any,
) -> WorkspaceResult:
    """Run the PD tracker for ``episodes`` episodes (reset seeds ``seed, seed + 1, ...``).

    An episode lasts as long as the letter needs (its reference plus ``FINISH_S``); it ends
    early on success or (``terminate_on_collision``) at the first contact while moving.
    """
    env = make_env(
        shield=shield, letter=letter, robot=robot, scenario=scenario, scenario_pool=pool,
        **env_kwargs,
    )  # fmt: skip
    try:
        base = env.unwrapped
        steps = int(math.ceil((base.ref_duration + FINISH_S) / base.dt))
        pd = TrackingController(base.robot_config.a_max)
        contacts = successes = 0
        interventions, stops, lengths = [], [], []
        for k in range(episodes):
            obs, _ = env.reset(seed=seed + k)
            touched, n = False, 0
            info: dict = {}
            done = False
            while n < steps and not done:
                obs, _, terminated, truncated, info = env.step(pd(obs))
                n += 1
                touched = touched or info["cost"] > 0
                done = terminated or truncated
            contacts += touched
            successes += bool(info.get("is_success", False))
            lengths.append(n)
            sh = shield_of(env)
            interventions.append(sh.interventions if sh is not None else 0)
            stops.append(sh.stops if sh is not None else 0)
    finally:
        env.close()
    return WorkspaceResult(
        scenario=scenario, pool=pool, robot=robot, letter=letter, shield=bool(shield),
        episodes=episodes, seed=seed, contact_episodes=contacts / episodes,
        success=successes / episodes, mean_interventions=float(np.mean(interventions)),
        mean_stops=float(np.mean(stops)), mean_steps=float(np.mean(lengths)),
    )  # fmt: skip


def as_dict(result: WorkspaceResult) -> dict[str, Any]:
    """The result as a JSON-ready dict."""
    return asdict(result)
