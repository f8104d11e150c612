"""The HSMM estimator: parameters, EM fit, scores, sampling (see ``policies.hsmm``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import solve_triangular

import policies.hsmm.io as model_io
from policies.hsmm.em import (
    as_demos,
    duration_pmf,
    estep,
    finalise,
    init_params,
    kmeans,
    reg_scale,
    rest_flags,
    run_em,
)
from policies.hsmm.filter import HSMMFilter
from safeshield_env.config import require
from safeshield_env.errors import DemoDataError, SafeShieldError

#: log of the smallest normal float64: a likelihood below it is zero in linear space.
LOG_TINY: float = float(np.log(np.finfo(float).tiny))
_LOG2PI = math.log(2.0 * math.pi)


class HSMM:
    """Hidden semi-Markov model with Gaussian emissions and Gaussian durations.

    The fitted attributes (trailing underscore) exist after [`fit`][policies.hsmm.model.HSMM.fit],
    [`from_params`][policies.hsmm.model.HSMM.from_params] or
    [`load`][policies.hsmm.model.HSMM.load]; the model is then read-only. The online forward
    variable lives in an [`HSMMFilter`][policies.hsmm.HSMMFilter] made by
    [`filter`][policies.hsmm.model.HSMM.filter], one per reproduction.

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
    means_ : ndarray (K, D)
        Gaussian means of the states.
    covariances_ : ndarray (K, D, D)
        Their full covariances.
    priors_ : ndarray (K,)
        Initial state probabilities.
    transitions_ : ndarray (K, K)
        HSMM transitions: zero diagonal, except the absorbing final state, whose row is its own
        unit vector. A state never left in the data moves on to the next state in time order.
    hmm_transitions_ : ndarray (K, K)
        The HMM's transitions (with self-transitions) learnt by EM.
    duration_means_ : ndarray (K,)
        Means of the Gaussian state durations (steps).
    duration_stds_ : ndarray (K,)
        Their standard deviations (steps).
    final_state_ : int
        The absorbing state reached at the end of the full demonstrations.
    d_max_ : int
        Length of the duration buffer.
    log_likelihood_ : float
        Data log-likelihood (HMM) of the kept restart.
    history_ : list of float
        Penalised log-likelihood per EM iteration of the kept restart (non-decreasing).
    restart_log_likelihoods_ : list of float
        Final data log-likelihood of every restart.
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
        self.means_: np.ndarray | None = None
        self.log_likelihood_ = float("nan")
        self.history_: list[float] = []
        self.restart_log_likelihoods_: list[float] = []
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
        self.means_ = means
        self.covariances_ = covs
        self.priors_ = pri / pri.sum()
        self.transitions_ = trans / trans.sum(1, keepdims=True)
        self.hmm_transitions_ = out.get("hmm_transitions", self.transitions_.copy())
        self.duration_means_ = out["duration_means"]
        self.duration_stds_ = out["duration_stds"]
        self.final_state_ = int(final_state)
        self._prepare()

    def _prepare(self) -> None:
        """Precompute what the online forward variable needs."""
        mu, sd = self.duration_means_, self.duration_stds_
        self.d_max_ = max(1, int(math.ceil(float(np.max(mu + self.d_max_sigmas * sd)))))
        self._pdur = duration_pmf(mu, sd, self.d_max_)
        dim = self.means_.shape[1]
        if self.observe == "position" and dim % 2:
            raise SafeShieldError(
                f"observe='position' needs xi = [x, xdot] (even dimension), got dimension {dim}"
            )
        self._obs_idx = np.arange(dim // 2 if self.observe == "position" else dim)
        chol = np.linalg.cholesky(self.covariances_)
        self._chol_inv = np.stack([solve_triangular(c, np.eye(dim), lower=True) for c in chol])
        # Observation model of the online update: the Gaussians' marginals on the observed dims.
        idx = self._obs_idx
        sub = self.covariances_[:, idx[:, None], idx[None, :]]
        chol_o = np.linalg.cholesky(sub)
        self._obs_means = np.ascontiguousarray(self.means_[:, idx])
        self._obs_chol_inv = np.stack(
            [solve_triangular(c, np.eye(len(idx)), lower=True) for c in chol_o]
        )
        self._log_norm = (
            -np.log(np.diagonal(chol_o, axis1=1, axis2=2)).sum(1) - 0.5 * len(idx) * _LOG2PI
        )
        self._trans_t = np.ascontiguousarray(self.transitions_)
        self._predict_maps = {}

    def _require_fitted(self) -> None:
        if getattr(self, "means_", None) is None:
            raise SafeShieldError("HSMM is not fitted: call fit(demos) or load a model first")

    @property
    def dim(self) -> int:
        """Dimension D of the observations."""
        self._require_fitted()
        return int(self.means_.shape[1])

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
        xs = as_demos(demos)
        k = self.n_states
        data = np.concatenate(xs)
        n_tot, dim = data.shape
        if n_tot < k:
            raise DemoDataError(f"demos: {n_tot} samples for {k} states")
        rest0, rest1 = rest_flags(xs, starts_at_rest, ends_at_rest, self.rest_speed)
        var = data.var(axis=0)
        var = np.maximum(var, 1e-12 * max(float(var.max()), 1e-300))
        psi = self.reg * np.diag(reg_scale(var)) * (n_tot / k)
        nu = float(dim + 2) if self.reg > 0 else 0.0
        scale = np.sqrt(var)
        best = None
        self.restart_log_likelihoods_ = []
        for rng in (
            np.random.default_rng(s)
            for s in np.random.SeedSequence(self.seed).spawn(self.n_restarts)
        ):
            labels = kmeans(data / scale, k, rng)
            params = init_params(k, xs, data, labels, psi, nu)
            params, ll, hist = run_em(xs, params, psi, nu, self.max_iter, self.tol)
            self.restart_log_likelihoods_.append(ll)
            if best is None or ll > best[1]:
                best = (params, ll, hist)
        params, self.log_likelihood_, self.history_ = best
        fitted = finalise(xs, params, rest0, rest1, self.duration_reg)
        self._set_params(**fitted)
        return self

    def hmm_log_likelihood(self, demos: Sequence[np.ndarray]) -> float:
        """Log-likelihood of demonstrations under the HMM (with self-transitions) used by EM."""
        self._require_fitted()
        p = {
            "means": self.means_,
            "covs": self.covariances_,
            "priors": self.priors_,
            "trans": self.hmm_transitions_,
        }
        return estep(as_demos(demos), p)[0]

    def forward(self, demo: np.ndarray) -> tuple[np.ndarray, float]:
        """Run a fresh forward variable ([`filter`][policies.hsmm.model.HSMM.filter]) along one
        demonstration.

        Returns
        -------
        probs : ndarray (T, K)
            ``P(s_t = i | xi_1..t)`` per step.
        loglik : float
            HSMM log-likelihood ``log p(xi_1..T)`` (exact, also where the online update would
            fall back to the prediction).
        """
        self._require_fitted()
        x = as_demos([demo])[0]
        if x.shape[1] != self.dim:
            raise SafeShieldError(f"demo: dimension {x.shape[1]}, model has {self.dim}")
        f = self.filter()
        probs = np.empty((len(x), self.n_states))
        total = 0.0
        for t in range(len(x)):
            probs[t] = f.update(x[t])
            total += f.last_log_evidence
        return probs, total

    def score(self, demos: Sequence[np.ndarray]) -> float:
        """Total HSMM log-likelihood of demonstrations (sum of
        [`forward`][policies.hsmm.model.HSMM.forward]'s)."""
        return float(sum(self.forward(d)[1] for d in as_demos(demos)))

    def filter(self) -> HSMMFilter:
        """A new online forward variable ([`HSMMFilter`][policies.hsmm.HSMMFilter]) of this
        model."""
        return HSMMFilter(self)

    # --- observation model, prediction maps (read by HSMMFilter) ------------------------------

    @property
    def duration_pmf(self) -> np.ndarray:
        """Discretised duration distributions ``p_i(d)``, ``d = 1..d_max``: ``(K, d_max)``."""
        self._require_fitted()
        return self._pdur.copy()

    def mahalanobis2(self, xi: np.ndarray) -> np.ndarray:
        """Squared Mahalanobis distance of ``xi`` to every state on the observed dimensions
        (see ``observe``), ``(K,)``."""
        z = np.einsum("kij,kj->ki", self._obs_chol_inv, xi[None, self._obs_idx] - self._obs_means)
        return np.einsum("ki,ki->k", z, z)

    def log_likelihoods(self, xi: np.ndarray) -> np.ndarray:
        """Observation log-likelihoods ``log N(xi_obs | mu_i, Sigma_i)`` of every state, ``(K,)``
        (the marginal on the observed dimensions, see ``observe``)."""
        return self._log_norm - 0.5 * self.mahalanobis2(np.asarray(xi, float))

    def _predict_map(self, n: int) -> np.ndarray:
        """Exit responses ``G (K, n, K)``: ``G[l, tau, i]`` is the probability of state ``i``
        ``tau`` steps after a unit of mass leaves state ``l`` (``tau = 0``: the step it enters
        its successor with a fresh duration). The prediction is linear in ``alpha``: the mass
        of ``l`` with ``j + 1`` steps left exits at step ``j``, so step ``r`` gets
        ``sum_j G[l, r - j] alpha[l, j]``, a convolution (``predict_probabilities``)."""
        g = self._predict_maps.get(n)
        if g is not None:
            return g
        k = self.n_states
        g = np.empty((n, k, k))
        buf = self.transitions_[:, :, None] * self._pdur[None]  # (l, i, d)
        for tau in range(n):
            g[tau] = buf.sum(2)  # (l, i)
            exits = buf[:, :, 0]
            nxt = np.empty_like(buf)
            nxt[:, :, :-1] = buf[:, :, 1:]
            nxt[:, :, -1] = 0.0
            nxt += (exits @ self.transitions_)[:, :, None] * self._pdur[None]
            buf = nxt
        # by the state the mass leaves: predict() applies only the states holding mass, a few
        # of K; (K, n, K) is 57 kB for K = 12, n = 50 (a dense (n K, d_max K) map is 2.9 MB,
        # memory-bound between env steps)
        g = np.ascontiguousarray(g.transpose(1, 0, 2))
        self._predict_maps[n] = g
        return g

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
        chol = np.linalg.cholesky(self.covariances_)
        states: list[int] = []
        s = int(rng.choice(k, p=self.priors_))
        while len(states) < max_steps:
            d = max(1, int(round(rng.normal(self.duration_means_[s], self.duration_stds_[s]))))
            states.extend([s] * d)
            if s == self.final_state_:
                break
            s = int(rng.choice(k, p=self.transitions_[s]))
        st = np.asarray(states[:max_steps])
        z = rng.standard_normal((len(st), self.means_.shape[1]))
        x = self.means_[st] + np.einsum("tij,tj->ti", chol[st], z)
        return x, st

    # --- persistence (policies.hsmm.io) --------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Parameters and metadata as plain JSON-serialisable values (the saved format)."""
        return model_io.to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "model") -> HSMM:
        """Inverse of [`to_dict`][policies.hsmm.model.HSMM.to_dict]; errors name ``where`` and the
        missing / bad entry."""
        return model_io.from_dict(cls, data, where)

    def save(self, path: str | Path) -> Path:
        """Write the model to ``.npz`` (arrays + a JSON metadata string) or ``.json``, atomically,
        without pickle (``policies.hsmm.io.save``)."""
        return model_io.save(self, path)

    @classmethod
    def load(cls, path: str | Path) -> HSMM:
        """Read a model written by [`save`][policies.hsmm.model.HSMM.save] (``.npz`` or
        ``.json``)."""
        return model_io.load(cls, path)
