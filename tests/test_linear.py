"""Linearization (eqs 14–17), ZOH discretization and the four subsystems (design erratum 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import LinearSystem, Quadrotor, QuadrotorParams, discretize, linearize, subsystems
from quadmpc.linear import full_discrete, gather_states, numerical_jacobian, scatter_inputs
from quadmpc.model import FT, NX, PHI, PSI, TAUX, TAUY, TAUZ, THETA, VX, VY, X, Y, Z

QUAD = Quadrotor()
DT = 0.05


def _fd(yaw: float, position: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple:
    x0 = QUAD.hover_state(position=position, yaw=yaw)
    return numerical_jacobian(QUAD.f, x0, QUAD.hover_input(), eps=1e-6)


def test_analytic_A_B_equal_finite_differences_at_hover() -> None:
    A_fd, B_fd = _fd(0.0, (1.0, -2.0, -4.0))
    lin = linearize()
    np.testing.assert_allclose(lin.A, A_fd, atol=1e-8)
    np.testing.assert_allclose(lin.B, B_fd, atol=1e-8)


@settings(max_examples=25, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi, allow_nan=False))
def test_analytic_A_B_equal_finite_differences_at_any_hover_yaw(yaw: float) -> None:
    A_fd, B_fd = _fd(yaw)
    lin = linearize(yaw=yaw)
    np.testing.assert_allclose(lin.A, A_fd, atol=1e-8)
    np.testing.assert_allclose(lin.B, B_fd, atol=1e-8)


def test_linearization_is_the_papers_eqs_14_15_at_zero_yaw() -> None:
    prm = QuadrotorParams()
    lin = linearize(prm)
    assert lin.A[VX, THETA] == -prm.g and lin.A[VX, PHI] == 0.0
    assert lin.A[VY, PHI] == prm.g and lin.A[VY, THETA] == 0.0
    assert lin.B[8, FT] == -1.0 / prm.m
    assert (lin.B[3, TAUX], lin.B[4, TAUY], lin.B[5, TAUZ]) == (1 / prm.Ix, 1 / prm.Iy,
                                                                1 / prm.Iz)
    assert lin.input_names[0] == "delta_ft"
    assert lin.output_names == ("x", "y", "z", "psi")


def test_linearization_at_other_params_matches_finite_differences() -> None:
    prm = QuadrotorParams(m=1.7, Ix=0.02, Iy=0.03, Iz=0.05, g=9.7)
    quad = Quadrotor(prm)
    A_fd, B_fd = numerical_jacobian(quad.f, quad.hover_state(yaw=0.7), quad.hover_input())
    lin = linearize(prm, yaw=0.7)
    np.testing.assert_allclose(lin.A, A_fd, atol=1e-8)
    np.testing.assert_allclose(lin.B, B_fd, atol=1e-8)


@pytest.mark.parametrize("a", [-2.0, -0.3, 0.7, 3.0])
def test_zoh_of_a_scalar_system_is_exp_aT(a: float) -> None:
    b, T = 1.5, 0.05
    d = discretize(LinearSystem([[a]], [[b]], [[1.0]], [[0.0]]), T)
    assert d.A[0, 0] == pytest.approx(math.exp(a * T), rel=1e-13)
    assert d.B[0, 0] == pytest.approx((math.exp(a * T) - 1.0) / a * b, rel=1e-12)
    assert d.dt == T and d.is_discrete


def test_zoh_of_a_double_integrator_is_the_closed_form() -> None:
    T = 0.1
    d = discretize(LinearSystem([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]]), T)
    np.testing.assert_allclose(d.A, [[1, T], [0, 1]], atol=1e-15)
    np.testing.assert_allclose(d.B, [[T**2 / 2], [T]], atol=1e-15)


def test_zoh_of_the_full_model_matches_expm() -> None:
    lin = linearize()
    d = full_discrete(None, DT)
    np.testing.assert_allclose(d.A, scipy.linalg.expm(lin.A * DT), atol=1e-12)


def test_discretize_rejects_bad_input() -> None:
    c = LinearSystem([[0.0]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(ValueError, match="already discrete"):
        discretize(discretize(c, 0.1), 0.1)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="dt must be a positive"):
            discretize(c, bad)


def test_linear_system_validates_shapes_with_clear_messages() -> None:
    with pytest.raises(ValueError, match=r"A has shape \(2, 3\) but should be \(n, n\)"):
        LinearSystem(np.zeros((2, 3)), np.zeros((2, 1)), np.zeros((1, 2)), np.zeros((1, 1)))
    with pytest.raises(ValueError, match=r"B has shape \(3, 1\) but should be \(2, m\)"):
        LinearSystem(np.zeros((2, 2)), np.zeros((3, 1)), np.zeros((1, 2)), np.zeros((1, 1)))
    with pytest.raises(ValueError, match="C has shape"):
        LinearSystem(np.zeros((2, 2)), np.zeros((2, 1)), np.zeros((1, 3)), np.zeros((1, 1)))
    with pytest.raises(ValueError, match="D has shape"):
        LinearSystem(np.zeros((2, 2)), np.zeros((2, 1)), np.zeros((1, 2)), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="finite"):
        LinearSystem([[np.nan]], [[1.0]], [[1.0]], [[0.0]])
    with pytest.raises(ValueError, match="state_names has 1 entries"):
        LinearSystem(np.zeros((2, 2)), np.zeros((2, 1)), np.zeros((1, 2)), np.zeros((1, 1)),
                     state_names=("a",))


def test_subsystem_layout_is_design_erratum_1() -> None:
    subs = subsystems()
    assert subs["x"].state_indices == (THETA, 4, VX, X) and subs["x"].input_index == TAUY
    assert subs["y"].state_indices == (PHI, 3, VY, Y) and subs["y"].input_index == TAUX
    assert subs["z"].state_indices == (8, Z) and subs["z"].input_index == FT
    assert subs["yaw"].state_indices == (PSI, 5) and subs["yaw"].input_index == TAUZ
    assert subs["x"].system.state_names == ("theta", "q", "vx", "x")
    assert subs["x"].system.input_names == ("tau_y",)
    assert subs["x"].system.output_names == ("x",)
    prm = QuadrotorParams()
    assert subs["x"].system.B[1, 0] == 1 / prm.Iy
    assert subs["y"].system.B[1, 0] == 1 / prm.Ix
    assert subs["x"].system.A[2, 0] == -prm.g and subs["y"].system.A[2, 0] == prm.g
    assert subs["z"].output_index == 1 and subs["yaw"].output_index == 0


def test_subsystems_are_exact_blocks_of_the_full_discrete_model() -> None:
    full = full_discrete(None, DT)
    subs = subsystems(dt=DT)
    A = np.zeros((NX, NX))
    B = np.zeros((NX, 4))
    for s in subs.values():
        ix = list(s.state_indices)
        A[np.ix_(ix, ix)] = s.system.A
        B[ix, s.input_index] = s.system.B[:, 0]
        assert s.system.dt == DT
    np.testing.assert_allclose(A, full.A, atol=1e-14)
    np.testing.assert_allclose(B, full.B, atol=1e-14)


def _simulate_linear(du: np.ndarray, steps: int = 20) -> np.ndarray:
    d = full_discrete(None, DT)
    x = np.zeros(NX)
    for _ in range(steps):
        x = d.A @ x + d.B @ du
    return x


def test_x_subsystem_moves_x_with_tau_y_not_tau_x_in_the_full_linear_model() -> None:
    x_after_tauy = _simulate_linear(np.array([0.0, 0.0, 1e-3, 0.0]))
    assert abs(x_after_tauy[X]) > 1e-3 and x_after_tauy[Y] == 0.0
    x_after_taux = _simulate_linear(np.array([0.0, 1e-3, 0.0, 0.0]))
    assert x_after_taux[X] == 0.0 and abs(x_after_taux[Y]) > 1e-3
    # signs: positive τy pitches nose up (θ > 0) and accelerates towards −x (v̇x = −g θ);
    # positive τx rolls right (φ > 0) and accelerates towards +y (v̇y = +g φ)
    assert x_after_tauy[THETA] > 0 and x_after_tauy[X] < 0
    assert x_after_taux[PHI] > 0 and x_after_taux[Y] > 0


def test_x_subsystem_alone_responds_to_its_input() -> None:
    sx = subsystems(dt=DT)["x"].system
    xs = np.zeros(4)
    for _ in range(20):
        xs = sx.A @ xs + sx.B[:, 0] * 1e-3
    np.testing.assert_allclose(xs, _simulate_linear(np.array([0, 0, 1e-3, 0]))[[THETA, 4, VX, X]],
                               rtol=1e-12)


def test_scatter_and_gather() -> None:
    subs = subsystems()
    du = scatter_inputs({"x": 0.1, "y": 0.2, "z": -1.0, "yaw": 0.03}, subs)
    np.testing.assert_allclose(du, [-1.0, 0.2, 0.1, 0.03])
    np.testing.assert_allclose(scatter_inputs([0.1, 0.2, -1.0, 0.03]), du)
    with pytest.raises(ValueError, match="unknown subsystem"):
        scatter_inputs({"roll": 1.0})
    with pytest.raises(ValueError, match="expected 4 subsystem inputs"):
        scatter_inputs([1.0, 2.0])
    x = np.arange(NX, dtype=float)
    parts = gather_states(x, subs)
    np.testing.assert_allclose(parts["x"], [THETA, 4, VX, X])
    np.testing.assert_allclose(parts["yaw"], [PSI, 5])
    # every state belongs to exactly one subsystem
    assert sorted(i for s in subs.values() for i in s.state_indices) == list(range(NX))
    batch = subs["z"].gather(np.tile(x, (3, 1)))
    assert batch.shape == (3, 2)


def test_linearization_error_is_second_order_near_hover() -> None:
    lin = linearize()
    x0 = QUAD.hover_state()
    dx = np.zeros(NX)
    dx[PHI], dx[THETA], dx[3:6] = 0.1, -0.2, (0.1, 0.2, -0.1)
    du = np.array([1.0, 1e-3, 0.0, -1e-3])

    def err(eps: float) -> float:
        nl = QUAD.f(x0 + eps * dx, QUAD.hover_input() + eps * du)
        return float(np.max(np.abs(nl - (lin.A @ (eps * dx) + lin.B @ (eps * du)))))

    # halving the perturbation quarters the error: the residual is O(ε²)
    ratio = err(1e-2) / err(5e-3)
    assert ratio == pytest.approx(4.0, rel=1e-2)
