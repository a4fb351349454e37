"""The pieces of a step that calls the QP solver: the linear term taken from the
unconstrained optimum, the answer's check, and the box rescale of the heading frame."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.constraints import table_i_input_box, table_i_state_box
from quadmpc.control.base import StepInfo
from quadmpc.control.mpc import DecoupledMPC, LinearMPC
from quadmpc.control.mpc.backend_call import SolutionCheck
from quadmpc.control.mpc.bounds import QPBounds
from quadmpc.linear import full_discrete
from quadmpc.references import Circle
from quadmpc.vehicles.params import QuadrotorParams

PRM = QuadrotorParams()
DT = 0.05


def _plain_check(z, A, up, lo, tol):
    """The check written out: ``y = [z; A z]`` within the bounds to ``tol (1 + max|y|)``."""
    if z.shape != (A.shape[1],) or not np.isfinite(z).all():
        return False
    y = np.concatenate([z, A @ z])
    return float(np.maximum(y - up, lo - y).max()) <= tol * (1.0 + float(np.abs(y).max()))


def test_solution_check_is_the_written_out_check() -> None:
    rng = np.random.default_rng(5)
    A = rng.standard_normal((7, 4))
    check = SolutionCheck(A)
    seen = set()
    for k in range(400):
        z = rng.standard_normal(4) * 10.0 ** rng.integers(-3, 4)
        y = np.concatenate([z, A @ z])
        # bounds at y give or take a violation around the tolerance's scale
        size = 1.0 + np.abs(y).max()
        push = rng.choice([-1.0, 0.0, 0.5, 1.0, 2.0], size=y.size) * 1e-6 * size
        up = y - np.where(rng.random(y.size) < 0.5, push, -abs(push))
        lo = y - 1.0 - rng.random(y.size)
        if k % 5 == 0:
            up[rng.integers(0, y.size)] = np.inf
            lo[rng.integers(0, y.size)] = -np.inf
        want = _plain_check(z, A, up, lo, 1e-6)
        assert check(z, up, lo, 1e-6) is want
        seen.add(want)
    assert seen == {True, False}  # both verdicts were exercised
    up, lo = np.full(11, np.inf), np.full(11, -np.inf)
    assert not check(np.array([0.0, np.nan, 0.0, 0.0]), up, lo, 1e-6)
    assert not check(np.zeros(3), up, lo, 1e-6)  # wrong length
    assert check(np.zeros(4), up, lo, 1e-6)


def test_the_qp_steps_linear_term_is_the_maps_to_rounding() -> None:
    """A step that reaches the QP takes ``f = −H U*`` from the unconstrained optimum it just
    computed; that is the linear term of the maps to rounding, and the move is the one
    solved with the maps."""
    sysd = full_discrete(PRM, DT)
    A, B = sysd.A, sysd.B
    sb, ib = table_i_state_box(), table_i_input_box()
    lean = LinearMPC(A, B, 10, 1.0, 1.0, sb, ib)
    plain = LinearMPC(A, B, 10, 1.0, 1.0, sb, ib, unconstrained_first=False)
    rng = np.random.default_rng(3)
    solved = 0
    for _ in range(20):
        x0 = rng.uniform(0.6 * sb.lower, 0.6 * sb.upper)
        xr, ur = np.zeros(12), np.zeros(4)
        a, b = lean.solve(x0, xr, ur), plain.solve(x0, xr, ur)
        if a.status == "unconstrained":
            continue
        solved += 1
        f_maps = plain.linear_term(x0, xr, ur, None)
        f_opt = -lean.cd.H_u @ lean._uc.last_optimum
        np.testing.assert_allclose(f_opt, f_maps, rtol=0, atol=1e-12 * (1 + abs(f_maps).max()))
        np.testing.assert_allclose(a.u_plan, b.u_plan, rtol=0, atol=1e-10)
    assert solved >= 5


def test_box_rescale_equals_scaling_the_rotated_entries() -> None:
    ctrl = DecoupledMPC(PRM, DT, horizon=8)
    mpc = ctrl.stack.mpc
    b: QPBounds = mpc._b
    x_nom, h_nom = b.xb.copy(), b.hb.copy()
    for kappa in [(0.8, 0.9), (1.0, 1.0), (0.7071, 0.75)]:
        b.stale = True
        b.sync(kappa)
        want_x, want_h = x_nom.copy(), h_nom.copy()
        want_x[:, b.hsel] = x_nom[:, b.hsel] * kappa[0]
        want_h[:, b.hu] = h_nom[:, b.hu] * kappa[1]
        assert np.array_equal(b.xb, want_x) and np.array_equal(b.hb, want_h)


@pytest.mark.parametrize("mode", ["preview", "paper"])
def test_a_circle_start_solves_the_qp_and_agrees_with_the_maps_path(mode: str) -> None:
    lean = DecoupledMPC(PRM, DT, horizon=20, mode=mode)
    plain = DecoupledMPC(PRM, DT, horizon=20, mode=mode, unconstrained_first=False)
    ref = Circle()
    x = np.zeros(12)
    statuses = []
    for k in range(6):
        ua, ub = lean.step(DT * k, x, ref), plain.step(DT * k, x, ref)
        np.testing.assert_allclose(ua, ub, rtol=0, atol=1e-10)
        statuses.append(lean.info.unconstrained)
    assert not all(statuses)  # the start reached the QP


def test_the_step_record_builds_its_qps_when_first_read() -> None:
    ctrl = DecoupledMPC(PRM, DT, horizon=8)
    u = ctrl.step(0.0, np.zeros(12), Circle())
    info = ctrl.info
    assert type(info) is StepInfo and set(info.qps) == {"x", "y", "z", "yaw"}
    assert info.qps is ctrl.info.qps  # built once
    assert all(type(q) is StepInfo and q.u_plan is not None and q.u_plan.shape == (8, 1)
               and q.x_plan is not None and q.x_plan.shape[0] == 9
               for q in info.qps.values())
    np.testing.assert_array_equal(info.command, u)
    assert info.disturbance is None and info.disturbance_scale is None
    # a copy builds its own, from the same step
    ctrl.step(0.05, np.zeros(12), Circle())
    rec = ctrl.info
    cp = rec.replace(status="fallback")
    assert cp.status == "fallback" and rec.status == "ok"
    assert {n: q.status for n, q in cp.qps.items()} == {n: q.status for n, q in rec.qps.items()}
