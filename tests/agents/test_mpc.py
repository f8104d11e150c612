"""Tracking MPC: Riccati vs batch least squares, gains, via-points, closed-loop reproduction."""

from __future__ import annotations

import numpy as np
import pytest

from policies.hsmm import HSMM
from policies.models import get_model, load_policy_config, make_mpc
from policies.mpc import TrackingMPC, double_integrator
from safeshield_env.errors import ConfigError, SafeShieldError
from safeshield_env.task.letters import DT, LETTERS, generate_demos, reference


def _random_model(k: int = 4, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    means = np.concatenate([rng.normal(0.0, 0.1, (k, 3)), rng.normal(0.0, 0.3, (k, 3))], 1)
    covs = []
    for _ in range(k):
        m = rng.normal(size=(6, 6))
        covs.append(m @ m.T * 1e-3 + 1e-5 * np.eye(6))  # correlated, ill-conditioned
    return means, np.array(covs)


def _batch_solution(mpc: TrackingMPC, xi, seq, via) -> np.ndarray:
    """Brute force: the same cost as one least-squares problem over all inputs."""
    n = len(seq)
    a, b = mpc.A, mpc.B
    target, q = mpc.targets(seq, via)
    sx = np.zeros((6 * n, 6))
    su = np.zeros((6 * n, 3 * n))
    for r in range(1, n + 1):
        sx[6 * (r - 1) : 6 * r] = np.linalg.matrix_power(a, r)
        for c in range(r):
            su[6 * (r - 1) : 6 * r, 3 * c : 3 * c + 3] = np.linalg.matrix_power(a, r - 1 - c) @ b
    qb = np.zeros((6 * n, 6 * n))
    for r in range(n):
        qb[6 * r : 6 * r + 6, 6 * r : 6 * r + 6] = q[r]
    h = su.T @ qb @ su + np.kron(np.eye(n), mpc.R)
    g = su.T @ qb @ (target.ravel() - sx @ xi)
    return np.linalg.solve(h, g).reshape(n, 3)


def test_double_integrator_is_constant_acceleration_kinematics():
    a, b = double_integrator(0.1)
    x = np.array([1.0, 2.0, 3.0, 0.5, -0.5, 1.0])
    u = np.array([2.0, 0.0, -1.0])
    nxt = a @ x + b @ u
    assert np.allclose(nxt[:3], x[:3] + 0.1 * x[3:] + 0.5 * 0.01 * u)
    assert np.allclose(nxt[3:], x[3:] + 0.1 * u)


@pytest.mark.parametrize("r", [1e-8, 1e-2, "matrix"])
@pytest.mark.parametrize("with_via", [False, True])
def test_riccati_equals_batch_least_squares(r, with_via):
    means, covs = _random_model()
    r_val = (
        np.array([[2e-3, 5e-4, 0.0], [5e-4, 1e-3, 0.0], [0.0, 0.0, 3e-3]]) if r == "matrix" else r
    )
    mpc = TrackingMPC(means, covs, dt=DT, R=r_val, c_x=50.0, c_xdot=2.0)
    xi = np.random.default_rng(2).normal(0.0, 0.1, 6)
    seq = np.array([0, 0, 1, 1, 1, 2, 3, 3])
    via = {3: (np.array([0.1, 0.2, 0.3]), None), 6: (np.zeros(3), np.ones(3))} if with_via else None
    u0, traj, inputs = mpc.solve(xi, seq, via)
    ref = _batch_solution(mpc, xi, seq, via)
    assert traj.shape == (9, 6) and inputs.shape == (8, 3)
    assert np.allclose(inputs, ref, rtol=1e-7, atol=1e-9 * np.abs(ref).max())
    assert np.array_equal(u0, inputs[0]) and np.array_equal(traj[0], xi)
    assert np.allclose(traj, mpc.rollout(xi, inputs), atol=1e-12)
    best = mpc.cost(xi, inputs, seq, via)
    assert best == pytest.approx(mpc.cost(xi, ref, seq, via), rel=1e-9)
    rng = np.random.default_rng(3)
    for _ in range(5):  # optimal: every perturbation costs more
        assert mpc.cost(xi, inputs + 1e-3 * rng.normal(size=inputs.shape), seq, via) > best


def test_gains_are_the_feedback_law_of_the_solution():
    means, covs = _random_model()
    mpc = TrackingMPC(means, covs)
    seq = np.repeat([0, 1, 2, 3], 12)
    xi = np.random.default_rng(4).normal(0.0, 0.1, 6)
    _, traj, inputs = mpc.solve(xi, seq)
    g = mpc.gains()
    assert g.K.shape == (48, 3, 6) and g.f.shape == (48, 3) and g.targets.shape == (49, 6)
    paper = np.einsum("nij,nj->ni", g.K, g.targets[:-1] - traj[:-1]) + g.f
    assert np.allclose(paper, inputs, rtol=1e-9, atol=1e-9)
    # K and f do not depend on the start: from another start the same law gives the optimum.
    xi2 = xi + np.array([0.02, -0.01, 0.0, 0.1, 0.0, -0.05])
    _, traj2, inputs2 = mpc.solve(xi2, seq)
    law = np.einsum("nij,nj->ni", g.K, g.targets[:-1] - traj2[:-1]) + g.f
    assert np.allclose(law, inputs2, rtol=1e-9, atol=1e-9)


def test_precisions_are_computed_once_and_symmetric():
    means, covs = _random_model()
    mpc = TrackingMPC(means, covs)
    assert np.array_equal(mpc.precisions, np.swapaxes(mpc.precisions, 1, 2))
    assert np.allclose(mpc.precisions @ covs, np.eye(6), atol=1e-6)


@pytest.fixture(scope="module")
def letter_c_model() -> HSMM:
    return HSMM(6, n_restarts=2, reg=3e-3, seed=0).fit(generate_demos("C", seed=0))


def test_via_points_pull_the_trajectory(letter_c_model):
    model = letter_c_model
    demo = generate_demos("C", seed=0).full[0]
    f = model.filter()
    for x in demo[:30]:
        f.update(x)
    seq = f.predict(50)
    xi = demo[29]
    _, free, _ = TrackingMPC.from_hsmm(model).solve(xi, seq)
    target = free[10, :3] + np.array([0.0, 0.03, 0.0])  # 3 cm sideways at step 10
    dist = {}
    for c_x in (0.0, 2e-3, 1e2, 1e4, 1e6, 1e8):
        mpc = TrackingMPC.from_hsmm(model, c_x=c_x)
        _, traj, _ = mpc.solve(xi, seq, {10: (target, None)})
        dist[c_x] = np.linalg.norm(traj[10, :3] - target)
    # Measured (mm): 27.9 for c_x in 0 .. 1e3, 27.3 at 1e4, 9.0 at 1e6, 0.14 at 1e8. One step
    # with c_x I among steps weighted by Sigma^-1 (~1e4 per m^2 here) hardly moves unless c_x is
    # far larger than the precision: the paper's 2e-3 acts like 0 in SI units.
    assert dist[0.0] > 0.02
    assert dist[0.0] >= dist[2e-3] >= dist[1e2] >= dist[1e4] > dist[1e6] > dist[1e8]
    assert dist[1e6] < 0.5 * dist[0.0] and dist[1e8] < 1e-3
    # A velocity via-point pulls the velocity.
    vel = free[20, 3:] + np.array([0.0, 0.0, 0.1])
    mpc = TrackingMPC.from_hsmm(model, c_x=0.0, c_xdot=1e5)
    _, traj, _ = mpc.solve(xi, seq, {20: (free[20, :3], vel)})
    assert np.linalg.norm(traj[20, 3:] - vel) < 0.5 * np.linalg.norm(free[20, 3:] - vel)


def test_solve_rejects_bad_input(letter_c_model):
    mpc = TrackingMPC.from_hsmm(letter_c_model)
    seq = np.zeros(10, dtype=int)
    with pytest.raises(SafeShieldError, match="xi"):
        mpc.solve(np.zeros(5), seq)
    with pytest.raises(SafeShieldError, match="xi"):
        mpc.solve(np.full(6, np.nan), seq)
    with pytest.raises(SafeShieldError, match="seq"):
        mpc.solve(np.zeros(6), np.full(10, 6))
    with pytest.raises(SafeShieldError, match="seq"):
        mpc.solve(np.zeros(6), np.zeros(10))  # floats are not state indices
    with pytest.raises(SafeShieldError, match="step 0"):
        mpc.solve(np.zeros(6), seq, {0: (np.zeros(3), None)})
    with pytest.raises(SafeShieldError, match="step 11"):
        mpc.solve(np.zeros(6), seq, {11: (np.zeros(3), None)})
    with pytest.raises(SafeShieldError, match=r"via_points\[3\]: position"):
        mpc.solve(np.zeros(6), seq, {3: (np.zeros(2), None)})
    with pytest.raises(SafeShieldError, match=r"via_points\[3\]: expected"):
        mpc.solve(np.zeros(6), seq, {3: np.zeros(3)})
    with pytest.raises(SafeShieldError, match="solve"):
        TrackingMPC.from_hsmm(letter_c_model).gains()
    means, covs = _random_model()
    with pytest.raises(ConfigError, match="R"):
        TrackingMPC(means, covs, R=-1.0)
    with pytest.raises(ConfigError, match="R"):
        TrackingMPC(means, covs, R=np.eye(2))
    with pytest.raises(ConfigError, match="c_x"):
        TrackingMPC(means, covs, c_x=-1.0)
    with pytest.raises(ConfigError, match="covariances"):
        TrackingMPC(means, covs[:2])
    with pytest.raises(SafeShieldError, match="positive definite"):
        TrackingMPC(means, -covs)


# --- closed loop without a human -------------------------------------------------------------


def closed_loop(
    model: HSMM, mpc: TrackingMPC, xi0: np.ndarray, horizon: int, max_steps: int
) -> np.ndarray:
    """HSMM + MPC on the double integrator until the final state is reached at rest."""
    f = model.filter()
    xi = xi0.copy()
    xs = [xi]
    for _ in range(max_steps):
        f.update(xi)
        u0, _, _ = mpc.solve(xi, f.predict(horizon))
        xi = mpc.A @ xi + mpc.B @ u0
        xs.append(xi)
        if f.state_probabilities[model.final_state_] > 0.9 and np.linalg.norm(xi[3:]) < 5e-3:
            break
    return np.array(xs)


def path_errors(xs: np.ndarray, ref: np.ndarray) -> tuple[float, float, float]:
    """Shape deviation after alignment by nearest point (m).

    ``mean``, ``max``: distance of each reproduced position to the nearest reference position
    (how far the drawing strays); ``coverage``: the largest distance of a reference position
    to the reproduction (whether all of the letter was drawn).
    """
    d = np.linalg.norm(xs[:, None, :3] - ref[None, :, :3], axis=2)
    near = d.min(axis=1)
    return float(near.mean()), float(near.max()), float(d.min(axis=0).max())


# Measured with the shipped configs (mean / max / coverage, mm): S 4.6 / 13.4 / 13.4,
# M 4.6 / 9.1 / 9.1, C 2.1 / 4.8 / 4.8; durations 1.01 / 1.05 / 1.02 of the reference (which
# includes the holds at rest). Bounds about 1.5x of that.
BOUNDS = {"S": (0.007, 0.02, 0.02), "M": (0.007, 0.014, 0.014), "C": (0.0035, 0.0075, 0.0075)}


@pytest.mark.slow  # seconds: left out of `make test-fast`
@pytest.mark.parametrize("letter", LETTERS)
def test_closed_loop_reproduces_the_letter(tmp_path_factory, letter):
    cfg = load_policy_config(letter)
    demos = generate_demos(letter)
    model = get_model(demos, cfg, cache_dir=tmp_path_factory.mktemp("models"))
    mpc = make_mpc(model, cfg)
    ref, _ = reference(demos)
    xs = closed_loop(model, mpc, ref[0], cfg.horizon, max_steps=2 * len(ref))
    assert len(xs) < 2 * len(ref), "did not finish: final state at rest not reached"
    assert len(xs) > 0.8 * len(ref)  # it does not cut the letter short either
    mean, worst, coverage = path_errors(xs, ref)
    b_mean, b_max, b_cov = BOUNDS[letter]
    assert mean < b_mean and worst < b_max and coverage < b_cov, (mean, worst, coverage)
    assert np.linalg.norm(xs[-1, :3] - ref[-1, :3]) < b_max


# --- the compiled kernel against the LAPACK reference ----------------------------------------


def _random_problem(rng: np.random.Generator, k: int, n: int, n_via: int, with_vel: bool):
    seq = np.sort(rng.integers(0, k, n))
    xi = np.concatenate([rng.normal(0.0, 0.1, 3), rng.normal(0.0, 0.3, 3)])
    steps = rng.choice(np.arange(1, n + 1), n_via, replace=False)
    via = {}
    for h in steps:
        vel = rng.normal(0.0, 0.3, 3) if with_vel and rng.random() < 0.5 else None
        via[int(h)] = (rng.normal(0.0, 0.1, 3), vel)
    return xi, seq, via


def _rel(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.abs(x - ref).max() / np.abs(ref).max())


@pytest.mark.parametrize("r", [1e-8, 1e-2])
@pytest.mark.parametrize("n_via", [0, 3, 12])
def test_kernel_equals_lapack_reference(r, n_via):
    from tests.agents.mpc_reference import LapackTrackingMPC

    means, covs = _random_model(k=8, seed=5)
    kw = {"R": r, "c_x": 1e4, "c_xdot": 3.0}
    fast, ref = TrackingMPC(means, covs, **kw), LapackTrackingMPC(means, covs, **kw)
    rng = np.random.default_rng(int(1e4 * r) + n_via)
    worst = 0.0
    for _ in range(20):
        xi, seq, via = _random_problem(rng, 8, 50, n_via, with_vel=True)
        u0, traj, inputs = fast.solve(xi, seq, via)
        u0_r, traj_r, inputs_r = ref.solve(xi, seq, via)
        g, g_r = fast.gains(), ref.gains()
        assert np.array_equal(traj[0], xi) and np.array_equal(u0, inputs[0])
        np.testing.assert_array_equal(g.targets, g_r.targets)
        errs = [_rel(traj, traj_r), _rel(inputs, inputs_r), _rel(g.K, g_r.K), _rel(g.f, g_r.f)]
        worst = max(worst, *errs, _rel(g.k, g_r.k))
    # Measured: 1e-14 without via-points; with R = 1e-8 and via-points up to 2e-12 here (3e-11
    # on other random models: R = 1e-8 makes the problem ill-conditioned); two solvers with
    # different rounding cannot agree much better.
    assert worst < 1e-9


def test_kernel_python_fallback_gives_the_compiled_result():
    import policies.mpc_kernels as mpc_mod

    kernel = mpc_mod.riccati_kernel
    if not hasattr(kernel, "py_func"):
        pytest.skip("numba not installed: the kernel is plain Python already")
    means, covs = _random_model()
    mpc = TrackingMPC(means, covs, c_x=50.0, c_xdot=2.0)
    xi, seq, via = _random_problem(np.random.default_rng(7), 4, 12, 3, with_vel=True)
    args = mpc._arrays(xi, seq, *mpc._via_arrays(via))
    outs = []
    for f in (kernel, kernel.py_func):
        work, traj, inputs = np.empty((12, 28)), np.empty((13, 6)), np.empty((12, 3))
        assert f(args[0], args[1], mpc._model, mpc._prm, *args[2:], work, traj, inputs)[0] == 0
        outs.append((traj, inputs))
    np.testing.assert_allclose(outs[1][0], outs[0][0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(outs[1][1], outs[0][1], rtol=1e-12, atol=1e-12)


def test_solve_arrays_is_solve_with_a_mapping():
    means, covs = _random_model()
    mpc = TrackingMPC(means, covs, c_x=50.0, c_xdot=2.0)
    xi = np.random.default_rng(8).normal(0.0, 0.1, 6)
    seq = np.array([0, 0, 1, 1, 2, 2, 3, 3], dtype=np.int32)  # any integer dtype
    via = {2: (np.array([0.1, 0.0, 0.0]), None), 5: (np.zeros(3), np.array([0.0, 0.1, 0.0]))}
    _, traj, _ = mpc.solve(xi, seq, via)
    vel = np.array([[np.nan] * 3, [0.0, 0.1, 0.0]])
    pos = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    _, traj2, _ = mpc.solve_arrays(xi, seq, np.array([2, 5]), pos, vel)
    np.testing.assert_array_equal(traj, traj2)
    _, free, _ = mpc.solve(xi, seq)
    _, free2, _ = mpc.solve_arrays(xi, seq, np.array([], dtype=int), np.zeros((0, 3)))
    np.testing.assert_array_equal(free, free2)
    assert not np.allclose(free, traj)


def test_via_weight_can_change_between_solves():
    means, covs = _random_model()
    mpc = TrackingMPC(means, covs, c_x=0.0)
    xi = np.zeros(6)
    seq = np.repeat([0, 1, 2, 3], 5)
    via = {10: (np.array([0.3, 0.3, 0.3]), None)}
    _, loose, _ = mpc.solve(xi, seq, via)
    mpc.c_x = 1e8
    _, tight, _ = mpc.solve(xi, seq, via)
    assert mpc.c_x == 1e8
    assert np.linalg.norm(tight[10, :3] - 0.3) < 0.1 * np.linalg.norm(loose[10, :3] - 0.3)
    np.testing.assert_allclose(tight, _batch_rollout(mpc, xi, seq, via), atol=1e-9)
    with pytest.raises(ConfigError, match="c_x"):
        mpc.c_x = -1.0
    with pytest.raises(ConfigError, match="c_xdot"):
        mpc.c_xdot = float("nan")


def _batch_rollout(mpc: TrackingMPC, xi, seq, via) -> np.ndarray:
    return mpc.rollout(xi, _batch_solution(mpc, xi, seq, via))


def test_solve_arrays_rejects_bad_via_points():
    means, covs = _random_model()
    mpc = TrackingMPC(means, covs)
    xi, seq = np.zeros(6), np.zeros(10, dtype=int)
    pos = np.zeros((2, 3))
    with pytest.raises(SafeShieldError, match="step 11"):
        mpc.solve_arrays(xi, seq, np.array([3, 11]), pos)
    with pytest.raises(SafeShieldError, match="step 3 given twice"):
        mpc.solve_arrays(xi, seq, np.array([3, 3]), pos)
    with pytest.raises(SafeShieldError, match=r"via_points\[4\]: position"):
        mpc.solve_arrays(xi, seq, np.array([3, 4]), np.array([[0.0] * 3, [np.inf, 0, 0]]))
    with pytest.raises(SafeShieldError, match=r"via_points\[3\]: velocity"):
        mpc.solve_arrays(xi, seq, np.array([3, 4]), pos, np.array([[np.nan, 0, 0], [0.0] * 3]))
    with pytest.raises(SafeShieldError, match="via_positions"):
        mpc.solve_arrays(xi, seq, np.array([3, 4]), np.zeros((3, 3)))
    with pytest.raises(SafeShieldError, match="via_steps"):
        mpc.solve_arrays(xi, seq, np.array([3.0, 4.0]), pos)
    with pytest.raises(SafeShieldError, match="seq"):
        mpc.solve_arrays(xi, np.array([0, 1, -1]))


def test_failed_solve_raises_and_forgets_the_last_gains():
    means, covs = _random_model()
    mpc = TrackingMPC(means, covs)
    mpc.solve(np.zeros(6), np.zeros(5, dtype=int))
    mpc.gains()
    mpc._prm[3:] = -1e12  # R / h^2 made negative definite: B^T P B + R is not PD
    with pytest.raises(SafeShieldError, match="not positive definite at step 4"):
        mpc.solve(np.zeros(6), np.zeros(5, dtype=int))
    with pytest.raises(SafeShieldError, match="solve"):
        mpc.gains()
