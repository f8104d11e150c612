"""Training callbacks: the per-episode safety and shield figures (``TrainingStats``,
``ShieldStatsCallback``), periodic evaluation through the one episode loop
(``PeriodicEval``) and checkpoints (``Checkpointer``)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

from policies.jobs.rl.checkpoints import (
    BEST_MODEL,
    NormalizedPolicy,
    companion,
    list_checkpoints,
    save_model_with_stats,
)
from policies.jobs.rl.config import TrainConfig
from safeshield_env import jsonio
from safeshield_env.atomic import atomic_open
from safeshield_env.envs.make import make_env
from safeshield_env.rollout import run_episodes, summarize


@dataclass
class TrainingStats:
    """Per-episode training figures accumulated over a run (kept across ``--resume``)."""

    episodes: int = 0
    contacts_while_moving: int = 0
    episodes_with_contact: int = 0
    interventions: int = 0
    stops: int = 0
    successes: int = 0
    return_sum: float = 0.0
    wall_time_s: float = 0.0
    recent: deque = field(default_factory=lambda: deque(maxlen=100))

    def add(self, ret: float, success: bool, contacts: int, interventions: int, stops: int) -> None:
        """Count one finished episode."""
        self.episodes += 1
        self.contacts_while_moving += contacts
        self.episodes_with_contact += int(contacts > 0)
        self.interventions += interventions
        self.stops += stops
        self.successes += int(success)
        self.return_sum += ret
        self.recent.append((ret, bool(success)))

    def summary(self) -> dict[str, Any]:
        """Totals and means (``*_last100``: over the last 100 episodes)."""
        n = max(self.episodes, 1)
        rec = list(self.recent)
        return {
            "episodes": self.episodes,
            "contacts_while_moving": self.contacts_while_moving,
            "episodes_with_contact": self.episodes_with_contact,
            "interventions_mean": self.interventions / n,
            "stops_mean": self.stops / n,
            "success_rate": self.successes / n,
            "return_mean": self.return_sum / n,
            # None, not NaN, without episodes: the summary is written as strict JSON
            "return_mean_last100": float(np.mean([r for r, _ in rec])) if rec else None,
            "success_rate_last100": float(np.mean([s for _, s in rec])) if rec else None,
            "wall_time_s": self.wall_time_s,
        }

    def to_json(self) -> dict[str, Any]:
        """State for a checkpoint."""
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "recent"}
        d["recent"] = [list(x) for x in self.recent]
        return d

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> TrainingStats:
        """Inverse of ``to_json``."""
        s = cls(**{k: v for k, v in d.items() if k != "recent"})
        s.recent.extend((float(r), bool(ok)) for r, ok in d.get("recent", []))
        return s


class ShieldStatsCallback(BaseCallback):
    """Logs the shield's and the safety figures of every finished training episode.

    TensorBoard keys (means over the episodes since the last dump): ``shield/interventions``,
    ``shield/stops``, ``safety/contacts_while_moving``, ``rollout/success``; running totals
    ``safety/contacts_while_moving_total`` and ``safety/episodes_with_contact_total``.
    """

    def __init__(self, stats: TrainingStats):
        super().__init__()
        self.stats = stats

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if not done or "episode" not in info:
                continue
            contacts = int(info.get("contacts_while_moving", 0))
            iv, st = int(info.get("interventions", 0)), int(info.get("stops", 0))
            ok = bool(info.get("is_success", False))
            self.stats.add(float(info["episode"]["r"]), ok, contacts, iv, st)
            self.logger.record_mean("shield/interventions", iv)
            self.logger.record_mean("shield/stops", st)
            self.logger.record_mean("safety/contacts_while_moving", contacts)
            self.logger.record_mean("rollout/success", float(ok))
            st_ = self.stats
            self.logger.record("safety/contacts_while_moving_total", st_.contacts_while_moving)
            self.logger.record("safety/episodes_with_contact_total", st_.episodes_with_contact)
        return True


class PeriodicEval(BaseCallback):
    """EvalCallback-style evaluation every ``freq`` env steps through
    [`safeshield_env.rollout.run_episodes`][] (the one loop), in a separate env built like the
    training envs (shielded iff training is), with the training VecNormalize statistics.

    Logs ``eval/*`` (return, success, contacts while moving, interventions, stops, tracking
    error), appends to ``evaluations.json`` and saves ``best_model.zip`` on a new best
    (``train.best_by``: return, or success then return). A resumed run compares only with
    earlier evaluations of as many episodes (a 5-episode 1.0 is not a 10-episode one).
    """

    def __init__(self, cfg: TrainConfig, run_dir: Path, history: list[dict[str, Any]]):
        super().__init__()
        self.cfg, self.run_dir, self.history = cfg, run_dir, history
        n = cfg.train.eval_episodes
        self.best = max(
            (self._score(h) for h in history if h.get("episodes", n) == n),
            default=(-np.inf, -np.inf),
        )
        self.env: gym.Env | None = None
        self._next = 0

    def _on_training_start(self) -> None:
        f = self.cfg.train.eval_freq
        self._next = (self.num_timesteps // f + 1) * f

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            f = self.cfg.train.eval_freq
            self._next = (self.num_timesteps // f + 1) * f
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, Any]:
        """Run the evaluation episodes now; returns the summary."""
        if self.env is None:
            self.env = make_env(self.cfg.shield.shield_arg(), **self.cfg.env)
        policy = NormalizedPolicy(self.model, self.model.get_vec_normalize_env())
        stats = run_episodes(
            self.env,
            policy,
            self.cfg.train.eval_episodes,
            seed=self.cfg.train.eval_seed,
            deterministic=True,
        )
        s = dict(summarize(stats), timesteps=int(self.num_timesteps))
        for k in (
            "return_mean",
            "success_rate",
            "contacts_while_moving",
            "interventions_mean",
            "stops_mean",
            "tracking_error_mean",
        ):
            self.logger.record(f"eval/{k}", s[k])
        self.logger.dump(self.num_timesteps)
        self.history.append(s)
        with atomic_open(self.run_dir / "evaluations.json") as f:
            jsonio.dump(self.history, f, indent=1)
        if self._score(s) > self.best:
            self.best = self._score(s)
            save_model_with_stats(self.model, self.run_dir / BEST_MODEL)
        return s

    def _score(self, summary: Mapping[str, Any]) -> tuple[float, float]:
        ret = float(summary["return_mean"])
        if self.cfg.train.best_by == "success":
            return float(summary["success_rate"]), ret
        return ret, ret

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Close the evaluation env."""
        if self.env is not None:
            self.env.close()
            self.env = None


class Checkpointer(BaseCallback):
    """Saves a checkpoint every ``freq`` env steps: model, VecNormalize statistics, replay buffer
    (off-policy) and training figures, into ``checkpoints/ckpt_<steps>.*``; keeps the last
    ``keep``. ``save`` is also called on Ctrl-C and at the end of training."""

    def __init__(
        self,
        ckpt_dir: Path,
        freq: int,
        keep: int,
        stats: TrainingStats,
        off_policy: bool,
        clock: Callable[[], float],
    ):
        super().__init__()
        self.dir, self.freq, self.keep, self.stats = ckpt_dir, freq, keep, stats
        self.off_policy, self.clock = off_policy, clock
        self._next = 0

    def _on_training_start(self) -> None:
        if self.freq:
            self._next = (self.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        if self.freq and self.num_timesteps >= self._next:
            self._next = (self.num_timesteps // self.freq + 1) * self.freq
            self.save(self.model)
        return True

    def save(self, model: BaseAlgorithm) -> Path:
        """Write a checkpoint of ``model`` at its current step count; returns the model path."""
        path = self.dir / f"ckpt_{model.num_timesteps:09d}.zip"
        self.stats.wall_time_s = self.clock()
        with atomic_open(companion(path, "stats.json")) as f:
            jsonio.dump(self.stats.to_json(), f)
        save_model_with_stats(model, path, replay_buffer=self.off_policy)
        for old in list_checkpoints(self.dir)[: -self.keep]:
            for f in [old.model] + [
                companion(old.model, k)
                for k in ("vecnormalize.pkl", "replay_buffer.pkl", "stats.json")
            ]:
                f.unlink(missing_ok=True)
        return path
