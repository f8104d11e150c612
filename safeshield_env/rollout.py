"""Run any policy in the env (optionally under the shield) and collect per-episode figures: the
one episode loop that every job uses (evaluation, the paper's experiment, the demo, training's
periodic evaluation).

A *policy* is any of: a callable ``obs -> action`` (its ``reset()``, if it has one, is called at
every episode start); a stable-baselines3 model; anything with SB3's
``predict(obs, state=None, episode_start=None, deterministic=True) -> (action, state)``.

What a job needs beyond the figures (trajectories, frames, its own end of an episode) it gets
from a per-step hook: ``on_step(step: Step) -> bool | None``, called once after each reset
(``step.t == 0``) and after every step; a true return ends the episode there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from safeshield_env.errors import SafeShieldError

Policy = Any  # callable, SB3 model, or object with .predict


@dataclass(frozen=True)
class Step:
    """What [`run_episodes`][safeshield_env.rollout.run_episodes]' hook sees: the env and one step
    of an episode.

    Attributes
    ----------
    env : gymnasium.Env
        The env being run (the simulation behind it: ``env.unwrapped``).
    episode, seed : int
        Episode index and its reset seed.
    t : int
        Steps done in this episode: 0 right after the reset, then 1, 2, ...
    obs : ndarray
        The observation after the step (the reset's at ``t == 0``).
    action : ndarray or None
        The policy's action of this step, as given to ``env.step`` (None at ``t == 0``); what
        the shield executed instead is in ``info["shield"]["executed_action"]``.
    reward : float
        The step's reward (0.0 at ``t == 0``).
    terminated, truncated : bool
        The step's flags (False at ``t == 0``).
    info : dict
        The step's info (the reset's at ``t == 0``).
    """

    env: gym.Env
    episode: int
    seed: int
    t: int
    obs: np.ndarray
    action: np.ndarray | None
    reward: float
    terminated: bool
    truncated: bool
    info: dict[str, Any]


#: ``on_step(step) -> bool | None``: a true return ends the episode after ``step``.
StepHook = Callable[[Step], bool | None]


@dataclass
class EpisodeStats:
    """Figures of one episode.

    Attributes
    ----------
    episode, seed : int
        Index and reset seed.
    steps : int
        Env steps.
    return_ : float
        Sum of rewards.
    success : bool
        ``info["is_success"]`` at the last step.
    contacts_while_moving : int
        Steps with a ground-truth contact while the robot moved.
    interventions, stops : int
        Shield figures (0 without a shield).
    tracking_error : float
        Mean distance (m) between the EE and the reference.
    progress : float
        ``info["progress"]`` at the last step: the task's progress in [0, 1] (DrawLetter: the
        fraction of the letter drawn; Reach: how much of the start's distance to the target
        was closed); NaN when the env reports none.
    time_s : float
        Completion time (s) with failures counted at the episode limit: ``steps * dt`` on
        success, else the limit (the env's ``max_episode_steps``, or a ``TimeLimit``'s, the
        smaller, times ``dt``), also when the episode ended earlier (a collision, the hook);
        ``steps * dt`` for a failure where the env has no limit, NaN where it has no ``dt``.
    """

    episode: int
    seed: int
    steps: int
    return_: float
    success: bool
    contacts_while_moving: int
    interventions: int
    stops: int
    tracking_error: float
    progress: float = float("nan")
    time_s: float = float("nan")

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (``return`` without the trailing underscore)."""
        d = asdict(self)
        d["return"] = d.pop("return_")
        return d


def as_policy(policy: Policy, deterministic: bool = True) -> Callable[[np.ndarray], np.ndarray]:
    """Adapt a policy (callable, SB3 model, or ``predict``-haver) to ``obs -> action``.

    Recurrent/stateful ``predict`` implementations get their state back each step and
    ``episode_start`` on the first step of an episode (call the returned function's
    ``reset()`` at episode start).
    """
    if hasattr(policy, "predict"):
        state: dict[str, Any] = {"state": None, "start": True}

        def act(obs: np.ndarray) -> np.ndarray:
            action, state["state"] = policy.predict(
                obs,
                state=state["state"],
                episode_start=np.array([state["start"]]),
                deterministic=deterministic,
            )
            state["start"] = False
            return np.asarray(action)

        def reset() -> None:
            state.update(state=None, start=True)

        act.reset = reset  # type: ignore[attr-defined]
        return act
    if callable(policy):
        return policy
    raise SafeShieldError(
        f"policy must be callable or have SB3's predict(); got {type(policy).__name__}"
    )


def episode_limit(env: gym.Env) -> tuple[float, int | None]:
    """The control period and the episode limit of ``env``.

    Parameters
    ----------
    env : gymnasium.Env
        Any env (wrapped or not).

    Returns
    -------
    dt : float
        ``env.unwrapped.dt`` (s); NaN if the env has none.
    limit : int or None
        Steps after which the episode is truncated: the smaller of the base env's own
        ``max_episode_steps`` (v1's ``max_episode_time``) and a ``TimeLimit``'s
        (``env.spec``); None with neither.
    """
    base = env.unwrapped
    dt = float(getattr(base, "dt", float("nan")))
    limits = [getattr(base, "max_episode_steps", None)]
    spec = getattr(env, "spec", None)
    limits.append(getattr(spec, "max_episode_steps", None) if spec is not None else None)
    limits = [int(n) for n in limits if isinstance(n, (int, np.integer)) and n > 0]
    return dt, min(limits) if limits else None


def completion_time(success: bool, steps: int, dt: float, limit: int | None) -> float:
    """Completion time (s) with a failure counted at the limit.

    Parameters
    ----------
    success : bool
        Whether the episode succeeded.
    steps : int
        Steps played.
    dt : float
        Control period (s).
    limit : int or None
        The episode limit in steps ([`episode_limit`][safeshield_env.rollout.episode_limit]).

    Returns
    -------
    float
        ``steps * dt`` on success, else ``limit * dt`` (however early the episode ended;
        ``steps * dt`` without a limit).
    """
    return steps * dt if success or limit is None else limit * dt


def path_rate(progress: float | None, time_s: float | None) -> float | None:
    """``progress / time_s`` (1/s): how fast an episode advanced its task (SaRA's path progress
    per time, whose ratio to an unshielded run's is the relative progress of the results
    tables); None where either is missing (results of an earlier version have no progress) or
    not finite, or the time is not positive."""
    if progress is None or time_s is None:
        return None
    if not (math.isfinite(progress) and math.isfinite(time_s)) or time_s <= 0:
        return None
    return float(progress) / float(time_s)


def run_episodes(
    env: gym.Env,
    policy: Policy,
    episodes: int = 1,
    seed: int = 0,
    deterministic: bool = True,
    on_step: StepHook | None = None,
) -> list[EpisodeStats]:
    """Run ``episodes`` episodes of ``policy`` in ``env`` (shielded or not: it is the env).

    Parameters
    ----------
    env : gymnasium.Env
        E.g. ``make_env(shield=True)`` ([`safeshield_env.envs.make.make_env`][]).
    policy : callable, SB3 model or predict-haver
        See the module docstring.
    episodes : int
        Number of episodes; episode ``i`` resets with ``seed + i``.
    seed : int
        Base seed.
    deterministic : bool
        Passed to ``predict``.
    on_step : callable, optional
        ``on_step(step)`` with a [`Step`][safeshield_env.rollout.Step] after each reset (``t == 0``)
        and after every step. If it returns a true value the episode ends there, as if truncated
        (the figures count the steps done so far; at ``t == 0``: none). Use it to record
        trajectories, render frames, read the policy's or the simulation's state, or end an episode
        by a rule of one's own.

    Returns
    -------
    list of EpisodeStats
    """
    if episodes < 1:
        raise SafeShieldError(f"episodes must be >= 1, got {episodes}")
    act = as_policy(policy, deterministic)
    dt, limit = episode_limit(env)
    out = []
    for ep in range(episodes):
        ep_seed = seed + ep
        obs, info = env.reset(seed=ep_seed)
        if hasattr(act, "reset"):
            act.reset()
        ret, steps, errs = 0.0, 0, []
        done = on_step is not None and bool(
            on_step(Step(env, ep, ep_seed, 0, obs, None, 0.0, False, False, info))
        )
        while not done:
            action = act(obs)
            obs, r, term, trunc, info = env.step(action)
            ret += float(r)
            steps += 1
            errs.append(info.get("tracking_error", np.nan))
            done = bool(term or trunc)
            if on_step is not None:
                step = Step(
                    env, ep, ep_seed, steps, obs, action, float(r), bool(term), bool(trunc), info
                )
                done = bool(on_step(step)) or done
        shield = info.get("shield", {})
        success = bool(info.get("is_success", False))
        progress = info.get("progress")
        out.append(
            EpisodeStats(
                episode=ep,
                seed=ep_seed,
                steps=steps,
                return_=ret,
                success=success,
                contacts_while_moving=int(info.get("contacts_while_moving", 0)),
                interventions=int(shield.get("interventions", 0)),
                stops=int(shield.get("stops", 0)),
                tracking_error=float(np.nanmean(errs)) if errs else float("nan"),
                progress=float("nan") if progress is None else float(progress),
                time_s=completion_time(success, steps, dt, limit),
            )
        )
    return out


def _nanmean(values: list[float]) -> float:
    """Mean of the finite values, NaN without any (no warning)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else float("nan")


def summarize(stats: list[EpisodeStats]) -> dict[str, float | int]:
    """Summary over episodes: ``episodes``, ``return_mean``, ``return_std``, ``success_rate``,
    ``contacts_while_moving`` (total), ``interventions_mean``, ``stops_mean``,
    ``tracking_error_mean``, ``progress_mean`` and ``time_mean`` (of ``time_s``: failures at
    the limit); the last two NaN where no episode has the figure."""
    if not stats:
        raise SafeShieldError("no episodes to summarize")
    r = np.array([s.return_ for s in stats])
    return {
        "episodes": len(stats),
        "return_mean": float(r.mean()),
        "return_std": float(r.std()),
        "success_rate": float(np.mean([s.success for s in stats])),
        "contacts_while_moving": int(sum(s.contacts_while_moving for s in stats)),
        "interventions_mean": float(np.mean([s.interventions for s in stats])),
        "stops_mean": float(np.mean([s.stops for s in stats])),
        "tracking_error_mean": float(np.nanmean([s.tracking_error for s in stats])),
        "progress_mean": _nanmean([s.progress for s in stats]),
        "time_mean": _nanmean([s.time_s for s in stats]),
    }
