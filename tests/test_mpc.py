"""MPC core: LQR equivalence, agreement with an independent sparse QP, constraints,
terminal sets, disturbance hook, validation and configuration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.constraints import Box, Polyhedron, table_i_input_box, table_i_state_box
from quadmpc.control.lqr import dlqr
from quadmpc.control.mpc import (
    CoupledMPC,
    DecoupledMPC,
    LinearMPC,
    SubsystemMPC,
)
from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import build_controller
from quadmpc.linear import full_discrete, subsystems
from quadmpc.references import Hover
from quadmpc.vehicles.params import QuadrotorParams

PRM = QuadrotorParams()
DT = 0.05
SUBS = subsystems(PRM, DT)


def _boxes(name: str) -> tuple[Box, Box]:
    sub = SUBS[name]
    return (table_i_state_box().select(sub.state_indices),
            table_i_input_box().select([sub.input_index]))


def _free(n: int, m: int) -> tuple[Box, Box]:
    return (Box(np.full(n, -np.inf), np.full(n, np.inf)),
            Box(np.full(m, -np.inf), np.full(m, np.inf)))


# ---------------------------------------------------------------- closed forms
@pytest.mark.parametrize("name", ["x", "y", "z", "yaw"])
@pytest.mark.parametrize("N", [1, 2, 7, 20])
def test_unconstrained_mpc_with_dare_cost_is_lqr(name: str, N: int) -> None:
    sub = SUBS[name]
    A, B = sub.system.A, sub.system.B
    sb, ib = _free(A.shape[0], 1)
    mpc = SubsystemMPC(sub, N, 2.0, 0.5, sb, ib, terminal="cost")
    K, _ = dlqr(A, B, 2.0, 0.5)
    rng = np.random.default_rng(N)
    for _ in range(5):
        x0 = rng.normal(size=A.shape[0])
        xr = np.zeros(A.shape[0])
        xr[sub.output_index] = rng.normal()
        res = mpc.solve(x0, xr, [0.0])
        assert res.fallback == "none"
        np.testing.assert_allclose(res.command, K @ (x0 - xr), rtol=1e-8, atol=1e-10)


def test_unconstrained_coupled_is_full_lqr() -> None:
    sysd = full_discrete(PRM, DT)
    sb, ib = _free(12, 4)
    mpc = LinearMPC(sysd.A, sysd.B, 5, 1.0, 1.0, sb, ib)
    K, _ = dlqr(sysd.A, sysd.B, 1.0, 1.0)
    x0 = np.random.default_rng(3).normal(scale=0.1, size=12)
    np.testing.assert_allclose(mpc.solve(x0, np.zeros(12), np.zeros(4)).command, K @ x0,
                               rtol=1e-8, atol=1e-10)


# ---------------------------------------------------------------- independent QP
def _sparse_reference(mpc: LinearMPC, x0: np.ndarray, xr: np.ndarray, ur: np.ndarray,
                      d: np.ndarray | None = None, soft: bool = True) -> np.ndarray | None:
    """The same MPC written plainly (states as variables), solved by cvxpy + Clarabel."""
    cp = pytest.importorskip("cvxpy")
    n, m, N = mpc.n, mpc.m, mpc.N
    x = cp.Variable((N + 1, n))
    u = cp.Variable((N, m))
    s = cp.Variable(N, nonneg=True)
    dd = np.zeros(n) if d is None else d
    cons = [x[0] == x0]
    cost = 0
    lo, hi = mpc.state_box.lower, mpc.state_box.upper
    fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
    for k in range(N):
        cons.append(x[k + 1] == mpc.A @ x[k] + mpc.B @ u[k] + dd)
        cons += [u[k] <= mpc.input_box.upper, u[k] >= mpc.input_box.lower]
        cost += cp.quad_form(x[k] - xr[k], mpc.Q) + cp.quad_form(u[k] - ur[k], mpc.R)
        xs = x[k + 1]
        if soft:
            cons += [xs[fin_hi] <= hi[fin_hi] + s[k], xs[fin_lo] >= lo[fin_lo] - s[k]]
        else:
            cons += [xs[fin_hi] <= hi[fin_hi], xs[fin_lo] >= lo[fin_lo]]
    if mpc.terminal != "none":
        cost += cp.quad_form(x[N] - xr[N], 0.5 * (mpc.P + mpc.P.T))
    if mpc.terminal == "set":
        ts = mpc.terminal_set
        assert ts is not None
        cons.append(ts.F @ (x[N] - xr[N]) <= ts.f + (s[N - 1] if soft else 0))
    if soft:
        cost += mpc.soft_penalty * cp.sum(s) + 0.5 * mpc.soft_quadratic * cp.sum_squares(s)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
    if prob.status not in ("optimal",):
        return None
    return np.asarray(u.value[0])


def _random_case(rng: np.random.Generator, name: str, N: int) -> tuple[np.ndarray, ...]:
    sub = SUBS[name]
    sb, _ = _boxes(name)
    n = sub.system.n
    x0 = rng.uniform(0.8 * sb.lower, 0.8 * sb.upper)
    xr = np.zeros((N + 1, n))
    xr[:, sub.output_index] = rng.uniform(-4, 4) + 0.1 * np.arange(N + 1) * rng.normal()
    ur = rng.normal(scale=0.05, size=(N, 1))
    return x0, xr, ur


@pytest.mark.parametrize("name", ["x", "y", "z", "yaw"])
@pytest.mark.parametrize("terminal", ["none", "cost"])
def test_first_move_matches_independent_sparse_qp(name: str, terminal: str) -> None:
    rng = np.random.default_rng(hash((name, terminal)) % 2**32)
    sb, ib = _boxes(name)
    N = 8
    mpc = SubsystemMPC(SUBS[name], N, 1.0, 1.0, sb, ib, terminal=terminal)
    for _ in range(4):
        x0, xr, ur = _random_case(rng, name, N)
        res = mpc.solve(x0, xr, ur)
        ref = _sparse_reference(mpc, x0, xr, ur)
        assert ref is not None
        assert res.fallback == "none"
        np.testing.assert_allclose(res.command, ref, atol=1e-6)
        assert np.all(res.u_plan <= ib.upper + 1e-9) and np.all(res.u_plan >= ib.lower - 1e-9)
        if res.slack <= 1e-9:  # feasible: predicted states inside the box
            assert np.all(sb.contains(res.x_plan[1:], tol=1e-7))
        # the prediction is the model's
        np.testing.assert_allclose(res.x_plan, mpc.rollout(x0, res.u_plan), atol=1e-10)


@pytest.mark.parametrize("hard_first", [False, True])
def test_soft_equals_hard_when_hard_is_feasible(hard_first: bool) -> None:
    # hard_first=False: the soft QP alone, so this checks that the penalty is exact
    rng = np.random.default_rng(11)
    sb, ib = _boxes("x")
    mpc = SubsystemMPC(SUBS["x"], 10, 1.0, 1.0, sb, ib, hard_first=hard_first)
    assert mpc.hard_first == hard_first
    active = 0
    for _ in range(6):
        x0, xr, ur = _random_case(rng, "x", 10)
        x0[2] = 0.9  # fast towards the velocity bound: makes state constraints bind
        hard = _sparse_reference(mpc, x0, xr, ur, soft=False)
        if hard is None:
            continue
        res = mpc.solve(x0, xr, ur)
        assert res.slack <= 1e-7
        np.testing.assert_allclose(res.command, hard, atol=1e-6)
        active += int(np.any(np.isclose(np.abs(res.x_plan[1:]), sb.upper, atol=1e-6)))
    assert active >= 1  # the comparison did exercise active state constraints


@pytest.mark.parametrize("hard_first", [False, True])
def test_infeasible_state_bounds_use_slack_not_failure(hard_first: bool) -> None:
    sb, ib = _boxes("x")
    mpc = SubsystemMPC(SUBS["x"], 10, 1.0, 1.0, sb, ib, hard_first=hard_first)
    x0 = np.array([0.0, 0.0, 3.0, 0.0])  # 3 m/s: the 1 m/s bound cannot hold next step
    res = mpc.solve(x0, np.zeros(4), [0.0])
    assert res.fallback == "none"
    assert res.slack > 0.1
    assert np.all(np.abs(res.u_plan) <= ib.upper + 1e-9)
    ref = _sparse_reference(mpc, x0, np.zeros((11, 4)), np.zeros((10, 1)))
    assert ref is not None
    np.testing.assert_allclose(res.command, ref, atol=1e-6)


def test_hard_first_and_soft_only_agree() -> None:
    rng = np.random.default_rng(21)
    sb, ib = _boxes("y")
    a = SubsystemMPC(SUBS["y"], 12, 1.0, 1.0, sb, ib, hard_first=True)
    b = SubsystemMPC(SUBS["y"], 12, 1.0, 1.0, sb, ib, hard_first=False)
    for _ in range(20):
        x0, xr, ur = _random_case(rng, "y", 12)
        x0[2] = rng.uniform(-2.0, 2.0)  # sometimes beyond the 1 m/s bound: infeasible
        ra, rb = a.solve(x0, xr, ur), b.solve(x0, xr, ur)
        np.testing.assert_allclose(ra.u_plan, rb.u_plan, atol=1e-7)
        assert ra.slack == pytest.approx(rb.slack, abs=1e-7)
        assert ra.cost == pytest.approx(rb.cost, rel=1e-8, abs=1e-8)


def test_coupled_first_move_matches_sparse_qp() -> None:
    sysd = full_discrete(PRM, DT)
    mpc = LinearMPC(sysd.A, sysd.B, 4, 1.0, 1.0, table_i_state_box(), table_i_input_box())
    rng = np.random.default_rng(5)
    x0 = rng.uniform(0.5 * table_i_state_box().lower, 0.5 * table_i_state_box().upper)
    xr = np.zeros((5, 12))
    xr[:, 9:12] = rng.uniform(-3, 3, size=3)
    ur = np.zeros((4, 4))
    res = mpc.solve(x0, xr, ur)
    ref = _sparse_reference(mpc, x0, xr, ur)
    assert ref is not None
    np.testing.assert_allclose(res.command, ref, atol=1e-6)


def test_terminal_set_is_imposed() -> None:
    sub = SUBS["z"]
    sb, ib = _boxes("z")
    # a small box around the target as the (caller-supplied) terminal set
    Xf = Box(np.array([-0.05, -0.1]), np.array([0.05, 0.1])).to_polyhedron()
    mpc = SubsystemMPC(sub, 20, 1.0, 1.0, sb, ib, terminal="set", terminal_set=Xf)
    x0 = np.array([0.0, 0.0])
    xr = np.array([0.0, -1.0])
    res = mpc.solve(x0, xr, [0.0])
    assert res.slack <= 1e-9
    assert bool(Xf.contains(res.x_plan[-1] - xr, tol=1e-7))
    free = SubsystemMPC(sub, 20, 1.0, 1.0, sb, ib, terminal="cost").solve(x0, xr, [0.0])
    assert not bool(Xf.contains(free.x_plan[-1] - xr))  # the set really constrained the plan
    ref = _sparse_reference(mpc, x0, np.tile(xr, (21, 1)), np.zeros((20, 1)))
    assert ref is not None
    np.testing.assert_allclose(res.command, ref, atol=1e-6)


def test_disturbance_enters_prediction() -> None:
    sub = SUBS["z"]
    sb, ib = _boxes("z")
    mpc = SubsystemMPC(sub, 6, 1.0, 1.0, sb, ib)
    d = np.array([0.02, 0.0])
    x0 = np.array([0.1, -1.0])
    res = mpc.solve(x0, np.array([0.0, -1.0]), [0.0], disturbance=d)
    A, B = sub.system.A, sub.system.B
    for k in range(6):
        np.testing.assert_allclose(res.x_plan[k + 1],
                                   A @ res.x_plan[k] + B @ res.u_plan[k] + d, atol=1e-12)
    ref = _sparse_reference(mpc, x0, np.tile([0.0, -1.0], (7, 1)), np.zeros((6, 1)), d)
    assert ref is not None
    np.testing.assert_allclose(res.command, ref, atol=1e-6)


def test_decoupled_disturbance_hook_shifts_target() -> None:
    ctrl = DecoupledMPC(PRM, DT, horizon=10, mode="paper")
    x = np.zeros(12)
    x[11] = -1.0
    ref = Hover(position=(0.0, 0.0, -1.0))
    u0 = ctrl.step(0.0, x, ref)
    assert u0[0] == pytest.approx(PRM.hover_thrust, abs=1e-9)
    # a downward velocity disturbance per step needs extra thrust to hold altitude
    ctrl.set_disturbance({"z": [0.01, 0.0]})
    u1 = ctrl.step(0.05, x, ref)
    assert u1[0] > PRM.hover_thrust + 0.1
    with pytest.raises(ValueError, match="unknown subsystem"):
        ctrl.set_disturbance({"w": [0.0]})
    with pytest.raises(ValueError, match="must be 2 finite"):
        ctrl.set_disturbance({"z": [0.0]})
    ctrl.set_disturbance(None)
    assert ctrl.step(0.1, x, ref)[0] == pytest.approx(PRM.hover_thrust, abs=1e-9)


def test_qp_data_is_what_is_solved() -> None:
    import daqp

    sb, ib = _boxes("x")
    mpc = SubsystemMPC(SUBS["x"], 20, 1.0, 1.0, sb, ib)
    x0 = np.array([0.2, 0.1, 0.5, 1.0])
    xr = np.array([0.0, 0.0, 0.0, 2.0])
    H, f, A, up, lo = mpc.qp_data(x0, xr, [0.0])
    assert H.shape == (mpc.n_vars, mpc.n_vars) and A.shape == (mpc.n_rows, mpc.n_vars)
    z, _, flag, _ = daqp.solve(H, f, A, up, lo)
    assert flag == 1
    u0 = mpc.solve(x0, xr, [0.0]).command[0]
    np.testing.assert_allclose(z[0], u0, atol=1e-9)
    Hh, fh, Ah, uph, loh = mpc.qp_data(x0, xr, [0.0], soft=False)
    assert Hh.shape == (20, 20) and Ah.shape == (80, 20)
    zh, _, flag, _ = daqp.solve(Hh, fh, Ah, uph, loh)
    assert flag == 1
    np.testing.assert_allclose(zh[0], u0, atol=1e-9)


# ---------------------------------------------------------------- controllers
def test_controllers_follow_protocol_and_bounds() -> None:
    from quadmpc.control.base import Controller

    ref = Hover(position=(0.5, -0.5, -2.0))
    for ctrl in (DecoupledMPC(PRM, DT, horizon=8), CoupledMPC(PRM, DT, horizon=8)):
        assert isinstance(ctrl, Controller)
        ctrl.reset()
        x = np.zeros(12)
        x[0] = 0.5
        u = ctrl.step(0.0, x, ref)
        du = u - np.array([PRM.hover_thrust, 0, 0, 0])
        assert np.all(du <= table_i_input_box().upper + 1e-9)
        assert np.all(du >= table_i_input_box().lower - 1e-9)
        assert ctrl.info.status == "ok" and ctrl.info.fallback == "none"
        assert ctrl.info.step_time_s > 0


def test_decoupled_equals_coupled_at_yaw_zero() -> None:
    # the full hover model at yaw 0 is block-diagonal in the subsystem grouping
    ref = Hover(position=(1.0, -0.5, -2.0))
    x = np.zeros(12)
    x[0], x[4] = 0.2, -0.1
    for mode in ("paper", "preview"):
        a = DecoupledMPC(PRM, DT, horizon=10, mode=mode).step(0.0, x, ref)
        b = CoupledMPC(PRM, DT, horizon=10, mode=mode).step(0.0, x, ref)
        np.testing.assert_allclose(a, b, atol=1e-6)


@pytest.mark.parametrize("mode", ["paper", "preview"])
def test_batched_fast_path_equals_per_subsystem_solves(mode: str) -> None:
    from quadmpc.references import Circle

    rng = np.random.default_rng(8)
    fast = DecoupledMPC(PRM, DT, horizon=10, mode=mode)
    slow = DecoupledMPC(PRM, DT, horizon=10, mode=mode, batched=False)
    assert fast.stack is not None and slow.stack is None
    ref = Circle()
    used = set()
    for k in range(12):
        x = rng.uniform(0.3 * table_i_state_box().lower, 0.3 * table_i_state_box().upper)
        if k % 4 == 2:
            x[6] = 2.0  # beyond the velocity bound: the hard QP is infeasible
        ua, ub = fast.step(0.1 * k, x, ref), slow.step(0.1 * k, x, ref)
        np.testing.assert_allclose(ua, ub, atol=1e-7)
        assert fast.info.slack == pytest.approx(slow.info.slack, abs=1e-7)
        used.add(fast.info.stacked)
        ra, rb = fast.last_results["x"], slow.last_results["x"]
        np.testing.assert_allclose(ra.x_plan, rb.x_plan, atol=1e-7)
        assert ra.cost == pytest.approx(rb.cost, rel=1e-7, abs=1e-9)
    assert used == {True, False}  # both paths ran
    dist = {"z": np.array([0.01, 0.0]), "x": np.array([0.0, 0.0, 0.002, 0.0])}
    for ctrl in (fast, slow):
        ctrl.set_disturbance(dist)
        ctrl.reset()  # (also forgets that the last step needed a soft QP)
    for k in range(3):
        x = rng.uniform(0.3 * table_i_state_box().lower, 0.3 * table_i_state_box().upper)
        np.testing.assert_allclose(fast.step(0.1 * k, x, ref), slow.step(0.1 * k, x, ref),
                                   atol=1e-7)
        assert fast.info.stacked


def test_after_a_soft_step_the_subsystems_are_solved_directly_until_all_are_feasible(
        ) -> None:
    from quadmpc.references import Circle

    fast = DecoupledMPC(PRM, DT, horizon=10)
    slow = DecoupledMPC(PRM, DT, horizon=10, batched=False)
    calls = []
    solve = fast.stack.solve  # type: ignore[union-attr]

    def counted(*a, **k):  # type: ignore[no-untyped-def]
        calls.append(1)
        return solve(*a, **k)

    fast.stack.solve = counted  # type: ignore[union-attr,method-assign]
    ref = Circle()
    bad = np.zeros(12)
    bad[6] = 2.0  # beyond the velocity bound: the x subsystem needs its soft QP
    good = np.zeros(12)
    good[9] = 1.0  # on the circle's start: every subsystem feasible
    for x, stacked_tried, stacked_used in ((bad, True, False), (bad, False, False),
                                           (good, False, False), (good, True, True)):
        n = len(calls)
        np.testing.assert_allclose(fast.step(0.0, x, ref), slow.step(0.0, x, ref),
                                   atol=1e-7)
        assert (len(calls) > n) == stacked_tried
        assert fast.info.stacked == stacked_used


def test_unreachable_reference_is_flagged() -> None:
    ref = Hover(position=(9.0, 0.0, -1.0))  # outside the +-5 m Table I box
    for mode in ("paper", "preview"):
        ctrl = DecoupledMPC(PRM, DT, horizon=5, mode=mode)
        ctrl.step(0.0, np.zeros(12), ref)
        assert ctrl.info.target_unreachable
        assert ctrl.info.qps["x"].target_unreachable
        assert not ctrl.info.qps["z"].target_unreachable


def test_nan_state_or_reference_raises() -> None:
    ctrl = DecoupledMPC(PRM, DT, horizon=5)
    x = np.zeros(12)
    x[3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        ctrl.step(0.0, x, Hover())

    class BadRef:
        def sample(self, t: float | np.ndarray):
            s = Hover().sample(t)
            s.position[...] = np.inf
            return s

    for mode in ("paper", "preview"):
        for ctrl in (DecoupledMPC(PRM, DT, horizon=5, mode=mode),
                     CoupledMPC(PRM, DT, horizon=5, mode=mode)):
            with pytest.raises(ValueError, match=r"reference .* not finite"):
                ctrl.step(0.0, np.zeros(12), BadRef())
    with pytest.raises(ValueError, match="x0 has non-finite"):
        SubsystemMPC(SUBS["z"], 3, 1.0, 1.0, *_boxes("z")).solve([np.nan, 0.0], [0, 0], [0])


def test_yaw_error_is_wrapped() -> None:
    ctrl = DecoupledMPC(PRM, DT, horizon=5, mode="paper")
    x = np.zeros(12)
    x[2] = 2 * np.pi - 0.1  # the same heading as -0.1 rad
    u = ctrl.step(0.0, x, Hover())
    assert u[3] > 0  # turn the short way (positive yaw torque), not a full turn back


@pytest.mark.parametrize("mode", ["paper", "preview"])
def test_reference_yaw_is_wrapped(mode: str) -> None:
    """ψ_ref and ψ_ref + 2πk are the same heading: same command in both modes, both
    controllers; a yaw ramp crossing ±π over the horizon keeps continuous stage targets."""
    from quadmpc.references import FunctionReference

    x = np.zeros(12)
    x[2], x[9] = 0.1, 0.3
    for cls in (DecoupledMPC, CoupledMPC):
        ctrl = cls(PRM, DT, horizon=6, mode=mode)
        u = ctrl.step(0.0, x, Hover((0.0, 0.0, -1.0), -0.2))
        for k in (1, -2, 3):
            ctrl.reset()
            xk = x.copy()
            xk[2] += 2 * np.pi * k  # the measured yaw may carry turns too
            uk = ctrl.step(0.0, xk, Hover((0.0, 0.0, -1.0), -0.2 + 2 * np.pi * k))
            np.testing.assert_allclose(uk, u, atol=1e-9)
    # ramp 0.3 rad/s through +π, starting 2 turns up (yaw box opened so nothing is clipped)
    lo, hi = table_i_state_box().lower.copy(), table_i_state_box().upper.copy()
    lo[2], hi[2] = -np.inf, np.inf
    ctrl = DecoupledMPC(PRM, DT, horizon=6, mode=mode, state_box=Box(lo, hi))
    ref = FunctionReference(lambda t: (0.0, 0.0, -1.0),
                            yaw=lambda t: 4 * np.pi + np.pi - 0.05 + 0.3 * t)
    plan = ctrl.plan(0.0, x, ref)
    xm, xs = plan.x0, np.atleast_2d(plan.x_ref)
    assert -np.pi < xs[0, 2] <= np.pi
    assert xs[0, 2] == pytest.approx(np.pi - 0.05, abs=1e-9)
    if mode == "preview":
        np.testing.assert_allclose(np.diff(xs[:, 2]), 0.3 * DT, atol=1e-9)  # no 2π jump
    assert abs(xm[2] - xs[0, 2]) <= np.pi  # measured yaw moved next to it


# ---------------------------------------------------------------- validation
def test_construction_validation_messages() -> None:
    sub = SUBS["x"]
    sb, ib = _boxes("x")
    with pytest.raises(ValueError, match=r"horizon must be an integer in \[1, 200\], got 0"):
        SubsystemMPC(sub, 0, 1.0, 1.0, sb, ib)
    with pytest.raises(ValueError, match="horizon must be an integer"):
        SubsystemMPC(sub, 2.5, 1.0, 1.0, sb, ib)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="Q must be symmetric"):
        SubsystemMPC(sub, 5, np.triu(np.ones((4, 4))), 1.0, sb, ib)
    with pytest.raises(ValueError, match="Q must be positive semidefinite"):
        SubsystemMPC(sub, 5, -1.0, 1.0, sb, ib)
    with pytest.raises(ValueError, match="R must be positive definite"):
        SubsystemMPC(sub, 5, 1.0, 0.0, sb, ib)
    with pytest.raises(ValueError, match="Q has shape"):
        SubsystemMPC(sub, 5, np.eye(3), 1.0, sb, ib)
    with pytest.raises(ValueError, match="P must be positive definite"):
        SubsystemMPC(sub, 5, 1.0, 1.0, sb, ib, P=-np.eye(4))
    with pytest.raises(ValueError, match="P must be symmetric"):
        SubsystemMPC(sub, 5, 1.0, 1.0, sb, ib, P=np.triu(np.ones((4, 4))))
    with pytest.raises(ValueError, match="state_box has dimension 2"):
        SubsystemMPC(sub, 5, 1.0, 1.0, _boxes("z")[0], ib)
    with pytest.raises(ValueError, match="input_box does not contain the hover point"):
        SubsystemMPC(sub, 5, 1.0, 1.0, sb, Box([0.5], [1.0]))
    with pytest.raises(ValueError, match="state_box does not contain the hover point"):
        SubsystemMPC(sub, 5, 1.0, 1.0, Box([0.1, -1, -1, -1], [1, 1, 1, 1]), ib)
    with pytest.raises(ValueError, match="empty box"):
        Box([1.0], [-1.0])
    with pytest.raises(ValueError, match="terminal must be"):
        SubsystemMPC(sub, 5, 1.0, 1.0, sb, ib, terminal="bogus")  # type: ignore[arg-type]
    bad_set = Polyhedron(np.eye(4), -np.ones(4))
    with pytest.raises(ValueError, match="does not contain the origin"):
        SubsystemMPC(sub, 5, 1.0, 1.0, sb, ib, terminal="set", terminal_set=bad_set)
    with pytest.raises(ValueError, match="terminal_set has dimension 2"):
        SubsystemMPC(sub, 5, 1.0, 1.0, sb, ib, terminal="set",
                     terminal_set=Polyhedron(np.eye(2), np.ones(2)))
    with pytest.raises(ValueError, match="terminal_set given but terminal='cost'"):
        SubsystemMPC(sub, 5, 1.0, 1.0, sb, ib, terminal_set=Polyhedron(np.eye(4), np.ones(4)))
    with pytest.raises(ValueError, match="needs a terminal_set"):
        LinearMPC(sub.system.A, sub.system.B, 5, 1.0, 1.0, sb, ib, terminal="set")
    with pytest.raises(ValueError, match="continuous"):
        SubsystemMPC(subsystems(PRM)["x"], 5, 1.0, 1.0, sb, ib)
    with pytest.raises(ValueError, match="mode must be"):
        DecoupledMPC(PRM, DT, mode="fast")
    with pytest.raises(ValueError, match="constraints must be"):
        CoupledMPC(PRM, DT, constraints="loose")
    with pytest.raises(ValueError, match="dt must be"):
        DecoupledMPC(PRM, -1.0)
    with pytest.raises(ValueError, match="subsystem x: R must be positive definite"):
        DecoupledMPC(PRM, DT, R={"x": 0.0, "y": 1.0, "z": 1.0, "yaw": 1.0})


def test_solve_argument_shapes() -> None:
    mpc = SubsystemMPC(SUBS["z"], 4, 1.0, 1.0, *_boxes("z"))
    with pytest.raises(ValueError, match=r"x0 has shape \(3,\)"):
        mpc.solve(np.zeros(3), np.zeros(2), [0.0])
    with pytest.raises(ValueError, match=r"x_ref has shape"):
        mpc.solve(np.zeros(2), np.zeros((4, 2)), [0.0])
    with pytest.raises(ValueError, match=r"u_ref has shape"):
        mpc.solve(np.zeros(2), np.zeros(2), np.zeros((5, 1)))
    with pytest.raises(ValueError, match="disturbance must be 2"):
        mpc.solve(np.zeros(2), np.zeros(2), [0.0], disturbance=[np.nan, 0.0])


def test_rotor_constraints_switch() -> None:
    from quadmpc.constraints import rotor_input_box

    ctrl = DecoupledMPC(PRM, DT, horizon=5, constraints="rotor")
    np.testing.assert_allclose(ctrl.input_box.upper, rotor_input_box(PRM).upper)
    assert ctrl.mpcs["x"].input_box.upper[0] == pytest.approx(rotor_input_box(PRM).upper[2])


# ---------------------------------------------------------------- configuration
def test_settings_defaults_and_keys() -> None:
    c = build_controller("mpc", {}, PRM, DT)
    assert isinstance(c, DecoupledMPC)
    assert c.horizon == 20 and c.mode == "preview" and c.terminal == "cost"
    c2 = build_controller("mpc", {"coupled": True, "horizon": 4, "mode": "paper",
                                  "q_scale": 2.0, "r_scale": 0.5, "terminal": "none",
                                  "constraints": "rotor"}, PRM, DT)
    assert isinstance(c2, CoupledMPC)
    np.testing.assert_allclose(c2.mpc.Q, 2.0 * np.eye(12))
    np.testing.assert_allclose(c2.mpc.R, 0.5 * np.eye(4))
    # offset_free=True hands the MPC to control/mpc/offset_free.py (tested there)
    wrapped = build_controller("mpc", {"offset_free": True, "horizon": 5}, PRM, DT)
    assert callable(getattr(wrapped, "step", None))
    with pytest.raises(ConfigError,
                       match=r"controller\.mpc\.horizon must be an integer in \[1, 200\], got 0"):
        build_controller("mpc", {"horizon": 0}, PRM, DT)
    with pytest.raises(ConfigError, match=r"controller\.mpc\.mode must be one of"):
        build_controller("mpc", {"mode": "fast"}, PRM, DT)
    with pytest.raises(ConfigError, match="unknown key"):
        build_controller("mpc", {"horizn": 5}, PRM, DT)
    with pytest.raises(ConfigError, match=r"q_scale must be >= 1e-06, got 0.0"):
        build_controller("mpc", {"q_scale": 0.0}, PRM, DT)


def test_terminal_set_from_sets_module_is_invariant() -> None:
    pytest.importorskip("quadmpc.sets")
    sub = SUBS["z"]
    sb, ib = _boxes("z")
    mpc = SubsystemMPC(sub, 10, 1.0, 1.0, sb, ib, terminal="set")
    Xf = mpc.terminal_set
    assert Xf is not None and Xf.dim == 2
    # positively invariant under A + B K and inside the constraints (sampled check)
    AK = sub.system.A + sub.system.B @ mpc.K
    pts = np.random.default_rng(2).uniform(sb.lower, sb.upper, size=(400, 2))
    inside = pts[Xf.contains(pts)]
    assert inside.shape[0] > 0
    assert np.all(Xf.contains(inside @ AK.T, tol=1e-7))
    assert np.all(np.abs(inside @ mpc.K.T) <= ib.upper + 1e-9)
    res = mpc.solve(np.array([0.0, 0.0]), np.array([0.0, -1.0]), [0.0])
    assert res.fallback == "none" and res.slack <= 1e-9  # feasible: 1 m in 0.5 s at <= 1 m/s
    assert bool(Xf.contains(res.x_plan[-1] - np.array([0.0, -1.0]), tol=1e-7))


# ---------------------------------------------------------------- the lean step
@pytest.mark.parametrize("coupled", [False, True])
def test_skipping_the_qp_when_the_unconstrained_optimum_is_feasible_changes_nothing(
        coupled: bool) -> None:
    from quadmpc.references import Circle

    kw = {"unconstrained_first": False}
    cls = CoupledMPC if coupled else DecoupledMPC
    lean, full = cls(PRM, DT, horizon=10), cls(PRM, DT, horizon=10, **kw)
    rng = np.random.default_rng(11)
    statuses = set()
    for k in range(16):
        scale = 0.002 if k % 2 else 0.6  # near hover: unconstrained; large offsets: QP
        x = rng.uniform(scale * table_i_state_box().lower, scale * table_i_state_box().upper)
        ref = Hover() if k % 2 else Circle()
        ua, ub = lean.step(0.1 * k, x, ref), full.step(0.1 * k, x, ref)
        np.testing.assert_allclose(ua, ub, rtol=0, atol=1e-10)
        det = lean.info
        statuses |= {q.status for q in det.qps.values()}
        assert det.unconstrained == all(q.status == "unconstrained" for q in det.qps.values())
        assert all(q.status != "unconstrained" for q in full.info.qps.values())
    assert "unconstrained" in statuses and "solved" in statuses  # both paths ran


def test_unconstrained_optimum_is_the_closed_form() -> None:
    sub = SUBS["x"]
    sb, ib = _boxes("x")
    mpc = SubsystemMPC(sub, 8, 1.0, 1.0, sb, ib)
    x0 = np.array([0.01, 0.0, 0.0, 0.0])
    res = mpc.solve(x0, np.zeros(4), [0.0])
    assert res.status == "unconstrained" and res.iterations == 0
    H, f, _, _, _ = mpc.qp_data(x0, np.zeros(4), [0.0], soft=False)
    np.testing.assert_allclose(res.u_plan.ravel(), -np.linalg.solve(H, f), rtol=1e-12, atol=1e-15)
    assert res.cost == pytest.approx(mpc.cost(res.x_plan, res.u_plan, np.zeros(4), np.zeros(1),
                                              np.zeros(0)))


def test_step_info_times_and_typed_details() -> None:
    ref = Hover(position=(0.5, 0.0, -1.0))
    for ctrl in (DecoupledMPC(PRM, DT, horizon=8), CoupledMPC(PRM, DT, horizon=8)):
        u = ctrl.step(0.0, np.zeros(12), ref)
        info = ctrl.info
        assert not info.unconstrained  # 0.5 m off: the QP solver ran
        assert 0 < info.qp_time_s <= info.step_time_s
        assert set(info.qps) == set(ctrl.qp_names)
        assert all(0 < q.qp_time_s <= info.qp_time_s for q in info.qps.values())
        np.testing.assert_array_equal(info.command, u)
        assert info.extra == {}
        with pytest.raises(AttributeError, match=r"step_time_s .*qp_time_s"):
            _ = info.solve_time_s
        with pytest.raises(AttributeError, match=r"info\.qps"):
            _ = info.details


def test_an_unconstrained_step_has_no_qp_time() -> None:
    """Near hover every QP's unconstrained optimum is feasible: no solver call, so the
    record's QP time is NaN while the whole step still took time."""
    for ctrl in (DecoupledMPC(PRM, DT, horizon=8), CoupledMPC(PRM, DT, horizon=8)):
        ctrl.step(0.0, np.zeros(12), Hover())
        info = ctrl.info
        assert info.unconstrained and info.iterations == 0
        assert math.isnan(info.qp_time_s) and info.step_time_s > 0
        assert all(q.status == "unconstrained" and math.isnan(q.qp_time_s)
                   for q in info.qps.values())


# ---------------------------------------------------------------- the lean step's shortcuts
def _generic(ref):  # type: ignore[no-untyped-def]
    """The same reference through the generic path (``sample`` only, no ``sample_into``)."""
    from dataclasses import dataclass

    from quadmpc.references import horizon_sampler

    base = type(ref)

    @dataclass(frozen=True)
    class Generic(base):  # type: ignore[misc,valid-type]
        def sample(self, t):  # type: ignore[no-untyped-def]
            return base.sample(self, t)

    g = Generic(**{f: getattr(ref, f) for f in ref.__dataclass_fields__})
    assert horizon_sampler(g) is None and horizon_sampler(ref) is not None
    from quadmpc.references.linear_map import linear_horizon
    assert linear_horizon(g, np.arange(3.0)) is None  # overrides sample: no basis either
    return g


@pytest.mark.parametrize("mode", ["preview", "paper"])
@pytest.mark.parametrize("coupled", [False, True])
def test_in_place_sampling_gives_the_generic_plans_and_moves(mode, coupled):
    from quadmpc.references import Circle, Helix
    from quadmpc.references.linear_map import linear_horizon

    cls = CoupledMPC if coupled else DecoupledMPC
    rng = np.random.default_rng(5)
    for ref in (Circle(radius=1.5, omega=0.7, yaw=3.0, phase=0.3), Helix(),
                Hover((1.0, 2.0, -3.0), yaw=-3.1, initial=(0.0, 0.0, 0.0), step_time=0.4)):
        a, b = cls(mode=mode), cls(mode=mode)
        gen = _generic(ref)
        for k in range(12):
            x = np.zeros(12)
            x[9:12] = rng.normal(size=3)
            x[2] = rng.choice([-3.1, 0.0, 3.1, 1e-13]) + 0.01 * rng.normal()
            t = 0.1 * k
            pa, pb = a.plan(t, x, ref), b.plan(t, x, gen)
            # preview mode on a circle or a plain hover: the horizon as one product of a
            # fixed basis (quadmpc.references.linear_map), equal to the samples to rounding
            linear = mode == "preview" and linear_horizon(ref, a.planner.offsets) is not None
            for fa, fb in zip(pa, pb, strict=True):
                if isinstance(fa, np.ndarray):
                    if linear:
                        np.testing.assert_allclose(fa, fb, rtol=1e-12, atol=1e-12)
                    else:
                        assert np.array_equal(fa, fb)
                else:
                    assert fa == fb
            ua, ub = a.step(t, x, ref), b.step(t, x, gen)
            if linear:
                np.testing.assert_allclose(ua, ub, rtol=0.0, atol=1e-10)
            else:
                assert np.array_equal(ua.view(np.int64), ub.view(np.int64))


def test_fast_argument_check_keeps_the_full_checks_errors():
    from quadmpc.control.mpc.controller import step_args

    x = np.zeros(12)
    assert step_args(0.0, x) is x
    np.testing.assert_array_equal(step_args(0.0, [0.0] * 12), x)  # a list: converted
    big = np.full(12, 1e308)  # finite, but its sum overflows: the full check accepts it
    assert step_args(0.0, big) is big
    for bad_t, bad_x, err, msg in ((np.nan, x, ValueError, "time t must be finite"),
                                   (0.0, np.r_[x[:11], np.inf], ValueError, "non-finite"),
                                   (0.0, x[:5], ValueError, "shape"),
                                   (0.0, x.astype(complex), TypeError, "complex")):
        with pytest.raises(err, match=msg):
            step_args(bad_t, bad_x)
        with pytest.raises(err, match=msg):
            DecoupledMPC().step(bad_t, bad_x, Hover())


def test_a_linear_horizon_whose_yaw_needs_wrapping_takes_the_sampled_path():
    from quadmpc.references import Circle

    ref = Circle(yaw=4.0)  # outside (−π, π]: the sampled path wraps it
    a, b = DecoupledMPC(mode="preview"), DecoupledMPC(mode="preview")
    gen = _generic(ref)
    x = np.zeros(12)
    x[9:12] = (0.9, 0.1, -0.2)
    pa, pb = a.plan(0.3, x, ref), b.plan(0.3, x, gen)
    assert np.array_equal(pa.x_ref, pb.x_ref) and np.array_equal(pa.u_ref, pb.u_ref)
    assert -np.pi < pa.x_ref[0, 2] <= np.pi


def test_after_a_step_that_needed_slack_the_hard_qp_is_skipped_once_and_the_answer_kept():
    from quadmpc.references import Circle

    ctrl = DecoupledMPC(PRM, DT, horizon=10, batched=False)
    mpc = ctrl.mpcs["x"]
    assert mpc.hard_solver is not None
    calls = []
    solve = mpc.hard_solver.solve

    def counted(*a, **k):  # type: ignore[no-untyped-def]
        calls.append(1)
        return solve(*a, **k)

    mpc.hard_solver.solve = counted  # type: ignore[method-assign]
    bad = np.zeros(12)
    bad[6] = 2.0  # beyond the velocity bound: x needs slack
    ctrl.step(0.0, bad, Circle())
    assert len(calls) == 1 and mpc.soft_last and ctrl.info.slack > 0
    u = ctrl.step(0.05, bad, Circle())  # the hard QP is skipped: the soft one answers
    assert len(calls) == 1 and mpc.soft_last
    fresh = DecoupledMPC(PRM, DT, horizon=10, batched=False)
    fresh.step(0.0, bad, Circle())
    fresh.mpcs["x"].soft_last = False  # the same step with the hard QP tried first
    np.testing.assert_allclose(u, fresh.step(0.05, bad, Circle()), atol=1e-9)
    ctrl.reset()
    assert not mpc.soft_last


@pytest.mark.parametrize("mode", ["preview", "paper"])
def test_the_unconstrained_maps_a_step_reads_are_built_with_the_controller(mode):
    dec, cpl = DecoupledMPC(mode=mode), CoupledMPC(mode=mode)
    own = "packed" if mode == "preview" else "const"
    sub = "stage" if mode == "preview" else "const"
    assert dec.stack is not None
    assert set(dec.stack.mpc._uc._maps) == {own} and set(cpl.mpc._uc._maps) == {own}
    assert all(set(m._uc._maps) == {sub} for m in dec.mpcs.values())
    from quadmpc.references import Circle
    dec.step(0.0, np.zeros(12), Circle())  # the step finds them (and builds no other)
    assert set(dec.stack.mpc._uc._maps) == {own}


def test_a_linear_horizon_whose_features_are_not_finite_is_refused():
    from dataclasses import dataclass

    from quadmpc.references import Circle

    @dataclass(frozen=True)
    class Broken(Circle):  # its own sample, basis and (broken) features
        def sample(self, t):  # type: ignore[no-untyped-def]
            return Circle.sample(self, t)

        def linear_horizon(self, offsets):  # type: ignore[no-untyped-def]
            return Circle.linear_horizon(self, offsets)

        def horizon_features(self, t, out):  # type: ignore[no-untyped-def]
            Circle.horizon_features(self, t, out)
            out[0] = np.nan

    with pytest.raises(ValueError, match="not finite"):
        DecoupledMPC(mode="preview").step(0.0, np.zeros(12), Broken())
