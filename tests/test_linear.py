"""Linearization (eqs 14–17), ZOH discretization and the four subsystems (design erratum 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import LinearSystem, Quadrotor, QuadrotorParams, discretize, linearize, subsystems
from quadmpc.linear import (
    Scaling,
    add_actuator_lag,
    full_discrete,
    gather_states,
    numerical_jacobian,
    scatter_inputs,
)
from quadmpc.vehicles.model import (
    FT,
    NX,
    PHI,
    PSI,
    TAUX,
    TAUY,
    TAUZ,
    THETA,
    VX,
    VY,
    VZ,
    X,
    Y,
    Z,
    rotation_matrix,
)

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


# ------------------------------------------------------------- drag, motor lag, scaling
DRAG = QuadrotorParams(m=0.8, drag=(0.3, 0.5, 0.9))


def _f_with_drag(prm: QuadrotorParams):  # type: ignore[no-untyped-def]
    """Reference dynamics: the paper's f plus the body drag −R diag(k) Rᵀ v / m."""
    quad = Quadrotor(prm)
    k = np.diag(prm.drag)

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        dx = quad.f(x, u)
        Rm = rotation_matrix(x[PHI], x[THETA], x[PSI])
        dx[VX:VZ + 1] += -(Rm @ k @ Rm.T @ x[VX:VZ + 1]) / prm.m
        return dx

    return f


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_drag_linearization_matches_finite_differences(yaw: float) -> None:
    f = _f_with_drag(DRAG)
    quad = Quadrotor(DRAG)
    A_fd, B_fd = numerical_jacobian(f, quad.hover_state((1.0, 2.0, -3.0), yaw), quad.hover_input())
    lin = linearize(DRAG, yaw=yaw)
    np.testing.assert_allclose(lin.A, A_fd, atol=1e-8)
    np.testing.assert_allclose(lin.B, B_fd, atol=1e-8)
    if yaw == 0.0:
        np.testing.assert_allclose(np.diag(lin.A)[VX:VZ + 1], [-0.3 / 0.8, -0.5 / 0.8, -0.9 / 0.8],
                                   rtol=1e-15)


def test_drag_enters_the_subsystems_and_zero_drag_is_unchanged() -> None:
    subs = subsystems(DRAG)
    assert subs["x"].system.A[2, 2] == pytest.approx(-0.3 / 0.8)
    assert subs["y"].system.A[2, 2] == pytest.approx(-0.5 / 0.8)
    assert subs["z"].system.A[0, 0] == pytest.approx(-0.9 / 0.8)
    plain = linearize(QuadrotorParams())
    assert np.all(np.diag(plain.A) == 0.0) and not np.any(np.signbit(np.diag(plain.A)))
    # velocity decays as exp(−k t / m) in the discretized model
    sd = subsystems(DRAG, dt=0.1)["z"].system
    assert sd.A[0, 0] == pytest.approx(math.exp(-0.9 / 0.8 * 0.1), rel=1e-12)


def test_actuator_lag_scalar_integrator_closed_form() -> None:
    tau, dt = 0.072, 0.02
    plant = LinearSystem(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
                         input_names=("u",))
    lag = add_actuator_lag(plant, tau, dt)
    a = math.exp(-dt / tau)
    np.testing.assert_allclose(lag.A, [[1.0, tau * (1 - a)], [0.0, a]], rtol=1e-13)
    np.testing.assert_allclose(lag.B, [[dt - tau * (1 - a)], [1 - a]], rtol=1e-12)
    assert lag.state_names == ("x0", "u_applied") and lag.input_names == ("u_cmd",)
    np.testing.assert_array_equal(lag.C, [[1.0, 0.0]])


def test_actuator_lag_on_a_subsystem_is_exact_against_integration() -> None:
    sub = subsystems(QuadrotorParams())["x"]
    tau, dt = 0.05, 0.05
    lag = add_actuator_lag(sub.system, tau, dt)
    assert lag.n == 5 and lag.m == 1
    cont = add_actuator_lag(sub.system, tau)
    x0 = np.array([0.1, -0.2, 0.3, 0.4, 0.02])
    u = np.array([-0.05])
    sol = scipy.integrate.solve_ivp(lambda t, s: cont.A @ s + cont.B @ u, (0, dt), x0,
                                    rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(lag.A @ x0 + lag.B @ u, sol.y[:, -1], rtol=1e-9, atol=1e-12)
    # a very fast lag approaches the lag-free discretization
    fast = add_actuator_lag(sub.system, 1e-7, dt)
    plain = sub.discretized(dt).system
    np.testing.assert_allclose(fast.A[:4, :4], plain.A, atol=1e-12)
    np.testing.assert_allclose(fast.B[:4], plain.B, rtol=1e-5)


def test_actuator_lag_errors() -> None:
    sub = subsystems(QuadrotorParams())["x"]
    with pytest.raises(ValueError, match="already discrete"):
        add_actuator_lag(sub.discretized(0.05).system, 0.05, 0.05)
    with pytest.raises(ValueError, match="tau must be a positive"):
        add_actuator_lag(sub.system, 0.0, 0.05)
    with pytest.raises(ValueError, match="dt must be a positive"):
        add_actuator_lag(sub.system, 0.05, -1.0)


def test_scaling_round_trip_and_dare_invariance() -> None:
    from quadmpc.control.lqr import dlqr

    sd = subsystems(QuadrotorParams(), dt=0.05)["x"].system
    sc = Scaling(np.array([0.6, 8.0, 5.0, 0.3]), np.array([0.47]))
    As, Bs = sc.system(sd.A, sd.B)
    np.testing.assert_allclose(np.diag(sc.state) @ As @ np.diag(1 / sc.state), sd.A, atol=1e-13)
    Q, R = np.diag([1.0, 2.0, 3.0, 4.0]), np.array([[0.5]])
    K, P = dlqr(sd.A, sd.B, Q, R)
    Qs, Rs = sc.weights(Q, R)
    Ks, Ps = dlqr(As, Bs, Qs, Rs)
    np.testing.assert_allclose(sc.unscale_gain(Ks), K, rtol=1e-8)
    np.testing.assert_allclose(sc.unscale_cost(Ps), P, rtol=1e-8)
    fb = Scaling.from_bounds([np.inf, 2.0, 0.0, -3.0], [1e-3], fallback=0.5)
    np.testing.assert_array_equal(fb.state, [0.5, 2.0, 0.5, 3.0])
    with pytest.raises(ValueError, match=r"Scaling\.state must be positive"):
        Scaling(np.array([1.0, -1.0]), np.array([1.0]))
    with pytest.raises(ValueError, match="Scaling has 4 state and 1 input scales"):
        sc.system(np.eye(2), np.ones((2, 1)))


class _Constant:
    """A controller that holds one input (for open-loop plant checks)."""

    def __init__(self, u: np.ndarray, dt: float) -> None:
        from quadmpc.control.base import StepInfo

        self.u, self.dt, self._info = u, dt, StepInfo()

    def reset(self) -> None:
        pass

    @property
    def info(self):  # type: ignore[no-untyped-def]
        return self._info

    def step(self, t: float, x: np.ndarray, reference: object) -> np.ndarray:
        return self.u.copy()


def test_lagged_model_predicts_a_plant_with_lagged_rotors() -> None:
    from quadmpc.references import Hover
    from quadmpc.sim import simulate
    from quadmpc.vehicles import Actuators, Plant

    prm = QuadrotorParams(motor_tau=0.05)
    dt, steps = 0.01, 20
    quad = Quadrotor(prm)
    du = np.array([0.0, 0.02, 0.0, 0.0])  # small roll torque: the rotor map stays linear
    plant = Plant(quad, Actuators(motor_tau=prm.motor_tau), substeps=20)
    res = simulate(plant, _Constant(quad.hover_input() + du, dt), Hover(), np.zeros(12),
                   steps * dt, dt)
    p_plant = res.x[:, 3]  # roll rate p
    sub = subsystems(prm)["y"]  # (φ, p, vy, y) driven by τx
    lag = add_actuator_lag(sub.system, 0.05, dt)
    blind = sub.discretized(dt).system
    s_lag, s_blind = np.zeros(5), np.zeros(4)
    p_lag, p_blind = [0.0], [0.0]
    for _ in range(steps):
        s_lag = lag.A @ s_lag + lag.B[:, 0] * du[1]
        s_blind = blind.A @ s_blind + blind.B[:, 0] * du[1]
        p_lag.append(s_lag[1])
        p_blind.append(s_blind[1])
    err_lag = np.abs(np.array(p_lag) - p_plant).max()
    err_blind = np.abs(np.array(p_blind) - p_plant).max()
    assert err_lag < 0.02 * err_blind
    assert err_lag < 1e-3 * np.abs(p_plant).max()
