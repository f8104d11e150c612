"""EM of the HMM under the HSMM (module docstring of ``policies.hsmm``: why an HMM).

Pure functions over a parameter dict ``{"means", "covs", "priors", "trans"}``: k-means
initialisation, the scaled forward-backward E-step, the penalised M-step, Viterbi, and
``finalise``, which turns the kept restart into the HSMM's parameters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from safeshield_env.errors import DemoDataError

_LOG2PI = math.log(2.0 * math.pi)
# Relative shift-and-exp floor in the EM forward pass: keeps every scaled emission > 0, so the
# scaling factors never vanish (it changes only likelihood ratios below e^-700).
_EM_LOG_FLOOR = -700.0


def as_demos(demos: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Demonstrations as float arrays ``(T >= 2, D)`` of one D, finite; else DemoDataError."""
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


def kmeans(x: np.ndarray, k: int, rng: np.random.Generator, iters: int = 100) -> np.ndarray:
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


def gauss_logpdf(x: np.ndarray, means: np.ndarray, covs: np.ndarray) -> np.ndarray:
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


def duration_pmf(mu: np.ndarray, sigma: np.ndarray, d_max: int) -> np.ndarray:
    """Discretised Gaussian durations on ``1..d_max``, rows normalised: ``(K, d_max)``."""
    d = np.arange(1, d_max + 1, dtype=float)
    logp = -0.5 * ((d[None, :] - mu[:, None]) / sigma[:, None]) ** 2
    p = np.exp(logp - logp.max(axis=1, keepdims=True))
    return p / p.sum(axis=1, keepdims=True)


def reg_scale(var: np.ndarray) -> np.ndarray:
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


def rest_flags(
    xs: list[np.ndarray],
    s0: Sequence[bool] | None,
    s1: Sequence[bool] | None,
    rest_speed: float,
) -> tuple[list[bool], list[bool]]:
    n = len(xs)
    for name, flags in (("starts_at_rest", s0), ("ends_at_rest", s1)):
        if flags is not None and len(flags) != n:
            raise DemoDataError(f"{name}: {len(flags)} flags for {n} demonstrations")
    dim = xs[0].shape[1]
    if dim % 2 == 0:
        speeds = [np.linalg.norm(x[:, dim // 2 :], axis=1) for x in xs]
        vmax = max(float(s.max()) for s in speeds)
        thr = rest_speed * vmax
        auto0 = [bool(s[0] <= thr) for s in speeds]
        auto1 = [bool(s[-1] <= thr) for s in speeds]
    else:  # no velocity half to look at: take every segment as complete
        auto0 = auto1 = [True] * n
    return (
        list(map(bool, s0)) if s0 is not None else auto0,
        list(map(bool, s1)) if s1 is not None else auto1,
    )


def init_params(
    k: int,
    xs: list[np.ndarray],
    data: np.ndarray,
    labels: np.ndarray,
    psi: np.ndarray,
    nu: float,
) -> dict[str, np.ndarray]:
    dim = data.shape[1]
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


def log_prior(covs: np.ndarray, psi: np.ndarray, nu: float) -> float:
    if nu == 0:  # reg = 0: no prior
        return 0.0
    _, logdet = np.linalg.slogdet(covs)
    tr = np.trace(np.linalg.solve(covs, np.broadcast_to(psi, covs.shape)), axis1=1, axis2=2)
    return float(np.sum(-0.5 * nu * logdet - 0.5 * tr))


def estep(
    xs: list[np.ndarray], p: dict[str, np.ndarray]
) -> tuple[float, list[np.ndarray], np.ndarray]:
    """Scaled forward-backward over all demonstrations at once (padded)."""
    k = p["means"].shape[0]
    lengths = np.array([len(x) for x in xs])
    n, tmax = len(xs), int(lengths.max())
    logb = gauss_logpdf(np.concatenate(xs), p["means"], p["covs"])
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


def mstep(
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
    for j in range(len(means)):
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


def run_em(
    xs: list[np.ndarray],
    p: dict[str, np.ndarray],
    psi: np.ndarray,
    nu: float,
    max_iter: int,
    tol: float,
) -> tuple[dict[str, np.ndarray], float, list[float]]:
    hist: list[float] = []
    for _ in range(max_iter):
        ll, gammas, xi_sum = estep(xs, p)
        obj = ll + log_prior(p["covs"], psi, nu)
        converged = bool(hist) and obj - hist[-1] < tol * abs(obj)
        hist.append(obj)
        if converged:
            break
        p = mstep(xs, gammas, xi_sum, p, psi, nu)
    else:
        ll, gammas, _ = estep(xs, p)
        hist.append(ll + log_prior(p["covs"], psi, nu))
    p["gammas"] = gammas  # type: ignore[assignment]
    return p, ll, hist


def viterbi(x: np.ndarray, p: dict[str, np.ndarray]) -> np.ndarray:
    logb = gauss_logpdf(x, p["means"], p["covs"])
    with np.errstate(divide="ignore"):
        log_a = np.log(p["trans"])
        delta = np.log(p["priors"]) + logb[0]
    k = len(p["means"])
    psi = np.empty((len(x), k), dtype=int)
    for t in range(1, len(x)):
        scores = delta[:, None] + log_a
        psi[t] = scores.argmax(0)
        delta = scores[psi[t], np.arange(k)] + logb[t]
    path = np.empty(len(x), dtype=int)
    path[-1] = int(delta.argmax())
    for t in range(len(x) - 1, 0, -1):
        path[t - 1] = psi[t, path[t]]
    return path


def finalise(
    xs: list[np.ndarray],
    p: dict[str, Any],
    rest0: list[bool],
    rest1: list[bool],
    duration_reg: float,
) -> dict[str, Any]:
    """HSMM parameters from the kept EM restart: states in time order, the absorbing final
    state, Gaussian durations from the Viterbi run lengths, transitions with a zero diagonal."""
    k = len(p["means"])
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
        path = viterbi(x, p)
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
        sd[j] = math.sqrt(var + (duration_reg * mu[j]) ** 2 + 1.0)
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
    return {
        "means": p["means"],
        "covariances": p["covs"],
        "priors": p["priors"],
        "transitions": trans,
        "duration_means": mu,
        "duration_stds": sd,
        "final_state": final,
        "hmm_transitions": p["trans"],
    }


# --- scores ------------------------------------------------------------------------------
