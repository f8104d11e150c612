"""Hidden semi-Markov model over the end-effector state ``xi = [x, xdot]`` (paper Sec. III-C/D).

:class:`HSMM` learns K full-covariance Gaussian states, state priors, transitions without
self-transitions (except an absorbing final state) and Gaussian state durations from
demonstrations, and runs the forward variable online: :meth:`HSMM.update` with the measured state,
:meth:`HSMM.predict` of the state sequence ``s_r = argmax_i alpha_{i,r}`` over a horizon with
observation likelihood 1, which the tracking MPC (:mod:`policies.mpc`) turns into its cost.

Learning, and why durations come from a segmentation
-----------------------------------------------------
Parameters are estimated by EM of the underlying HMM (with self-transitions), with k-means
initialisation and several seeded restarts keeping the best log-likelihood. The HSMM transitions
are the HMM's with the diagonal removed and rows renormalised; the Gaussian durations are the
mean and variance of the state run lengths in each demonstration's Viterbi segmentation. This is
how pbdlib learns the HSMMs of the paper's authors, and it was chosen over explicit-duration
(true HSMM) EM because:

* the HMM's EM has exact closed-form E and M steps, so it provably never lowers its objective
  (tested per iteration), while a discretised, truncated Gaussian duration has no closed-form
  M-step, so explicit-duration EM loses that guarantee;
* it costs O(T K^2) per iteration instead of O(T K^2 + T K d_max);
* partial demonstrations (a slice of the letter) make the first and last segment of a
  demonstration censored. With a segmentation they are simply left out of the duration
  statistics unless the demonstration starts / ends at rest, whereas explicit-duration EM would
  need left- and right-censored duration terms.

The cost is that the HMM's geometric durations, not the Gaussian ones, shape the segmentation; with
well separated states (as along a letter) the segmentation is the same.

Regularisation: covariances get an inverse-Wishart-like prior, ``Sigma_k = (S_k + Psi) /
(N_k + nu)`` with ``Psi = reg * diag(v) * N / K`` and ``nu = D + 2``, so a typical state gets
about ``reg * v`` added per dimension, where ``v`` is the scale of the dimension's quantity: the
mean data variance over the position axes for a position axis, over the velocity axes for a
velocity axis (see :meth:`HSMM._reg_scale` for why not each axis's own variance). EM then
maximises the penalised log-likelihood ``log p(X) + sum_k log p(Sigma_k)``, reported in
``history_`` and monotone; ``log_likelihood_`` is the data term. ``reg = 0`` gives plain maximum
likelihood.

Forward variable
----------------
``alpha`` is kept as a duration buffer ``(K, d_max)``: ``alpha[i, r-1]`` is the probability of
being in state i with r steps left in the segment (the current one included). One step is
``alpha'[i, r] = alpha[i, r + 1] + (sum_j alpha[j, 1] a_ji) p_i(r)``, times the observation
likelihood, normalised. It equals the paper's recursion; the buffer makes it O(K d_max) and its
marginal ``sum_r alpha[i, r]`` is ``P(s_k = i | xi_1..k)``, the quantity the paper's text defines.
The observation likelihood is the Gaussians' marginal on the position by default (``observe``;
the paper uses the full state, see :class:`HSMM` for the closed-loop reason). Normalising every
step and shifting log-likelihoods by their maximum avoids underflow; when the measured state is
far from every Gaussian (Mahalanobis distance above ``gate``), when even the best likelihood
underflows, or when the product with the prediction vanishes, the update keeps the predicted
forward variable, so the sequence then advances with the durations alone. Durations are
discretised Gaussians on ``1..d_max`` with ``d_max >= max_i(mu_i + d_max_sigmas * sigma_i)``.
:meth:`HSMM.predict` uses the same recursion without observations, precomputed as linear maps
per horizon (exact up to skipping states with no mass; a few small matrix-vector products per call).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

from policies.hsmm_kernels import forward_update, predict_probabilities
from safeshield_env.atomic import atomic_open
from safeshield_env.config import require
from safeshield_env.errors import DemoDataError, SafeShieldError

#: log of the smallest normal float64: a likelihood below it is zero in linear space.
LOG_TINY: float = float(np.log(np.finfo(float).tiny))
#: Format version of saved models.
MODEL_FORMAT: int = 1
#: Version of the fitting algorithm: bumped when the same data and settings give another model
#: (model caches key on it).
FIT_VERSION: int = 3
_LOG2PI = math.log(2.0 * math.pi)
# predict(): states with less forward-variable mass than this, relative to the largest, are skipped.
_MASS_CUTOFF = 1e-14
# Relative shift-and-exp floor in the EM forward pass: keeps every scaled emission > 0, so the
# scaling factors never vanish (it changes only likelihood ratios below e^-700).
_EM_LOG_FLOOR = -700.0


def _as_demos(demos: Sequence[np.ndarray]) -> list[np.ndarray]:
    if len(demos) == 0:
        raise DemoDataError("demos: no demonstrations")
    out = []
    dim = None
    for i, d in enumerate(demos):
        a = np.asarray(d, dtype=float)
        if a.ndim != 2 or a.shape[0] < 2:
            raise DemoDataError(f"demos[{i}]: shape {a.shape}, expected (T >= 2, D)")
        if dim is None:
            dim = a.shape[1]
        if a.shape[1] != dim:
            raise DemoDataError(f"demos[{i}]: dimension {a.shape[1]}, demos[0] has {dim}")
        if not np.all(np.isfinite(a)):
            raise DemoDataError(f"demos[{i}]: NaN/inf values")
        out.append(a)
    return out


def _kmeans(x: np.ndarray, k: int, rng: np.random.Generator, iters: int = 100) -> np.ndarray:
    """k-means++ seeding and Lloyd iterations; returns labels ``(n,)``."""
    n = len(x)
    centers = np.empty((k, x.shape[1]))
    centers[0] = x[rng.integers(n)]
    d2 = np.sum((x - centers[0]) ** 2, axis=1)
    for j in range(1, k):
        tot = d2.sum()
        idx = rng.choice(n, p=d2 / tot) if tot > 0 else rng.integers(n)
        centers[j] = x[idx]
        d2 = np.minimum(d2, np.sum((x - centers[j]) ** 2, axis=1))
    labels = np.full(n, -1)
    for _ in range(iters):
        dist = ((x[:, None, :] - centers[None]) ** 2).sum(-1)
        new = dist.argmin(1)
        if np.array_equal(new, labels):
            break
        labels = new
        for j in range(k):
            members = x[labels == j]
            if len(members):
                centers[j] = members.mean(0)
            else:  # empty cluster: restart it at the point worst served
                far = int(dist[np.arange(n), labels].argmax())
                centers[j] = x[far]
                labels[far] = j
    return labels


def _gauss_logpdf(x: np.ndarray, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
    """log N(x_t | mu_k, Sigma_k) for all t, k: ``(T, K)``."""
    d = x.shape[1]
    chol = np.linalg.cholesky(covs)
    # Whitening by the inverse Cholesky factors in one einsum: a triangular solve per state
    # with thousands of right-hand sides goes through multi-threaded BLAS, which is slow for
    # 6x6 systems (and very slow on a loaded machine).
    li = np.linalg.inv(chol)
    z = np.einsum("kij,tkj->tki", li, x[:, None, :] - means[None, :, :])
    half_logdet = np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(1)
    return -0.5 * np.einsum("tki,tki->tk", z, z) - half_logdet - 0.5 * d * _LOG2PI


def _duration_pmf(mu: np.ndarray, sigma: np.ndarray, d_max: int) -> np.ndarray:
    """Discretised Gaussian durations on ``1..d_max``, rows normalised: ``(K, d_max)``."""
    d = np.arange(1, d_max + 1, dtype=float)
    logp = -0.5 * ((d[None, :] - mu[:, None]) / sigma[:, None]) ** 2
    p = np.exp(logp - logp.max(axis=1, keepdims=True))
    return p / p.sum(axis=1, keepdims=True)


class HSMM:
    """Hidden semi-Markov model with Gaussian emissions and Gaussian durations.

    Parameters
    ----------
    n_states : int
        Number of states K.
    n_restarts : int
        EM restarts from different k-means initialisations; the best log-likelihood is kept.
    max_iter : int
        EM iterations per restart.
    tol : float
        Convergence: stop when the penalised log-likelihood improves by less than
        ``tol * |value|``.
    reg : float
        Covariance regularisation relative to each dimension's variance (see module docstring).
    duration_reg : float
        Relative duration spread added in quadrature: ``sigma^2 = var(runs) + (duration_reg *
        mu)^2 + 1`` (steps^2), so a state seen once still has a spread and timing a little slower
        or faster than demonstrated stays plausible.
    d_max_sigmas : float
        ``d_max = ceil(max_i(mu_i + d_max_sigmas * sigma_i))``; at least 4 as in the paper.
    rest_speed : float
        Relative speed (fraction of the largest speed in the data) below which a demonstration
        counts as starting / ending at rest, when the caller does not say.
    observe : {"position", "state"}
        What the online update observes. ``"state"``: the paper's ``N(xi | mu_i, Sigma_i)``
        over ``[x, xdot]``. ``"position"`` (default): the Gaussians' marginals on x. With the
        near-free control of R = 1e-8 the MPC brakes only at the last step before a predicted
        switch into a slow state (a corner), while a full-state filter keeps the fast state
        until the robot has slowed, so the switch is postponed step after step until the
        duration tail forces it: the robot overshoots corners and lags (closed loop, letter M:
        mean / max path error 14-22 / 75-187 mm with "state", 4-6 / 8-11 mm with "position").
        Position evidence still re-aligns the timing to where the robot really is.
    gate : float or None
        Online update: if the measured state's Mahalanobis distance to every state exceeds
        ``gate`` (in standard deviations), the measurement is ignored and the predicted forward
        variable kept. Without it a state that is far from every Gaussian still pins the forward
        variable to the least-bad state (typically the one whose velocity matches), which stalls
        the predicted sequence and lets the MPC chase that velocity. None disables the gate.
    min_loglik : float
        Online update: if the best state's log-likelihood is below this, the measurement is
        ignored as well. Default: float64 underflow, i.e. "every likelihood is zero".
    seed : int
        Seed of the restarts' k-means initialisations.

    Attributes
    ----------
    means : ndarray (K, D)
    covariances : ndarray (K, D, D)
    priors : ndarray (K,)
    transitions : ndarray (K, K)
        HSMM transitions: zero diagonal, except the absorbing final state, whose row is its own
        unit vector. A state never left in the data moves on to the next state in time order.
    hmm_transitions : ndarray (K, K)
        The HMM's transitions (with self-transitions) learnt by EM.
    duration_means, duration_stds : ndarray (K,)
        Gaussian state durations in steps.
    final_state : int
        The absorbing state reached at the end of the full demonstrations.
    d_max : int
        Length of the duration buffer.
    log_likelihood_ : float
        Data log-likelihood (HMM) of the kept restart.
    history_ : list of float
        Penalised log-likelihood per EM iteration of the kept restart (non-decreasing).
    restart_log_likelihoods_ : list of float
        Final data log-likelihood of every restart.
    paused : bool
        When True, :meth:`update` leaves the forward variable unchanged (the shield is active,
        paper Sec. III-D: pausing keeps the motion from skipping the part missed while stopped).

    States are ordered by their mean time of occupancy in the demonstrations that start at rest,
    so state 0 starts the motion.
    """

    def __init__(
        self,
        n_states: int,
        *,
        n_restarts: int = 5,
        max_iter: int = 100,
        tol: float = 1e-6,
        reg: float = 1e-3,
        duration_reg: float = 0.1,
        d_max_sigmas: float = 4.0,
        rest_speed: float = 0.02,
        observe: str = "position",
        gate: float | None = 8.0,
        min_loglik: float = LOG_TINY,
        seed: int = 0,
    ) -> None:
        require(
            isinstance(n_states, (int, np.integer)) and n_states >= 1,
            "n_states",
            f"must be an integer >= 1, got {n_states!r}",
        )
        require(n_restarts >= 1, "n_restarts", f"must be >= 1, got {n_restarts}")
        require(max_iter >= 1, "max_iter", f"must be >= 1, got {max_iter}")
        require(tol >= 0, "tol", f"must be >= 0, got {tol}")
        require(reg >= 0, "reg", f"must be >= 0, got {reg}")
        require(duration_reg >= 0, "duration_reg", f"must be >= 0, got {duration_reg}")
        require(d_max_sigmas >= 4, "d_max_sigmas", f"must be >= 4, got {d_max_sigmas}")
        require(0 <= rest_speed < 1, "rest_speed", f"must be in [0, 1), got {rest_speed}")
        require(gate is None or gate > 0, "gate", f"must be > 0 or None, got {gate}")
        require(
            observe in ("position", "state"),
            "observe",
            f"must be 'position' or 'state', got {observe!r}",
        )
        self.n_states = int(n_states)
        self.n_restarts = int(n_restarts)
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.reg = float(reg)
        self.duration_reg = float(duration_reg)
        self.d_max_sigmas = float(d_max_sigmas)
        self.rest_speed = float(rest_speed)
        self.observe = str(observe)
        self.gate = None if gate is None else float(gate)
        self.min_loglik = float(min_loglik)
        self.seed = int(seed)
        self.means: np.ndarray | None = None
        self.log_likelihood_ = float("nan")
        self.history_: list[float] = []
        self.restart_log_likelihoods_: list[float] = []
        self.paused = False
        self._alpha: np.ndarray | None = None
        self._predict_maps: dict[int, np.ndarray] = {}

    # --- construction from parameters ------------------------------------------------------

    @classmethod
    def from_params(
        cls,
        means: np.ndarray,
        covariances: np.ndarray,
        priors: np.ndarray,
        transitions: np.ndarray,
        duration_means: np.ndarray,
        duration_stds: np.ndarray,
        final_state: int | None = None,
        hmm_transitions: np.ndarray | None = None,
        **kwargs: Any,
    ) -> HSMM:
        """Build a model from given parameters (a known HSMM, or a loaded one).

        ``transitions`` must have a zero diagonal except on absorbing rows (unit vectors);
        ``final_state`` defaults to the last absorbing state (or K - 1).
        """
        means = np.asarray(means, float)
        k = means.shape[0] if means.ndim == 2 else 0
        model = cls(max(k, 1), **kwargs)
        model._set_params(
            means,
            covariances,
            priors,
            transitions,
            duration_means,
            duration_stds,
            final_state,
            hmm_transitions,
        )
        return model

    def _set_params(
        self,
        means: np.ndarray,
        covariances: np.ndarray,
        priors: np.ndarray,
        transitions: np.ndarray,
        duration_means: np.ndarray,
        duration_stds: np.ndarray,
        final_state: int | None,
        hmm_transitions: np.ndarray | None,
        where: str = "parameters",
    ) -> None:
        means = np.asarray(means, float)
        if means.ndim != 2 or not np.all(np.isfinite(means)):
            raise SafeShieldError(
                f"{where}: 'means' must be a finite (K, D) array, got {means.shape}"
            )
        k, d = means.shape
        shapes = {
            "covariances": (k, d, d),
            "priors": (k,),
            "transitions": (k, k),
            "duration_means": (k,),
            "duration_stds": (k,),
        }
        arrs = {
            "covariances": covariances,
            "priors": priors,
            "transitions": transitions,
            "duration_means": duration_means,
            "duration_stds": duration_stds,
        }
        if hmm_transitions is not None:
            shapes["hmm_transitions"] = (k, k)
            arrs["hmm_transitions"] = hmm_transitions
        out = {}
        for name, shape in shapes.items():
            a = np.asarray(arrs[name], float)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise SafeShieldError(
                    f"{where}: {name!r} must be a finite array of shape {shape}, got {a.shape}"
                )
            out[name] = a
        covs = 0.5 * (out["covariances"] + np.swapaxes(out["covariances"], 1, 2))
        try:
            np.linalg.cholesky(covs)
        except np.linalg.LinAlgError:
            raise SafeShieldError(f"{where}: 'covariances' are not all positive definite") from None
        trans = out["transitions"]
        if np.any(trans < 0) or not np.allclose(trans.sum(1), 1.0, atol=1e-8):
            raise SafeShieldError(f"{where}: 'transitions' rows must be probabilities summing to 1")
        absorbing = np.isclose(np.diag(trans), 1.0)
        if np.any(~absorbing & (np.diag(trans) > 1e-12)):
            raise SafeShieldError(
                f"{where}: 'transitions' must have a zero diagonal except on absorbing rows"
            )
        pri = out["priors"]
        if np.any(pri < 0) or not math.isclose(pri.sum(), 1.0, abs_tol=1e-8):
            raise SafeShieldError(f"{where}: 'priors' must be probabilities summing to 1")
        if np.any(out["duration_stds"] <= 0) or np.any(out["duration_means"] <= 0):
            raise SafeShieldError(f"{where}: 'duration_means' and 'duration_stds' must be > 0")
        if final_state is None:
            idx = np.flatnonzero(absorbing)
            final_state = int(idx[-1]) if idx.size else k - 1
        if not 0 <= int(final_state) < k:
            raise SafeShieldError(f"{where}: 'final_state' {final_state} not in 0..{k - 1}")
        self.n_states = k
        self.means = means
        self.covariances = covs
        self.priors = pri / pri.sum()
        self.transitions = trans / trans.sum(1, keepdims=True)
        self.hmm_transitions = out.get("hmm_transitions", self.transitions.copy())
        self.duration_means = out["duration_means"]
        self.duration_stds = out["duration_stds"]
        self.final_state = int(final_state)
        self._prepare()

    def _prepare(self) -> None:
        """Precompute what the online forward variable needs."""
        mu, sd = self.duration_means, self.duration_stds
        self.d_max = max(1, int(math.ceil(float(np.max(mu + self.d_max_sigmas * sd)))))
        self._pdur = _duration_pmf(mu, sd, self.d_max)
        dim = self.means.shape[1]
        if self.observe == "position" and dim % 2:
            raise SafeShieldError(
                f"observe='position' needs xi = [x, xdot] (even dimension), got dimension {dim}"
            )
        self._obs_idx = np.arange(dim // 2 if self.observe == "position" else dim)
        chol = np.linalg.cholesky(self.covariances)
        self._chol_inv = np.stack([solve_triangular(c, np.eye(dim), lower=True) for c in chol])
        # Observation model of the online update: the Gaussians' marginals on the observed dims.
        idx = self._obs_idx
        sub = self.covariances[:, idx[:, None], idx[None, :]]
        chol_o = np.linalg.cholesky(sub)
        self._obs_means = np.ascontiguousarray(self.means[:, idx])
        self._obs_chol_inv = np.stack(
            [solve_triangular(c, np.eye(len(idx)), lower=True) for c in chol_o]
        )
        self._log_norm = (
            -np.log(np.diagonal(chol_o, axis1=1, axis2=2)).sum(1) - 0.5 * len(idx) * _LOG2PI
        )
        self._trans_t = np.ascontiguousarray(self.transitions)
        self._predict_maps = {}
        self.reset()

    def _require_fitted(self) -> None:
        if self.means is None:
            raise SafeShieldError("HSMM is not fitted: call fit(demos) or load a model first")

    @property
    def dim(self) -> int:
        """Dimension D of the observations."""
        self._require_fitted()
        return int(self.means.shape[1])

    @property
    def precisions(self) -> np.ndarray:
        """Inverse covariances ``(K, D, D)`` (symmetric), computed from the Cholesky factors."""
        self._require_fitted()
        p = np.einsum("kji,kjl->kil", self._chol_inv, self._chol_inv)
        return 0.5 * (p + np.swapaxes(p, 1, 2))

    # --- learning --------------------------------------------------------------------------

    def fit(
        self,
        demos: Sequence[np.ndarray],
        starts_at_rest: Sequence[bool] | None = None,
        ends_at_rest: Sequence[bool] | None = None,
    ) -> HSMM:
        """Learn the model from demonstrations.

        Parameters
        ----------
        demos : sequence of arrays (T_n, D)
            Demonstrations (full and partial).
        starts_at_rest, ends_at_rest : sequence of bool, optional
            Whether each demonstration begins / ends at rest, i.e. whether its first / last
            segment is a complete state duration. By default inferred from the speed (second half
            of the dimensions, ``xi = [x, xdot]``) against ``rest_speed``.

        Returns
        -------
        HSMM
            ``self``, fitted.
        """
        xs = _as_demos(demos)
        k = self.n_states
        data = np.concatenate(xs)
        n_tot, dim = data.shape
        if n_tot < k:
            raise DemoDataError(f"demos: {n_tot} samples for {k} states")
        rest0, rest1 = self._rest_flags(xs, starts_at_rest, ends_at_rest)
        var = data.var(axis=0)
        var = np.maximum(var, 1e-12 * max(float(var.max()), 1e-300))
        psi = self.reg * np.diag(self._reg_scale(var)) * (n_tot / k)
        nu = float(dim + 2) if self.reg > 0 else 0.0
        scale = np.sqrt(var)
        best = None
        self.restart_log_likelihoods_ = []
        for rng in (
            np.random.default_rng(s)
            for s in np.random.SeedSequence(self.seed).spawn(self.n_restarts)
        ):
            labels = _kmeans(data / scale, k, rng)
            params = self._init_params(xs, data, labels, psi, nu)
            params, ll, hist = self._em(xs, params, psi, nu)
            self.restart_log_likelihoods_.append(ll)
            if best is None or ll > best[1]:
                best = (params, ll, hist)
        params, self.log_likelihood_, self.history_ = best
        self._finalise(xs, params, rest0, rest1)
        return self

    @staticmethod
    def _reg_scale(var: np.ndarray) -> np.ndarray:
        """Per-dimension variance scale of the regulariser: the mean variance of its quantity.

        For ``xi = [x, xdot]`` (even D) all position axes share one scale and all velocity axes
        another: axes of one quantity share units, and a thin direction (the depth of a letter
        drawn in a plane) must not get a vanishing floor, or EM gains more by giving each
        demonstration its own state along that direction than by following the path.
        """
        d = len(var)
        if d % 2:
            return var.copy()
        h = d // 2
        return np.concatenate([np.full(h, var[:h].mean()), np.full(h, var[h:].mean())])

    def _rest_flags(
        self, xs: list[np.ndarray], s0: Sequence[bool] | None, s1: Sequence[bool] | None
    ) -> tuple[list[bool], list[bool]]:
        n = len(xs)
        for name, flags in (("starts_at_rest", s0), ("ends_at_rest", s1)):
            if flags is not None and len(flags) != n:
                raise DemoDataError(f"{name}: {len(flags)} flags for {n} demonstrations")
        dim = xs[0].shape[1]
        if dim % 2 == 0:
            speeds = [np.linalg.norm(x[:, dim // 2 :], axis=1) for x in xs]
            vmax = max(float(s.max()) for s in speeds)
            thr = self.rest_speed * vmax
            auto0 = [bool(s[0] <= thr) for s in speeds]
            auto1 = [bool(s[-1] <= thr) for s in speeds]
        else:  # no velocity half to look at: take every segment as complete
            auto0 = auto1 = [True] * n
        return (
            list(map(bool, s0)) if s0 is not None else auto0,
            list(map(bool, s1)) if s1 is not None else auto1,
        )

    def _init_params(
        self,
        xs: list[np.ndarray],
        data: np.ndarray,
        labels: np.ndarray,
        psi: np.ndarray,
        nu: float,
    ) -> dict[str, np.ndarray]:
        k, dim = self.n_states, data.shape[1]
        means = np.empty((k, dim))
        covs = np.empty((k, dim, dim))
        for j in range(k):
            m = data[labels == j]
            means[j] = m.mean(0)
            c = m - means[j]
            covs[j] = (c.T @ c + psi) / (len(m) + nu)
        # Transitions and priors from the k-means labels along the demonstrations, smoothed so
        # every transition stays possible for EM to decide.
        counts = np.full((k, k), 1e-3)
        pri = np.full(k, 1e-3)
        start = 0
        for x in xs:
            lab = labels[start : start + len(x)]
            start += len(x)
            pri[lab[0]] += 1
            np.add.at(counts, (lab[:-1], lab[1:]), 1.0)
        return {
            "means": means,
            "covs": covs,
            "priors": pri / pri.sum(),
            "trans": counts / counts.sum(1, keepdims=True),
        }

    def _log_prior(self, covs: np.ndarray, psi: np.ndarray, nu: float) -> float:
        if self.reg == 0:
            return 0.0
        _, logdet = np.linalg.slogdet(covs)
        tr = np.trace(np.linalg.solve(covs, np.broadcast_to(psi, covs.shape)), axis1=1, axis2=2)
        return float(np.sum(-0.5 * nu * logdet - 0.5 * tr))

    def _estep(
        self, xs: list[np.ndarray], p: dict[str, np.ndarray]
    ) -> tuple[float, list[np.ndarray], np.ndarray]:
        """Scaled forward-backward over all demonstrations at once (padded)."""
        k = self.n_states
        lengths = np.array([len(x) for x in xs])
        n, tmax = len(xs), int(lengths.max())
        logb = _gauss_logpdf(np.concatenate(xs), p["means"], p["covs"])
        shift = logb.max(1, keepdims=True)
        b_flat = np.exp(np.maximum(logb - shift, _EM_LOG_FLOOR))
        # Padding: emission 1 after a demonstration's end keeps alpha normalised with scale 1 and
        # beta at 1 (rows of A sum to 1), so padded steps contribute nothing.
        b = np.ones((n, tmax, k))
        valid = np.arange(tmax)[None, :] < lengths[:, None]
        b[valid] = b_flat
        a_mat = p["trans"]
        alpha = np.empty((n, tmax, k))
        c = np.ones((n, tmax))
        a = p["priors"] * b[:, 0]
        c[:, 0] = a.sum(1)
        alpha[:, 0] = a / c[:, :1]
        for t in range(1, tmax):
            a = (alpha[:, t - 1] @ a_mat) * b[:, t]
            ct = a.sum(1)
            c[:, t] = ct
            alpha[:, t] = a / ct[:, None]
        beta = np.ones((n, tmax, k))
        a_t = a_mat.T
        for t in range(tmax - 2, -1, -1):
            bt = ((b[:, t + 1] * beta[:, t + 1]) @ a_t) / c[:, t + 1, None]
            beta[:, t] = np.where(valid[:, t + 1, None], bt, 1.0)
        loglik = float(np.log(c[valid]).sum() + shift.sum())
        gamma = alpha * beta
        gamma /= gamma.sum(2, keepdims=True)
        w = b[:, 1:] * beta[:, 1:] / c[:, 1:, None] * valid[:, 1:, None]
        xi_sum = a_mat * np.einsum("nti,ntj->ij", alpha[:, :-1], w)
        return loglik, [gamma[i, : lengths[i]] for i in range(n)], xi_sum

    def _mstep(
        self,
        xs: list[np.ndarray],
        gammas: list[np.ndarray],
        xi_sum: np.ndarray,
        p: dict[str, np.ndarray],
        psi: np.ndarray,
        nu: float,
    ) -> dict[str, np.ndarray]:
        data = np.concatenate(xs)
        g = np.concatenate(gammas)
        nk = g.sum(0)
        means = p["means"].copy()
        occupied = nk > 1e-10
        means[occupied] = (g.T @ data)[occupied] / nk[occupied, None]
        covs = np.empty_like(p["covs"])
        for j in range(self.n_states):
            c = data - means[j]
            covs[j] = ((c * g[:, j : j + 1]).T @ c + psi) / (nk[j] + nu)
        covs = 0.5 * (covs + np.swapaxes(covs, 1, 2))
        if np.any(~occupied):  # a state no data point visits keeps its previous Gaussian
            covs[~occupied] = p["covs"][~occupied]
        priors = np.mean([gm[0] for gm in gammas], axis=0)
        rows = xi_sum.sum(1)
        trans = p["trans"].copy()
        ok = rows > 1e-300
        trans[ok] = xi_sum[ok] / rows[ok, None]
        return {"means": means, "covs": covs, "priors": priors / priors.sum(), "trans": trans}

    def _em(
        self, xs: list[np.ndarray], p: dict[str, np.ndarray], psi: np.ndarray, nu: float
    ) -> tuple[dict[str, np.ndarray], float, list[float]]:
        hist: list[float] = []
        for _ in range(self.max_iter):
            ll, gammas, xi_sum = self._estep(xs, p)
            obj = ll + self._log_prior(p["covs"], psi, nu)
            converged = bool(hist) and obj - hist[-1] < self.tol * abs(obj)
            hist.append(obj)
            if converged:
                break
            p = self._mstep(xs, gammas, xi_sum, p, psi, nu)
        else:
            ll, gammas, _ = self._estep(xs, p)
            hist.append(ll + self._log_prior(p["covs"], psi, nu))
        p["gammas"] = gammas  # type: ignore[assignment]
        return p, ll, hist

    def _viterbi(self, x: np.ndarray, p: dict[str, np.ndarray]) -> np.ndarray:
        logb = _gauss_logpdf(x, p["means"], p["covs"])
        with np.errstate(divide="ignore"):
            log_a = np.log(p["trans"])
            delta = np.log(p["priors"]) + logb[0]
        psi = np.empty((len(x), self.n_states), dtype=int)
        for t in range(1, len(x)):
            scores = delta[:, None] + log_a
            psi[t] = scores.argmax(0)
            delta = scores[psi[t], np.arange(self.n_states)] + logb[t]
        path = np.empty(len(x), dtype=int)
        path[-1] = int(delta.argmax())
        for t in range(len(x) - 1, 0, -1):
            path[t - 1] = psi[t, path[t]]
        return path

    def _finalise(
        self, xs: list[np.ndarray], p: dict[str, Any], rest0: list[bool], rest1: list[bool]
    ) -> None:
        k = self.n_states
        gammas = p.pop("gammas")
        # Order states by mean occupancy time in the demonstrations that start at rest (their
        # clock starts with the motion); fall back to the normalised phase of all of them.
        idx = [i for i, r in enumerate(rest0) if r] or list(range(len(xs)))
        num = np.zeros(k)
        den = np.zeros(k)
        for i in idx:
            t = np.arange(len(xs[i]), dtype=float)
            if not rest0[i]:
                t = t / max(len(xs[i]) - 1, 1)
            num += gammas[i].T @ t
            den += gammas[i].sum(0)
        key = np.where(den > 1e-10, num / np.maximum(den, 1e-300), np.inf)
        order = np.argsort(key, kind="stable")
        p = {
            "means": p["means"][order],
            "covs": p["covs"][order],
            "priors": p["priors"][order],
            "trans": p["trans"][np.ix_(order, order)],
        }
        gammas = [g[:, order] for g in gammas]
        ends = [i for i, r in enumerate(rest1) if r]
        if ends:
            final = int(np.sum([gammas[i][-1] for i in ends], axis=0).argmax())
        else:
            final = k - 1
        # Durations from run lengths of the Viterbi segmentation; a demonstration's first
        # (last) run counts only if it starts (ends) at rest, else that segment is censored.
        runs: list[list[int]] = [[] for _ in range(k)]
        censored: list[list[int]] = [[] for _ in range(k)]
        for i, x in enumerate(xs):
            path = self._viterbi(x, p)
            cuts = np.flatnonzero(np.diff(path)) + 1
            starts = np.concatenate([[0], cuts])
            stops = np.concatenate([cuts, [len(path)]])
            for j, (a, b) in enumerate(zip(starts, stops)):
                first, last = j == 0, j == len(starts) - 1
                complete = (not first or rest0[i]) and (not last or rest1[i])
                (runs if complete else censored)[path[a]].append(int(b - a))
        mu = np.empty(k)
        sd = np.empty(k)
        nk = np.concatenate(gammas).sum(0)
        for j in range(k):
            r = runs[j] or censored[j]
            if r:
                mu[j] = float(np.mean(r))
                var = float(np.var(r))
            else:  # never on a Viterbi path: expected occupancy per demonstration
                mu[j] = max(1.0, float(nk[j]) / len(xs))
                var = (0.3 * mu[j]) ** 2
            sd[j] = math.sqrt(var + (self.duration_reg * mu[j]) ** 2 + 1.0)
        trans = p["trans"].copy()
        np.fill_diagonal(trans, 0.0)
        rows = trans.sum(1)
        # A state never left in the data (a partial demonstration ended in it) goes on to the
        # next state in time order, where the motion continues; only the final state absorbs.
        for j in np.flatnonzero(rows < 1e-12):
            if j != final:
                trans[j, j + 1 if j + 1 < k else final] = 1.0
        trans[final] = 0.0
        trans /= np.maximum(trans.sum(1, keepdims=True), 1e-300)
        trans[final, final] = 1.0
        self._set_params(p["means"], p["covs"], p["priors"], trans, mu, sd, final, p["trans"])

    # --- scores ------------------------------------------------------------------------------

    def hmm_log_likelihood(self, demos: Sequence[np.ndarray]) -> float:
        """Log-likelihood of demonstrations under the HMM (with self-transitions) used by EM."""
        self._require_fitted()
        p = {
            "means": self.means,
            "covs": self.covariances,
            "priors": self.priors,
            "trans": self.hmm_transitions,
        }
        return self._estep(_as_demos(demos), p)[0]

    def forward(self, demo: np.ndarray) -> tuple[np.ndarray, float]:
        """Run the forward variable along one demonstration, without touching the online state.

        Returns
        -------
        probs : ndarray (T, K)
            ``P(s_t = i | xi_1..t)`` per step.
        loglik : float
            HSMM log-likelihood ``log p(xi_1..T)`` (exact, also where the online update would
            fall back to the prediction).
        """
        self._require_fitted()
        x = _as_demos([demo])[0]
        if x.shape[1] != self.dim:
            raise SafeShieldError(f"demo: dimension {x.shape[1]}, model has {self.dim}")
        saved = (self._alpha, self.paused)
        self.reset()
        probs = np.empty((len(x), self.n_states))
        total = 0.0
        try:
            for t in range(len(x)):
                probs[t] = self.update(x[t])
                total += self._last_log_evidence
        finally:
            self._alpha, self.paused = saved
        return probs, total

    def score(self, demos: Sequence[np.ndarray]) -> float:
        """Total HSMM log-likelihood of demonstrations (sum of :meth:`forward`'s)."""
        return float(sum(self.forward(d)[1] for d in _as_demos(demos)))

    # --- online forward variable ----------------------------------------------------------

    def reset(self) -> None:
        """Start a new reproduction: the next :meth:`update` starts from the priors; unpause."""
        self._alpha = None
        self.paused = False
        self._last_log_evidence = 0.0

    @property
    def state_probabilities(self) -> np.ndarray:
        """``P(s_k = i | xi_1..k)`` now, ``(K,)``; the priors before the first update."""
        self._require_fitted()
        if self._alpha is None:
            return self.priors.copy()
        return self._alpha.sum(1)

    @property
    def duration_pmf(self) -> np.ndarray:
        """Discretised duration distributions ``p_i(d)``, ``d = 1..d_max``: ``(K, d_max)``."""
        self._require_fitted()
        return self._pdur.copy()

    @property
    def alpha(self) -> np.ndarray | None:
        """The duration buffer ``(K, d_max)`` (a copy), or None before the first update."""
        return None if self._alpha is None else self._alpha.copy()

    def set_alpha(self, alpha: np.ndarray | None) -> None:
        """Restore a forward variable returned by :attr:`alpha` (None: before the first update).

        Lets a caller keep one model and carry per-episode state outside it (SB3's recurrent
        ``state``). The buffer is validated and renormalised.
        """
        self._require_fitted()
        if alpha is None:
            self._alpha = None
            return
        a = np.asarray(alpha, dtype=float)
        shape = (self.n_states, self.d_max)
        if a.shape != shape or not np.all(np.isfinite(a)) or np.any(a < 0) or a.sum() <= 0:
            raise SafeShieldError(
                f"alpha: expected a non-negative finite array of shape {shape} "
                f"with positive sum, got shape {a.shape}"
            )
        self._alpha = a / a.sum()

    def mahalanobis2(self, xi: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distance of ``xi`` to every state on the observed dimensions
        (see ``observe``), ``(K,)``."""
        z = np.einsum("kij,kj->ki", self._obs_chol_inv, xi[None, self._obs_idx] - self._obs_means)
        return np.einsum("ki,ki->k", z, z)

    def log_likelihoods(self, xi: np.ndarray) -> np.ndarray:
        """Observation log-likelihoods ``log N(xi_obs | mu_i, Sigma_i)`` of every state, ``(K,)``
        (the marginal on the observed dimensions, see ``observe``)."""
        return self._log_norm - 0.5 * self.mahalanobis2(np.asarray(xi, float))

    def update(self, xi: np.ndarray) -> np.ndarray:
        """Advance the forward variable one step with the measured state ``xi``.

        Does nothing while :attr:`paused`. Returns the state probabilities ``(K,)``.
        """
        self._require_fitted()
        if self.paused:
            return self.state_probabilities
        xi = np.asarray(xi, dtype=float)
        if xi.shape != (self.means.shape[1],):
            raise SafeShieldError(f"xi: shape {xi.shape}, expected ({self.means.shape[1]},)")
        post = np.empty_like(self._pdur)
        has = self._alpha is not None
        self._last_log_evidence = forward_update(
            self._alpha if has else post, has, self.priors, self._pdur, self._trans_t,
            self._obs_chol_inv, self._obs_idx, self._obs_means, self._log_norm,
            math.inf if self.gate is None else self.gate * self.gate, self.min_loglik, xi, post,
        )  # fmt: skip
        self._alpha = post
        return post.sum(1)

    def _predict_map(self, n: int) -> np.ndarray:
        """Exit responses ``G (K, n, K)``: ``G[l, tau, i]`` is the probability of state ``i``
        ``tau`` steps after a unit of mass leaves state ``l`` (``tau = 0``: the step it enters
        its successor with a fresh duration). The prediction is linear in ``alpha``: the mass
        of ``l`` with ``j + 1`` steps left exits at step ``j``, so step ``r`` gets
        ``sum_j G[l, r - j] alpha[l, j]``, a convolution (:func:`predict_probabilities`)."""
        g = self._predict_maps.get(n)
        if g is not None:
            return g
        k = self.n_states
        g = np.empty((n, k, k))
        buf = self.transitions[:, :, None] * self._pdur[None]  # (l, i, d)
        for tau in range(n):
            g[tau] = buf.sum(2)  # (l, i)
            exits = buf[:, :, 0]
            nxt = np.empty_like(buf)
            nxt[:, :, :-1] = buf[:, :, 1:]
            nxt[:, :, -1] = 0.0
            nxt += (exits @ self.transitions)[:, :, None] * self._pdur[None]
            buf = nxt
        # by the state the mass leaves: predict() applies only the states holding mass, a few
        # of K; (K, n, K) is 57 kB for K = 12, n = 50 (a dense (n K, d_max K) map is 2.9 MB,
        # memory-bound between env steps)
        g = np.ascontiguousarray(g.transpose(1, 0, 2))
        self._predict_maps[n] = g
        return g

    def predict_probabilities(self, n_steps: int) -> np.ndarray:
        """State probabilities of the next ``n_steps`` steps with observation likelihood 1.

        Returns ``(n_steps, K)``; row r is step k + 1 + r. The forward recursion without
        observations is linear, so it is applied as precomputed matrices, one per state; states
        holding less than 1e-14 of the largest state's mass are skipped (relative error below
        ``1e-14 K``).
        """
        self._require_fitted()
        n = int(n_steps)
        if n < 1:
            raise SafeShieldError(f"n_steps must be >= 1, got {n_steps!r}")
        if self._alpha is None:
            # Before any measurement the next step is the prior one, alpha = priors x durations.
            alpha0 = self.priors[:, None] * self._pdur
            if n == 1:
                return self.priors[None, :].copy()
            rest = self._predict_from(alpha0, n - 1)
            return np.concatenate([self.priors[None, :], rest])
        return self._predict_from(self._alpha, n)

    def _predict_from(self, alpha: np.ndarray, n: int) -> np.ndarray:
        out = np.empty(n * self.n_states)
        predict_probabilities(alpha, self._predict_map(n), n, _MASS_CUTOFF, out)
        return out.reshape(n, self.n_states)

    def predict(self, n_steps: int) -> np.ndarray:
        """Predicted state sequence ``s_r = argmax_i alpha_{i,r}`` of the next ``n_steps`` steps.

        Returns an int array ``(n_steps,)``: entry r is the state of step k + 1 + r, the cost
        of the MPC's predicted state ``xi_{r+1}``.
        """
        return self.predict_probabilities(n_steps).argmax(axis=1)

    # --- sampling ------------------------------------------------------------------------------

    def sample(
        self, rng: np.random.Generator, max_steps: int = 100_000
    ) -> tuple[np.ndarray, np.ndarray]:
        """Draw one sequence: states from the priors and transitions, Gaussian durations
        (rounded, >= 1), Gaussian observations; it ends after the final state's duration.

        Returns ``(x (T, D), states (T,))``.
        """
        self._require_fitted()
        k = self.n_states
        chol = np.linalg.cholesky(self.covariances)
        states: list[int] = []
        s = int(rng.choice(k, p=self.priors))
        while len(states) < max_steps:
            d = max(1, int(round(rng.normal(self.duration_means[s], self.duration_stds[s]))))
            states.extend([s] * d)
            if s == self.final_state:
                break
            s = int(rng.choice(k, p=self.transitions[s]))
        st = np.asarray(states[:max_steps])
        z = rng.standard_normal((len(st), self.means.shape[1]))
        x = self.means[st] + np.einsum("tij,tj->ti", chol[st], z)
        return x, st

    # --- persistence -----------------------------------------------------------------------------

    _ARRAYS = (
        "means",
        "covariances",
        "priors",
        "transitions",
        "hmm_transitions",
        "duration_means",
        "duration_stds",
    )
    _HYPER = (
        "n_restarts",
        "max_iter",
        "tol",
        "reg",
        "duration_reg",
        "d_max_sigmas",
        "rest_speed",
        "observe",
        "gate",
        "min_loglik",
        "seed",
    )

    def to_dict(self) -> dict[str, Any]:
        """Parameters and metadata as plain JSON-serialisable values."""
        self._require_fitted()
        out: dict[str, Any] = {
            "format": MODEL_FORMAT,
            "n_states": self.n_states,
            "final_state": self.final_state,
        }
        out.update({h: getattr(self, h) for h in self._HYPER})
        out.update({a: getattr(self, a).tolist() for a in self._ARRAYS})
        out["log_likelihood"] = self.log_likelihood_
        out["history"] = list(self.history_)
        out["restart_log_likelihoods"] = list(self.restart_log_likelihoods_)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "model") -> HSMM:
        """Inverse of :meth:`to_dict`; errors name ``where`` and the missing / bad entry."""
        missing = [a for a in (*cls._ARRAYS, "final_state", "format") if a not in data]
        if missing:
            raise SafeShieldError(f"{where}: entry {missing[0]!r} missing")
        if data["format"] != MODEL_FORMAT:
            raise SafeShieldError(
                f"{where}: model format {data['format']!r}, expected {MODEL_FORMAT}"
            )
        hyper = {h: data[h] for h in cls._HYPER if h in data}
        means = np.asarray(data["means"], float)
        model = cls(max(means.shape[0] if means.ndim == 2 else 1, 1), **hyper)
        model._set_params(
            *(np.asarray(data[a], float) for a in cls._ARRAYS[:4]),
            np.asarray(data["duration_means"], float),
            np.asarray(data["duration_stds"], float),
            int(data["final_state"]),
            np.asarray(data["hmm_transitions"], float),
            where=where,
        )
        model.log_likelihood_ = float(data.get("log_likelihood", float("nan")))
        model.history_ = [float(v) for v in data.get("history", [])]
        model.restart_log_likelihoods_ = [float(v) for v in data.get("restart_log_likelihoods", [])]
        return model

    def save(self, path: str | Path) -> Path:
        """Write the model to ``.npz`` (arrays + a JSON metadata string) or ``.json``.

        Written atomically (:func:`safeshield_env.atomic.atomic_open`); no pickle either way.
        """
        path = Path(path)
        data = self.to_dict()
        with atomic_open(path, "wb") as f:
            if path.suffix == ".json":
                f.write(json.dumps(data).encode())
            else:
                arrays = {a: getattr(self, a) for a in self._ARRAYS}
                meta = {kk: v for kk, v in data.items() if kk not in self._ARRAYS}
                np.savez(f, meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> HSMM:
        """Read a model written by :meth:`save` (``.npz`` or ``.json``)."""
        path = Path(path)
        if not path.is_file():
            raise SafeShieldError(f"model file {path} not found")
        if path.suffix == ".json":
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise SafeShieldError(f"{path}: not a readable JSON model ({exc})") from None
            if not isinstance(data, dict):
                raise SafeShieldError(f"{path}: expected a JSON object")
            return cls.from_dict(data, str(path))
        try:
            with np.load(path, allow_pickle=False) as z:
                if "meta" not in z.files:
                    raise SafeShieldError(f"{path}: array 'meta' missing")
                data = json.loads(str(z["meta"]))
                for a in cls._ARRAYS:
                    if a not in z.files:
                        raise SafeShieldError(f"{path}: array {a!r} missing")
                    data[a] = z[a]
        except (OSError, ValueError) as exc:
            if isinstance(exc, SafeShieldError):
                raise
            raise SafeShieldError(f"{path}: not a readable model file ({exc})") from None
        return cls.from_dict(data, str(path))
