"""QP backend: the daqp wrapper against closed forms, status mapping, solver factories."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.control.qp import DAQPSolver, QPResult, QPSolver, make_solver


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
