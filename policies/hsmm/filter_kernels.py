"""Compiled online HSMM forward variable (numba; plain Python without): the per-step update with
a measurement and the N_p-step prediction of [`policies.hsmm.HSMMFilter`][].

Both are a few hundred multiply-adds on small arrays (K states x d_max durations); in numpy each
is a dozen calls of a few microseconds of overhead, 0.13 ms per step each, a quarter of the
0.5 ms policy-step budget (benchmarks/policy_speed.py). The maths is the numpy one, documented
in [`HSMMFilter.update`][policies.hsmm.HSMMFilter.update] and
[`HSMMFilter.predict_probabilities`][policies.hsmm.HSMMFilter.predict_probabilities]; tests compare
them against the step-by-step recursion.
"""

from __future__ import annotations

import math

import numpy as np

from safeshield_env.jit import jit


@jit
def forward_update(  # noqa: C901 - one pass over the forward variable
    alpha, has_alpha, priors, pdur, trans, chol_inv, obs_idx, means_o, log_norm, gate2,
    min_loglik, xi, post,
):  # fmt: skip
    """One step of the forward variable with the measurement ``xi`` into ``post`` (K, d_max).

    ``alpha`` is the previous variable (``has_alpha`` False: before the first update, the prior
    ``priors x pdur`` is the prediction). The prediction is weighted by each state's Gaussian
    likelihood on the observed dimensions ``obs_idx`` (Cholesky inverses ``chol_inv``) and
    renormalised; a non-finite ``xi``, one farther than the gate (``gate2``: squared
    Mahalanobis distance) from every state or below ``min_loglik`` keeps the prediction.
    Returns the log evidence of ``xi`` (``-inf`` when unusable).
    """
    k, dm = pdur.shape
    if has_alpha:
        for i in range(k):
            for d in range(dm - 1):
                post[i, d] = alpha[i, d + 1]
            post[i, dm - 1] = 0.0
        for j in range(k):
            enter = 0.0
            for i in range(k):
                enter += alpha[i, 0] * trans[i, j]
            for d in range(dm):
                post[j, d] += enter * pdur[j, d]
    else:
        for i in range(k):
            for d in range(dm):
                post[i, d] = priors[i] * pdur[i, d]
    finite = True
    for i in range(xi.shape[0]):
        finite = finite and math.isfinite(xi[i])
    no = obs_idx.shape[0]
    ll = np.full(k, -np.inf)
    near = False
    if finite:
        for s in range(k):
            m2 = 0.0
            for r in range(no):
                z = 0.0
                for c in range(r + 1):  # lower triangular
                    z += chol_inv[s, r, c] * (xi[obs_idx[c]] - means_o[s, c])
                m2 += z * z
            ll[s] = log_norm[s] - 0.5 * m2
            near = near or m2 <= gate2
    top = ll.max()
    marg = np.empty(k)
    total = 0.0
    for i in range(k):
        marg[i] = post[i].sum()
        total += marg[i]
    s_ev = 0.0
    if math.isfinite(top):
        for i in range(k):
            ll[i] = math.exp(ll[i] - top)  # the weights w
            s_ev += marg[i] * ll[i]
    usable = math.isfinite(top) and s_ev > 0.0 and math.isfinite(s_ev)
    log_ev = math.log(s_ev) + top if usable else -np.inf
    if near and usable and top >= min_loglik:
        for i in range(k):
            w = ll[i] / s_ev
            for d in range(dm):
                post[i, d] *= w
    else:  # no usable measurement (far from every Gaussian): keep the prediction
        for i in range(k):
            for d in range(dm):
                post[i, d] /= total
    return log_ev


@jit
def predict_probabilities(alpha, resp, n, cutoff, out):
    """State probabilities ``out`` (n K,: row-major (n, K)) of the next ``n`` steps from
    ``alpha`` (K, d_max).

    Mass with more than ``r`` steps left stays in its state at step ``r``; the mass of state
    ``l`` with ``j + 1`` steps left exits at step ``j`` and then spreads as ``resp[l, r - j]``
    (K,) (``HSMM._predict_map``). States holding less than ``cutoff`` of the largest
    state's mass are skipped.
    """
    k, dm = alpha.shape
    m = min(n, dm)
    mass = np.empty(k)
    for i in range(k):
        mass[i] = alpha[i].sum()
    top = mass.max()
    suffix = np.zeros((k, dm + 1))  # suffix[i, d]: mass of state i with more than d steps left
    for i in range(k):
        for d in range(dm - 1, -1, -1):
            suffix[i, d] = suffix[i, d + 1] + alpha[i, d]
    for r in range(n):
        left = min(r + 1, dm)  # durations 1..left have ended by step r
        for i in range(k):
            out[r * k + i] = suffix[i, left]
    for l_ in range(k):
        if not mass[l_] > cutoff * top:
            continue
        for j in range(m):
            a = alpha[l_, j]
            if a == 0.0:
                continue
            for r in range(j, n):
                row = resp[l_, r - j]
                for i in range(k):
                    out[r * k + i] += row[i] * a
