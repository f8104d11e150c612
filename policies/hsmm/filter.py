"""The online forward variable of a fitted [`HSMM`][policies.hsmm.HSMM] (paper Sec. III-D).

[`HSMMFilter`][policies.hsmm.filter.HSMMFilter] holds one reproduction's state (the duration buffer
``alpha`` and the pause while a shield stop runs); the model it is made from
([`HSMM.filter`][policies.hsmm.HSMM.filter]) stays read-only, so one model serves any number of
filters (one per env) without copies. The recursion is the one of the module docstring of
``policies.hsmm``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from policies.hsmm.filter_kernels import forward_update, predict_probabilities
from safeshield_env.errors import SafeShieldError

if TYPE_CHECKING:
    from policies.hsmm.model import HSMM

# predict(): states with less forward-variable mass than this, relative to the largest, are skipped.
_MASS_CUTOFF = 1e-14


class HSMMFilter:
    """Forward variable of one reproduction under a fitted HSMM.

    Parameters
    ----------
    model : HSMM
        A fitted model (``model.filter()`` makes one).

    Attributes
    ----------
    model : HSMM
        The model filtered with (not modified by the filter).
    paused : bool
        When True, [`update`][policies.hsmm.filter.HSMMFilter.update] leaves the forward variable
        unchanged (the shield is active, paper Sec. III-D: pausing keeps the motion from skipping
        the part missed while stopped).
    last_log_evidence : float
        ``log p(xi_k | xi_1..k-1)`` of the last [`update`][policies.hsmm.filter.HSMMFilter.update]
        (0 before the first, and while paused).
    """

    def __init__(self, model: HSMM) -> None:
        model._require_fitted()
        self.model = model
        self.paused = False
        self._alpha: np.ndarray | None = None
        self.last_log_evidence = 0.0

    def reset(self) -> None:
        """Start a new reproduction: the next [`update`][policies.hsmm.filter.HSMMFilter.update]
        starts from the priors; unpause."""
        self._alpha = None
        self.paused = False
        self.last_log_evidence = 0.0

    @property
    def state_probabilities(self) -> np.ndarray:
        """``P(s_k = i | xi_1..k)`` now, ``(K,)``; the priors before the first update."""
        if self._alpha is None:
            return self.model.priors_.copy()
        return self._alpha.sum(1)

    @property
    def alpha(self) -> np.ndarray | None:
        """The duration buffer ``(K, d_max)`` (a copy), or None before the first update."""
        return None if self._alpha is None else self._alpha.copy()

    def set_alpha(self, alpha: np.ndarray | None) -> None:
        """Restore a forward variable returned by [`alpha`][policies.hsmm.filter.HSMMFilter.alpha]
        (None: before the first update).

        Lets a caller carry per-episode state outside the filter (SB3's recurrent ``state``).
        The buffer is validated and renormalised.
        """
        if alpha is None:
            self._alpha = None
            return
        a = np.asarray(alpha, dtype=float)
        shape = (self.model.n_states, self.model.d_max_)
        if a.shape != shape or not np.all(np.isfinite(a)) or np.any(a < 0) or a.sum() <= 0:
            raise SafeShieldError(
                f"alpha: expected a non-negative finite array of shape {shape} "
                f"with positive sum, got shape {a.shape}"
            )
        self._alpha = a / a.sum()

    def update(self, xi: np.ndarray) -> np.ndarray:
        """Advance the forward variable one step with the measured state ``xi``.

        Does nothing while ``paused``. Returns the state probabilities ``(K,)``.
        """
        if self.paused:
            return self.state_probabilities
        m = self.model
        xi = np.asarray(xi, dtype=float)
        if xi.shape != (m.means_.shape[1],):
            raise SafeShieldError(f"xi: shape {xi.shape}, expected ({m.means_.shape[1]},)")
        post = np.empty_like(m._pdur)
        has = self._alpha is not None
        self.last_log_evidence = forward_update(
            self._alpha if has else post, has, m.priors_, m._pdur, m._trans_t,
            m._obs_chol_inv, m._obs_idx, m._obs_means, m._log_norm,
            math.inf if m.gate is None else m.gate * m.gate, m.min_loglik, xi, post,
        )  # fmt: skip
        self._alpha = post
        return post.sum(1)

    def predict_probabilities(self, n_steps: int) -> np.ndarray:
        """State probabilities of the next ``n_steps`` steps with observation likelihood 1.

        Returns ``(n_steps, K)``; row r is step k + 1 + r. The forward recursion without
        observations is linear, so it is applied as precomputed matrices, one per state; states
        holding less than 1e-14 of the largest state's mass are skipped (relative error below
        ``1e-14 K``).
        """
        m = self.model
        n = int(n_steps)
        if n < 1:
            raise SafeShieldError(f"n_steps must be >= 1, got {n_steps!r}")
        if self._alpha is None:
            # Before any measurement the next step is the prior one, alpha = priors x durations.
            alpha0 = m.priors_[:, None] * m._pdur
            if n == 1:
                return m.priors_[None, :].copy()
            rest = self._predict_from(alpha0, n - 1)
            return np.concatenate([m.priors_[None, :], rest])
        return self._predict_from(self._alpha, n)

    def _predict_from(self, alpha: np.ndarray, n: int) -> np.ndarray:
        k = self.model.n_states
        out = np.empty(n * k)
        predict_probabilities(alpha, self.model._predict_map(n), n, _MASS_CUTOFF, out)
        return out.reshape(n, k)

    def predict(self, n_steps: int) -> np.ndarray:
        """Predicted state sequence ``s_r = argmax_i alpha_{i,r}`` of the next ``n_steps`` steps.

        Returns an int array ``(n_steps,)``: entry r is the state of step k + 1 + r, the cost
        of the MPC's predicted state ``xi_{r+1}``.
        """
        return self.predict_probabilities(n_steps).argmax(axis=1)
