"""Aggregates across runs (Agarwal et al. 2021, "Deep RL at the Edge of the Statistical
Precipice"): the interquartile mean, stratified-bootstrap percentile intervals and performance
profiles. rliable implements the same; it is not used because its dependency ``arch`` (7.2)
fails to import with pandas 3, which is what pip resolves for it here."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy.stats import trim_mean

from safeshield_env.errors import SafeShieldError


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all scores (the mean of the middle 50%; ``trim_mean(x, 0.25)``)."""
    x = np.asarray(scores, dtype=float).ravel()
    if x.size == 0:
        raise SafeShieldError("iqm: no scores")
    return float(trim_mean(x, 0.25))


def stratified_bootstrap_ci(
    scores: Sequence[np.ndarray],
    statistic: Callable[[np.ndarray], float] = iqm,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile interval of ``statistic`` over runs resampled with replacement within each
    stratum (task), the strata pooled for every replicate.

    Parameters
    ----------
    scores : sequence of 1-D arrays
        One array of run scores per task (lengths may differ).
    statistic : callable
        Of the pooled scores of one replicate.
    reps, confidence, seed
        Bootstrap replicates, interval level, seed of the resampling.
    """
    strata = [np.asarray(s, dtype=float).ravel() for s in scores]
    if not strata or any(s.size == 0 for s in strata):
        raise SafeShieldError("bootstrap: every stratum needs a score")
    rng = np.random.default_rng(seed)
    # all replicates at once: (reps, total runs), each stratum resampled within itself
    pooled = np.concatenate([s[rng.integers(0, s.size, (reps, s.size))] for s in strata], axis=1)
    if statistic is iqm:
        values = trim_mean(pooled, 0.25, axis=1)
    elif statistic is np.mean:
        values = pooled.mean(axis=1)
    else:
        values = np.array([statistic(row) for row in pooled])
    a = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(values, [a, 1.0 - a])
    return float(lo), float(hi)


def performance_profile(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """Fraction of runs with a score above each threshold ``tau``."""
    x = np.asarray(scores, dtype=float).ravel()
    return np.array([(x > t).mean() for t in np.asarray(taus, dtype=float)])


__all__ = ["iqm", "performance_profile", "stratified_bootstrap_ci"]
