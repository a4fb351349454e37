"""QP backend: the daqp wrapper against closed forms, status mapping, solver factories."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.control.qp import DAQPSolver, QPResult, QPSolver, ScaledQP, make_solver


def test_unconstrained_matches_closed_form() -> None:
    rng = np.random.default_rng(0)
    M = rng.normal(size=(5, 5))
    H = M @ M.T + 5 * np.eye(5)
    f = rng.normal(size=5)
    s = DAQPSolver()
    inf = np.full(5, np.inf)
    s.setup(H, f, np.zeros((0, 5)), inf, -inf)
    res = s.solve(f, inf, -inf)
    assert res.solved and res.status == "solved"
    np.testing.assert_allclose(res.z, -np.linalg.solve(H, f), atol=1e-10)


def test_bounds_and_rows_active() -> None:
    # min 1/2 |z|^2 - [2, 2] z  s.t. z <= 1.5 (bounds), z0 + z1 <= 2 -> z = (1, 1)
    H = np.eye(2)
    f = np.array([-2.0, -2.0])
    A = np.array([[1.0, 1.0]])
    up = np.array([1.5, 1.5, 2.0])
    lo = np.array([-np.inf, -np.inf, -np.inf])
    s = DAQPSolver()
    s.setup(H, f, A, up, lo)
    res = s.solve(f, up, lo)
    np.testing.assert_allclose(res.z, [1.0, 1.0], atol=1e-10)
    # re-solve with new vectors (warm start): tighter bound on z0
    up2 = np.array([0.5, 1.5, 2.0])
    res2 = s.solve(f, up2, lo)
    np.testing.assert_allclose(res2.z, [0.5, 1.5], atol=1e-10)


def test_infeasible_is_reported_not_solved() -> None:
    H = np.eye(1)
    f = np.zeros(1)
    A = np.array([[1.0]])
    up = np.array([np.inf, -1.0])  # z <= -1 and z >= 1
    lo = np.array([1.0, -np.inf])
    s = DAQPSolver()
    s.setup(H, f, A, up, lo)
    res = s.solve(f, up, lo)
    assert not res.solved
    assert res.status == "infeasible"


def test_cold_start_equals_warm_start() -> None:
    rng = np.random.default_rng(1)
    M = rng.normal(size=(4, 4))
    H = M @ M.T + np.eye(4)
    A = rng.normal(size=(6, 4))
    up = np.concatenate([np.ones(4), np.ones(6)])
    lo = -up
    warm, cold = DAQPSolver(), DAQPSolver(warm_start=False)
    for s in (warm, cold):
        s.setup(H, np.zeros(4), A, up, lo)
    for _ in range(5):
        f = 3 * rng.normal(size=4)
        np.testing.assert_allclose(warm.solve(f, up, lo).z, cold.solve(f, up, lo).z, atol=1e-9)


def test_make_solver_variants() -> None:
    assert isinstance(make_solver(None), DAQPSolver)
    assert isinstance(make_solver("daqp"), DAQPSolver)
    inst = DAQPSolver()
    assert make_solver(inst) is inst
    assert isinstance(make_solver(DAQPSolver), DAQPSolver)
    assert isinstance(inst, QPSolver)
    with pytest.raises(ValueError, match="solver must be"):
        make_solver("osqp")
    with pytest.raises(ValueError, match="factory must return"):
        make_solver(lambda: 3)
    with pytest.raises(ValueError, match="iter_limit"):
        DAQPSolver(iter_limit=0)
    with pytest.raises(RuntimeError, match="before setup"):
        DAQPSolver().solve(np.zeros(1), np.ones(1), -np.ones(1))
    r = QPResult(np.zeros(1), "solved", True)
    assert r.iterations == 0


def test_scaled_qp_solves_the_same_problem_in_other_units() -> None:
    """Badly scaled variables (1e-3 and 1e2) and rows (1e4): the scaled backend returns the
    optimum in the original units, which satisfies the KKT conditions of the original QP."""
    rng = np.random.default_rng(3)
    size = np.array([1e-3, 1.0, 1e2])
    M = rng.normal(size=(3, 3))
    H = (M @ M.T + np.eye(3)) / np.outer(size, size)
    A = 1e4 * rng.normal(size=(2, 3)) / size[None, :]
    up = np.concatenate([0.5 * size, 1e4 * np.ones(2)])
    lo = -up
    plain = DAQPSolver()
    scaled = ScaledQP(DAQPSolver(), size, np.array([1e-4, 1e-4]))
    for s in (plain, scaled):
        s.setup(H, np.zeros(3), A, up, lo)
    Hs, fs, As, ups, los = scaled.scaled(H, np.ones(3), A, up, lo)
    np.testing.assert_allclose(Hs, H * np.outer(size, size))
    np.testing.assert_allclose(fs, size)
    np.testing.assert_allclose(ups[:3], 0.5)
    np.testing.assert_allclose(los[3:], -1.0)
    np.testing.assert_allclose(As, 1e-4 * A * size[None, :])
    assert np.linalg.cond(Hs) < np.linalg.cond(H) / 1e6
    active = 0
    for _ in range(10):
        f = 3 * rng.normal(size=3) / size
        a, b = plain.solve(f, up, lo), scaled.solve(f, up, lo)
        assert a.solved and b.solved
        np.testing.assert_allclose(b.z / size, a.z / size, atol=1e-7)
        active += int(np.any(np.abs(np.abs(b.z) - 0.5 * size) < 1e-9 * size))
    assert active > 0  # some bounds were active
    with pytest.raises(ValueError, match="col_scale"):
        ScaledQP(DAQPSolver(), np.array([1.0, 0.0]), np.ones(1))
    with pytest.raises(ValueError, match="ScaledQP set up for 3 variables"):
        ScaledQP(DAQPSolver(), size, np.ones(2)).setup(np.eye(2), np.zeros(2),
                                                       np.zeros((2, 2)), up, lo)
