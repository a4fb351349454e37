"""Discrete LQR from a validated DARE (convention u = K x) and the LQR controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc import Hover, LQRController, Quadrotor, dlqr, simulate, subsystems
from quadmpc.control.lqr import heading_frame_error, reference_state, validate_weights
from quadmpc.linear import full_discrete
from quadmpc.vehicles.model import NX, PHI, POS, PSI, THETA, X, Y

DT = 0.05
QUAD = Quadrotor()


def test_scalar_dare_matches_the_closed_form() -> None:
    a, b, q, r = 1.2, 0.5, 2.0, 0.3
    K, P = dlqr([[a]], [[b]], [[q]], [[r]])
    # P = a²P − a²b²P²/(r + b²P) + q  ⇔  b²P² + (r − a²r − q b²) P − q r = 0
    A2 = b * b
    B1 = r - a * a * r - q * b * b
    p_exact = (-B1 + math.sqrt(B1 * B1 + 4 * A2 * q * r)) / (2 * A2)
    assert P[0, 0] == pytest.approx(p_exact, rel=1e-10)
    assert K[0, 0] == pytest.approx(-a * b * p_exact / (r + b * b * p_exact), rel=1e-10)
    assert abs(a + b * K[0, 0]) < 1.0


@pytest.mark.parametrize("name", ["x", "y", "z", "yaw"])
def test_lqr_stabilizes_each_subsystem(name: str) -> None:
    s = subsystems(dt=DT)[name].system
    K, P = dlqr(s.A, s.B, 1.0, 1.0)
    assert K.shape == (1, s.n) and P.shape == (s.n, s.n)
    assert np.max(np.abs(np.linalg.eigvals(s.A + s.B @ K))) < 1.0
    # P solves the DARE (eq. 22) and is positive definite
    A, B = s.A, s.B
    rhs = A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(np.eye(1) + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(P, rhs + np.eye(s.n), rtol=1e-9, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_lqr_stabilizes_the_full_linear_model() -> None:
    d = full_discrete(None, DT)
    K, _ = dlqr(d.A, d.B, np.eye(NX), np.eye(4))
    assert K.shape == (4, NX)
    assert np.max(np.abs(np.linalg.eigvals(d.A + d.B @ K))) < 1.0
    ctrl = LQRController(dt=DT)
    assert np.max(np.abs(np.linalg.eigvals(d.A + d.B @ ctrl.K))) < 1.0


def test_bad_q_not_symmetric() -> None:
    with pytest.raises(ValueError, match="Q must be symmetric"):
        dlqr(np.eye(2), np.eye(2), [[1.0, 0.5], [0.0, 1.0]], np.eye(2))


def test_bad_q_not_psd() -> None:
    with pytest.raises(ValueError, match="Q must be positive semidefinite"):
        dlqr(np.eye(2), np.eye(2), np.diag([1.0, -0.1]), np.eye(2))


@pytest.mark.parametrize("R", [0.0, -1.0, [[1.0, 0.0], [0.0, 0.0]]])
def test_bad_r_not_pd(R: object) -> None:
    with pytest.raises(ValueError, match="R must be positive definite"):
        dlqr(np.eye(2), np.eye(2), np.eye(2), R)


def test_bad_r_not_symmetric() -> None:
    with pytest.raises(ValueError, match="R must be symmetric"):
        dlqr(np.eye(2), np.eye(2), np.eye(2), [[1.0, 0.2], [0.0, 1.0]])


def test_unstabilizable_pair() -> None:
    A = np.diag([1.1, 0.5])
    B = np.array([[0.0], [1.0]])  # the unstable mode 1.1 is not reachable
    with pytest.raises(ValueError, match="not stabilizable"):
        dlqr(A, B, np.eye(2), 1.0)


def test_stable_uncontrollable_pair_is_fine() -> None:
    A = np.diag([0.5, 1.1])
    B = np.array([[0.0], [1.0]])
    K, _ = dlqr(A, B, np.eye(2), 1.0)
    assert np.max(np.abs(np.linalg.eigvals(A + B @ K))) < 1.0


def test_q_zero_on_an_integrator_is_rejected() -> None:
    with pytest.raises(ValueError, match=r"does not stabilize|no stabilizing solution"):
        dlqr([[1.0]], [[1.0]], 0.0, 1.0)


@pytest.mark.parametrize(
    ("A", "B", "Q", "R", "msg"),
    [
        (np.eye(3)[:2], np.eye(2), 1.0, 1.0, r"A has shape \(2, 3\) but should be \(n, n\)"),
        (np.eye(2), np.ones((3, 1)), 1.0, 1.0, r"B has shape \(3, 1\) but should be \(2, m\)"),
        (np.eye(2), np.ones((2, 1)), np.eye(3), 1.0, r"Q has shape \(3, 3\) but should be"),
        (np.eye(2), np.ones((2, 1)), 1.0, np.eye(2), r"R has shape \(2, 2\) but should be"),
        (np.eye(2), np.ones((2, 1)), [1.0, 2.0, 3.0], 1.0, "Q has 3 diagonal entries"),
        (np.eye(2), np.ones((2, 1)), [1.0, np.nan], 1.0, "Q must be finite"),
        ([[np.inf, 0], [0, 1]], np.ones((2, 1)), 1.0, 1.0, "A and B must be finite"),
    ],
)
def test_wrong_shapes_and_values(A: object, B: object, Q: object, R: object, msg: str) -> None:
    with pytest.raises(ValueError, match=msg):
        dlqr(A, B, Q, R)


def test_validate_weights_expands_scalars_and_diagonals() -> None:
    Q, R = validate_weights(2.0, [1.0, 3.0], 3, 2)
    np.testing.assert_allclose(Q, 2 * np.eye(3))
    np.testing.assert_allclose(R, np.diag([1.0, 3.0]))


def test_controller_rejects_bad_settings() -> None:
    with pytest.raises(ValueError, match="structure must be"):
        LQRController(structure="coupled")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dt must be"):
        LQRController(dt=0.0)
    with pytest.raises(ValueError, match="no weight for subsystem 'yaw'"):
        LQRController(Q={"x": 1.0, "y": 1.0, "z": 1.0})
    with pytest.raises(ValueError, match="subsystem 'x': R must be positive definite"):
        LQRController(R={"x": 0.0, "y": 1.0, "z": 1.0, "yaw": 1.0})


def _recover(ctrl: LQRController, yaw: float = 0.0, t_final: float = 15.0):
    x0 = QUAD.hover_state(yaw=yaw)
    x0[PHI] = math.radians(40.0)  # the paper's hover test
    return simulate(QUAD, ctrl, Hover((0.0, 0.0, -4.0), yaw=yaw), x0, t_final)


@pytest.mark.parametrize("structure", ["decoupled", "full"])
def test_lqr_on_the_nonlinear_plant_reaches_hover_from_40_deg_roll(structure: str) -> None:
    res = _recover(LQRController(dt=DT, structure=structure))  # type: ignore[arg-type]
    assert res.exit_reason.value == "completed"
    np.testing.assert_allclose(res.x[-1, POS], [0.0, 0.0, -4.0], atol=1e-2)
    assert np.max(np.abs(res.x[-1, :9])) < 1e-2  # level, at rest
    assert abs(res.x[-1, PHI]) < 1e-3


def test_lqr_works_at_a_nonzero_heading() -> None:
    """Gains act on heading-frame errors, so a 90° yaw set point is tracked as well."""
    yaw = math.radians(90.0)
    ctrl = LQRController(dt=DT)
    x0 = QUAD.hover_state(position=(1.0, -0.5, 0.0), yaw=yaw)
    res = simulate(QUAD, ctrl, Hover((0.0, 0.0, -1.0), yaw=yaw), x0, 15.0)
    assert res.exit_reason.value == "completed"
    np.testing.assert_allclose(res.x[-1, POS], [0.0, 0.0, -1.0], atol=1e-2)
    assert res.x[-1, PSI] == pytest.approx(yaw, abs=1e-3)


def test_heading_frame_error_rotates_horizontal_parts_only() -> None:
    e = np.arange(NX, dtype=float)
    r = heading_frame_error(e, math.pi / 2)
    np.testing.assert_allclose(r[[X, Y]], [e[Y], -e[X]], atol=1e-12)
    np.testing.assert_allclose(r[:6], e[:6])
    np.testing.assert_allclose(heading_frame_error(e, 0.0), e)


def test_reference_state_feeds_forward_the_attitude_of_the_acceleration() -> None:
    g = 9.81
    xr = reference_state(np.zeros(3), np.zeros(3), np.array([1.0, 2.0, 0.0]), 0.0, g)
    assert xr[THETA] == pytest.approx(-1.0 / g) and xr[PHI] == pytest.approx(2.0 / g)
    # at ψ = 90° the body x axis points east: an eastward acceleration needs nose-down pitch
    xr = reference_state(np.zeros(3), np.zeros(3), np.array([0.0, 1.0, 0.0]), math.pi / 2, g)
    assert xr[THETA] == pytest.approx(-1.0 / g) and xr[PHI] == pytest.approx(0.0, abs=1e-12)


def test_step_clips_to_the_input_box_and_reports_it() -> None:
    ctrl = LQRController(dt=DT)
    x = QUAD.hover_state(position=(0.0, 0.0, 50.0))  # far below the target
    u = ctrl.step(0.0, x, Hover((0.0, 0.0, 0.0)))
    assert ctrl.info.saturated
    assert u[0] - QUAD.params.hover_thrust == pytest.approx(10.0)
    with pytest.raises(ValueError, match="non-finite"):
        ctrl.step(0.0, np.full(NX, np.nan), Hover())


@pytest.mark.parametrize(("t", "x", "err", "match"), [
    (0.0, np.full(12, np.nan), ValueError, r"non-finite entries at indices \[0, 1"),
    (0.0, np.where(np.arange(12) == 7, np.inf, 0.0), ValueError, r"indices \[7\]"),
    (float("nan"), np.zeros(12), ValueError, "time t must be finite"),
    (np.float64(np.inf), np.zeros(12), ValueError, "time t must be finite"),
    (0.0, np.zeros(11), ValueError, r"shape \(11,\)"),
    (0.0, np.zeros(12, complex), TypeError, "must be real"),
    (0.0, np.zeros((12, 1)), ValueError, r"shape \(12, 1\)"),
])
def test_step_arguments_are_checked_on_every_path(t: float, x: np.ndarray, err: type,
                                                  match: str) -> None:
    from quadmpc.control.base import check_step_args

    with pytest.raises(err, match=match):
        check_step_args(t, x)
    ok = np.arange(12.0) / 10
    assert check_step_args(0.5, ok) is ok  # a float state is passed on as is
    for good_t, good_x in ((np.float64(0.5), ok), (1, ok.tolist()), (0.5, ok.astype(np.float32))):
        np.testing.assert_array_equal(check_step_args(good_t, good_x), ok.astype(
            np.asarray(good_x).dtype).astype(float))
