"""Nonlinear model (paper eqs 1–7): equilibrium, rotations, mixing, saturation, frames."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import Quadrotor, QuadrotorParams, rotation_matrix, wrap_angle
from quadmpc.vehicles.model import (
    FT,
    NX,
    PHI,
    PSI,
    TAUX,
    TAUY,
    TAUZ,
    THETA,
    VEL,
    VX,
    VY,
    VZ,
    enu_to_ned,
    euler_rate_matrix,
    mixing_matrix,
    ned_to_enu,
)

angles = st.floats(-math.pi, math.pi, allow_nan=False)
tilts = st.floats(-1.4, 1.4, allow_nan=False)  # away from the θ = ±π/2 singularity
coords = st.floats(-100.0, 100.0, allow_nan=False)
QUAD = Quadrotor()


@settings(max_examples=60, deadline=None)
@given(yaw=angles, x=coords, y=coords, z=coords)
def test_hover_is_an_equilibrium_for_any_yaw_and_position(yaw: float, x: float, y: float,
                                                          z: float) -> None:
    xs = QUAD.hover_state(position=(x, y, z), yaw=yaw)
    assert xs[PSI] == yaw
    np.testing.assert_allclose(QUAD.f(xs, QUAD.hover_input()), 0.0, atol=1e-12)


@settings(max_examples=80, deadline=None)
@given(phi=angles, theta=angles, psi=angles)
def test_rotation_matrix_is_orthonormal_with_det_one(phi: float, theta: float,
                                                     psi: float) -> None:
    R = rotation_matrix(phi, theta, psi)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@settings(max_examples=40, deadline=None)
@given(phi=angles, theta=angles, psi=angles)
def test_rotation_matrix_is_zyx_product(phi: float, theta: float, psi: float) -> None:
    np.testing.assert_allclose(rotation_matrix(phi, theta, psi),
                               _rz(psi) @ _ry(theta) @ _rx(phi), atol=1e-12)


def test_rotation_matrix_broadcasts() -> None:
    phi = np.linspace(-1, 1, 5)
    R = rotation_matrix(phi, 0.2, np.zeros((3, 1)))
    assert R.shape == (3, 5, 3, 3)
    np.testing.assert_allclose(R[1, 2], rotation_matrix(phi[2], 0.2, 0.0))


@settings(max_examples=40, deadline=None)
@given(phi=angles, theta=tilts, p=coords, q=coords, r=coords)
def test_euler_rate_matrix_is_eq2_and_inverts_the_kinematics(phi: float, theta: float,
                                                             p: float, q: float,
                                                             r: float) -> None:
    T = euler_rate_matrix(phi, theta)
    x = np.zeros(NX)
    x[PHI], x[THETA], x[3:6] = phi, theta, (p, q, r)
    dx = QUAD.f(x, np.zeros(4))
    np.testing.assert_allclose(dx[0:3], T @ np.array([p, q, r]), rtol=1e-10, atol=1e-9)


def test_euler_rate_matrix_is_identity_at_level_attitude() -> None:
    np.testing.assert_allclose(euler_rate_matrix(0.0, 0.0), np.eye(3))


@settings(max_examples=40, deadline=None)
@given(phi=angles, theta=tilts, psi=angles, ft=st.floats(0.0, 30.0))
def test_translational_dynamics_are_gravity_minus_thrust_along_body_z(
        phi: float, theta: float, psi: float, ft: float) -> None:
    """Eq. 5 is ``v̇ = g e3 − (ft/m) R e3`` in NED."""
    x = np.zeros(NX)
    x[PHI], x[THETA], x[PSI] = phi, theta, psi
    dv = QUAD.f(x, np.array([ft, 0.0, 0.0, 0.0]))[VEL]
    expected = np.array([0.0, 0.0, QUAD.params.g]) - ft / QUAD.params.m * rotation_matrix(
        phi, theta, psi)[:, 2]
    np.testing.assert_allclose(dv, expected, atol=1e-12)


def test_f_is_vectorized_and_matches_single_evaluations() -> None:
    rng = np.random.default_rng(0)
    xs = rng.normal(scale=0.5, size=(7, NX))
    us = rng.normal(size=(7, 4)) + QUAD.hover_input()
    batch = QUAD.f(xs, us)
    assert batch.shape == (7, NX)
    for i in range(7):
        np.testing.assert_allclose(batch[i], QUAD.f(xs[i], us[i]), rtol=0, atol=0)
    # broadcasting one input against many states
    np.testing.assert_allclose(QUAD.f(xs, us[0]), np.array([QUAD.f(x, us[0]) for x in xs]))


def test_gyroscopic_and_torque_terms_of_eq6() -> None:
    prm = QUAD.params
    x = np.zeros(NX)
    x[3:6] = (0.3, -0.2, 0.5)
    u = np.array([0.0, 0.01, -0.02, 0.003])
    dx = QUAD.f(x, u)
    p, q, r = x[3:6]
    assert dx[3] == pytest.approx((prm.Iy - prm.Iz) / prm.Ix * q * r + u[TAUX] / prm.Ix)
    assert dx[4] == pytest.approx((prm.Iz - prm.Ix) / prm.Iy * p * r + u[TAUY] / prm.Iy)
    assert dx[5] == pytest.approx((prm.Ix - prm.Iy) / prm.Iz * p * q + u[TAUZ] / prm.Iz)


def test_f_rejects_wrong_shapes() -> None:
    with pytest.raises(ValueError, match=r"x has shape \(11,\)"):
        QUAD.f(np.zeros(11), np.zeros(4))
    with pytest.raises(ValueError, match=r"u has shape \(3,\)"):
        QUAD.f(np.zeros(NX), np.zeros(3))


def test_mixing_then_inverse_is_identity() -> None:
    M = QUAD.mixing
    np.testing.assert_allclose(M @ QUAD.mixing_inverse, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(QUAD.mixing_inverse @ M, np.eye(4), atol=1e-9)
    u = np.array([12.0, 0.1, -0.2, 0.01])
    np.testing.assert_allclose(
        QUAD.inputs_from_rotor_speeds_squared(QUAD.rotor_speeds_squared(u)), u, atol=1e-12)


def test_mixing_matrix_is_eq7() -> None:
    prm = QuadrotorParams()
    b, d, L = prm.b, prm.d, prm.L
    w = np.array([1.0, 2.0, 3.0, 4.0])
    u = mixing_matrix(prm) @ w
    np.testing.assert_allclose(u, [b * 10, b * L * (3 - 1), b * L * (4 - 2), d * (1 - 2 + 3 - 4)])


def test_hover_rotor_speeds_are_equal_and_below_the_limit() -> None:
    w = QUAD.rotor_speeds_squared(QUAD.hover_input())
    np.testing.assert_allclose(np.sqrt(w), QUAD.params.hover_rotor_speed)
    assert QUAD.params.hover_rotor_speed < QUAD.params.omega_max


def test_saturation_keeps_feasible_inputs_and_clips_through_the_rotors() -> None:
    u_ok = QUAD.hover_input() + np.array([1.0, 0.05, -0.05, 0.01])
    np.testing.assert_allclose(QUAD.saturate(u_ok), u_ok, atol=1e-10)
    rng = np.random.default_rng(1)
    u_wild = rng.normal(scale=[40.0, 3.0, 3.0, 1.0], size=(200, 4))
    sat = QUAD.saturate(u_wild)
    w = QUAD.rotor_speeds_squared(sat)
    assert np.all(w >= -1e-6) and np.all(w <= QUAD.params.omega_max**2 * (1 + 1e-9))
    # saturating twice changes nothing
    np.testing.assert_allclose(QUAD.saturate(sat), sat, atol=1e-9)
    # zero thrust command: rotors stop, nothing is delivered
    np.testing.assert_allclose(QUAD.saturate(np.array([-5.0, 0.0, 0.0, 0.0])), 0.0, atol=1e-12)
    assert QUAD.saturate(np.array([1e3, 0, 0, 0]))[FT] == pytest.approx(
        4 * QUAD.params.b * QUAD.params.omega_max**2)


def test_ned_enu_conversion() -> None:
    v = np.array([[1.0, 2.0, -3.0], [0.5, -1.0, 2.0]])
    np.testing.assert_allclose(ned_to_enu(v)[0], [2.0, 1.0, 3.0])
    np.testing.assert_allclose(enu_to_ned(ned_to_enu(v)), v)


def test_wrap_angle() -> None:
    a = np.array([0.0, math.pi, -math.pi, 3 * math.pi, 2 * math.pi + 0.1, -0.1])
    np.testing.assert_allclose(wrap_angle(a), [0.0, math.pi, math.pi, math.pi, 0.1, -0.1],
                               atol=1e-12)


def test_velocity_indices_are_kinematic_derivatives() -> None:
    x = np.zeros(NX)
    x[VX], x[VY], x[VZ] = 1.0, -2.0, 0.5
    dx = QUAD.f(x, QUAD.hover_input())
    np.testing.assert_allclose(dx[9:12], [1.0, -2.0, 0.5])
