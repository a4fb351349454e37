"""QP backend: the daqp wrapper against closed forms, status mapping, solver factories."""

from __future__ import annotations

from typing import Any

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


# --------------------------------------------------------------- a repeated setup restarts
def _qp(rng: np.random.Generator, n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    M = rng.normal(size=(n, n))
    return M @ M.T + 0.5 * np.eye(n), rng.normal(size=(k, n))


def _vectors(rng: np.random.Generator, n: int, k: int, width: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A linear term that pulls far outside a box of half-width ``width``: active sets."""
    up = np.concatenate([width * (0.5 + rng.random(n)), width * (0.5 + rng.random(k))])
    lo = -up
    lo[rng.random(n + k) < 0.2] = -np.inf
    return 10 * rng.normal(size=n), up, lo


def _fingerprint(res: QPResult) -> tuple[bytes, str, bool, int]:
    return res.z.tobytes(), res.status, res.solved, res.iterations


def _sequence(s: DAQPSolver, rng: np.random.Generator, n: int, k: int, steps: int
              ) -> list[tuple[bytes, str, bool, int]]:
    out = []
    for _ in range(steps):
        f, up, lo = _vectors(rng, n, k, rng.choice([0.05, 0.3, 3.0]))
        out.append(_fingerprint(s.solve(f, up, lo)))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_a_repeated_setup_solves_bit_for_bit_like_a_fresh_model(seed: int) -> None:
    """Set up, solve a sequence (active sets, an infeasible QP, an iteration limit), set up
    again with the same H and A (other arrays, equal contents): the kept model solves the
    next sequence with the same bits, statuses and iteration counts as a fresh one."""
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(2, 12)), int(rng.integers(0, 20))
    H, A = _qp(rng, n, k)
    used = DAQPSolver(iter_limit=int(rng.integers(3, 40)) if seed % 2 else 1000)
    used.setup(H, np.zeros(n), A, np.ones(n + k), -np.ones(n + k))
    _sequence(used, rng, n, k, 8)
    bad_up, bad_lo = np.ones(n + k), -np.ones(n + k)
    bad_lo[0] = 2.0  # a lower bound above its upper one: refused
    assert used.solve(np.ones(n), bad_up, bad_lo).status == "infeasible"
    if k:  # a row no point of the box reaches: the model ends on a failed solve
        bad_lo[0] = -1.0
        bad_up[n], bad_lo[n] = 2e3, 1e3
        assert not used.solve(np.ones(n), bad_up, bad_lo).solved
    model = used._model
    f0, up0, lo0 = _vectors(rng, n, k, 1.0)
    fresh = DAQPSolver(iter_limit=used.iter_limit)
    fresh.setup(H, f0, A, up0, lo0)
    used.setup(H.copy(), f0, A.copy(), up0, lo0)
    assert used._model is model  # restarted, not rebuilt
    state = rng.bit_generator.state
    got = _sequence(used, rng, n, k, 12)
    rng.bit_generator.state = state
    want = _sequence(fresh, rng, n, k, 12)
    assert got == want
    assert any(it > 1 for _, _, _, it in want)  # constraints became active


def test_setup_builds_a_new_model_where_a_restart_is_not_known_to_be_exact() -> None:
    rng = np.random.default_rng(7)
    H, A = _qp(rng, 4, 5)
    inf = np.full(9, np.inf)

    def kept(H2: np.ndarray, A2: np.ndarray, up: np.ndarray = inf) -> bool:
        s = DAQPSolver()
        s.setup(H, np.zeros(4), A, inf, -inf)
        s.solve(np.ones(4), inf, -inf)
        model = s._model
        s.setup(H2, np.zeros(4), A2, up, -up)
        res = s.solve(10 * np.ones(4), np.ones(9), -np.ones(9))
        fresh = DAQPSolver()
        fresh.setup(H2, np.zeros(4), A2, up, -up)
        assert _fingerprint(res) == _fingerprint(fresh.solve(10 * np.ones(4), np.ones(9),
                                                             -np.ones(9)))
        return s._model is model

    assert kept(H.copy(), A.copy())
    assert not kept(H + 1e-15 * np.eye(4), A)  # another H (one bit)
    assert not kept(H, A + np.eye(5, 4))  # another A
    zero_row = A.copy()
    zero_row[2] = 0.0  # a row daqp sets aside while setting up
    s = DAQPSolver()
    for _ in range(2):  # a zero row: a new model each time
        s.setup(H, np.zeros(4), zero_row, inf, -inf)
        assert s._restart is None
    s.solve(np.zeros(4), inf, -inf)
    model = s._model
    s.setup(H, np.zeros(4), zero_row, inf, -inf)
    assert s._model is not model and s._restart is None
    equal = np.ones(9)
    equal[5] = 0.0  # a bound pair lower = upper (an equality) at setup
    assert not kept(H, A, equal)
    bad = np.diag([1.0, 1.0, 1.0, 1e-14])  # condition number 1e14
    assert not kept(bad, A)


def test_a_setup_after_the_data_changed_in_place_builds_a_new_model() -> None:
    rng = np.random.default_rng(8)
    H, A = _qp(rng, 3, 4)
    inf = np.full(7, np.inf)
    s = DAQPSolver()
    s.setup(H, np.zeros(3), A, inf, -inf)
    model = s._model
    H *= 2.0  # the caller's arrays change after setup
    s.setup(H, np.zeros(3), A, inf, -inf)
    assert s._model is not model
    np.testing.assert_allclose(s.solve(np.ones(3), inf, -inf).z, -np.linalg.solve(H, np.ones(3)),
                               atol=1e-12)


def test_a_scaled_backend_restarts_its_daqp_model_bit_for_bit() -> None:
    rng = np.random.default_rng(9)
    n, k = 5, 7
    H, A = _qp(rng, n, k)
    cs, rs = 10.0 ** rng.uniform(-2, 2, n), 10.0 ** rng.uniform(-2, 2, k)
    used, fresh = ScaledQP(DAQPSolver(), cs, rs), ScaledQP(DAQPSolver(), cs, rs)
    used.setup(H, np.zeros(n), A, np.ones(n + k), -np.ones(n + k))
    for _ in range(5):
        used.solve(*_vectors(rng, n, k, 0.3))
    inner = used.inner
    assert isinstance(inner, DAQPSolver)
    model = inner._model
    f0, up0, lo0 = _vectors(rng, n, k, 1.0)
    used.setup(H.copy(), f0, A.copy(), up0, lo0)
    fresh.setup(H, f0, A, up0, lo0)
    assert inner._model is model
    for _ in range(8):
        v = _vectors(rng, n, k, 0.3)
        assert _fingerprint(used.solve(*v)) == _fingerprint(fresh.solve(*v))


@pytest.mark.parametrize("scaled", [False, True])
def test_restart_with_the_set_up_objects_equals_a_repeated_setup(scaled: bool) -> None:
    """``restart`` with the very H and A objects of the last setup solves the next sequence
    bit for bit like a repeated ``setup`` (which compares the matrices) and like a fresh
    model; any other objects, even equal ones, are refused (the caller then sets up)."""
    rng = np.random.default_rng(11)
    n, k = 6, 9
    H, A = _qp(rng, n, k)
    cs, rs = 10.0 ** rng.uniform(-1, 1, n), 10.0 ** rng.uniform(-1, 1, k)

    def make() -> Any:
        return ScaledQP(DAQPSolver(), cs, rs) if scaled else DAQPSolver()

    a, b, fresh = make(), make(), make()
    assert not a.restart(H, np.zeros(n), A, np.ones(n + k), -np.ones(n + k))  # never set up
    for s in (a, b):
        s.setup(H, np.zeros(n), A, np.ones(n + k), -np.ones(n + k))
        for _ in range(5):
            s.solve(*_vectors(rng, n, k, 0.3))
    f0, up0, lo0 = _vectors(rng, n, k, 1.0)
    assert not a.restart(H.copy(), f0, A, up0, lo0)  # equal, but not the same object
    assert not a.restart(H, f0, A.copy(), up0, lo0)
    assert a.restart(H, f0, A, up0, lo0)
    b.setup(H, f0, A, up0, lo0)
    fresh.setup(H, f0, A, up0, lo0)
    for _ in range(10):
        v = _vectors(rng, n, k, rng.choice([0.05, 0.3, 3.0]))
        want = _fingerprint(fresh.solve(*v))
        assert _fingerprint(a.solve(*v)) == want == _fingerprint(b.solve(*v))
    other_H, other_A = _qp(rng, n, k)  # another controller's QP set up on the same backend
    a.setup(other_H, np.zeros(n), other_A, up0, lo0)
    assert not a.restart(H, f0, A, up0, lo0)


def test_an_mpc_reset_restarts_its_backends_without_rebuilding_them() -> None:
    """``LinearMPC.reset`` restarts its daqp models (the same objects afterwards) and then
    solves like a freshly built controller, bit for bit."""
    from quadmpc.control.mpc import DecoupledMPC
    from quadmpc.references import Circle

    ref = Circle(1.0, 0.5, (0.0, 0.0), -1.0)
    used, fresh = DecoupledMPC(horizon=10), DecoupledMPC(horizon=10)
    x = np.zeros(12)
    x[9], x[0] = 0.8, 0.3
    for k in range(5):
        used.step(0.05 * k, x, ref)
    stack = used.stack
    assert stack is not None
    models = [getattr(s, "inner", s)._model for s in (stack.mpc.solver, stack.mpc.hard_solver)]
    used.reset()
    assert [getattr(s, "inner", s)._model for s in (stack.mpc.solver,
                                                     stack.mpc.hard_solver)] == models
    for k in range(8):
        np.testing.assert_array_equal(used.step(0.05 * k, x, ref), fresh.step(0.05 * k, x, ref))
        assert _record(used.info) == _record(fresh.info)


def test_vectors_daqp_refuses_are_reported_not_solved() -> None:
    """daqp refuses a lower bound above its upper one and would solve its previous data:
    the step is reported infeasible (NaN), and the next solve is the QP it is given."""
    s = DAQPSolver()
    H, A = np.eye(2), np.zeros((0, 2))
    s.setup(H, np.zeros(2), A, np.ones(2), -np.ones(2))
    res = s.solve(np.array([-5.0, -5.0]), np.ones(2), np.array([2.0, -1.0]))
    assert not res.solved and res.status == "infeasible" and np.isnan(res.z).all()
    res = s.solve(np.array([-5.0, 0.5]), np.ones(2), -np.ones(2))
    assert res.solved
    np.testing.assert_allclose(res.z, [1.0, -0.5], atol=1e-12)


def _record(info):  # type: ignore[no-untyped-def]
    """The fields of a step record that do not depend on the clock."""
    return (info.status, info.fallback, info.slack, info.iterations, info.stacked,
            info.unconstrained, info.clipped, info.clipped_steps,
            {n: (q.status, q.fallback, q.slack, q.iterations, q.target_unreachable)
             for n, q in info.qps.items()})
