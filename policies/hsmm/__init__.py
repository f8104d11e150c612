"""Hidden semi-Markov model over the end-effector state ``xi = [x, xdot]`` (paper Sec. III-C/D).

[`HSMM`][policies.hsmm.HSMM] (``policies.hsmm.model``, the estimator) learns K full-covariance
Gaussian states, state priors, transitions without self-transitions (except an absorbing final
state) and Gaussian state durations from demonstrations; [`HSMMFilter`][policies.hsmm.HSMMFilter]
(``policies.hsmm.filter``, made by [`HSMM.filter`][policies.hsmm.HSMM.filter]) runs the forward
variable online: [`HSMMFilter.update`][policies.hsmm.HSMMFilter.update] with the measured state,
[`HSMMFilter.predict`][policies.hsmm.HSMMFilter.predict] of the state sequence ``s_r = argmax_i
alpha_{i,r}`` over a horizon with observation likelihood 1, which the tracking MPC
(``policies.mpc``) turns into its cost.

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
velocity axis (see ``policies.hsmm.em.reg_scale`` for why not each axis's own variance).
EM then maximises the penalised log-likelihood ``log p(X) + sum_k log p(Sigma_k)``, reported in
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
the paper uses the full state, see [`HSMM`][policies.hsmm.HSMM] for the closed-loop reason).
Normalising every step and shifting log-likelihoods by their maximum avoids underflow; when the
measured state is far from every Gaussian (Mahalanobis distance above ``gate``), when even the best
likelihood underflows, or when the product with the prediction vanishes, the update keeps the
predicted forward variable, so the sequence then advances with the durations alone. Durations are
discretised Gaussians on ``1..d_max`` with ``d_max >= max_i(mu_i + d_max_sigmas * sigma_i)``.
[`HSMMFilter.predict`][policies.hsmm.HSMMFilter.predict] uses the same recursion without
observations, precomputed as linear maps per horizon (exact up to skipping states with no mass; a
few small matrix-vector products per call).

Modules: ``policies.hsmm.em`` (EM of the HMM, pure functions), ``policies.hsmm.model``
(the estimator), ``policies.hsmm.filter`` (the online forward variable),
``policies.hsmm.io`` (saved models).
"""

from policies.hsmm.filter import HSMMFilter
from policies.hsmm.io import MODEL_FORMAT
from policies.hsmm.model import HSMM, LOG_TINY

#: Version of the fitting algorithm: bumped when the same data and settings give another model
#: (model caches key on it).
FIT_VERSION: int = 3

__all__ = ["FIT_VERSION", "HSMM", "LOG_TINY", "MODEL_FORMAT", "HSMMFilter"]
