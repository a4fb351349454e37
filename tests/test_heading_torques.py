"""Heading-frame torques against the physics, for a vehicle with Ix ≠ Iy.

A heading-frame torque is what the yaw-0 hover model needs to give the angular acceleration
that the body torque gives, seen in the world-aligned heading frame. The expected values here
come from the nonlinear model (``Quadrotor.f``: the body angular acceleration of a body
torque), the rotation matrix of the yaw (``rotation_matrix``) and the yaw-0 hover model's
torque columns (``linearize``), not from the heading module's formulas: the heading module,
the offset-free MPC's bias observer (its lagged torques turn with the heading) and the MPC
must all agree with them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadmpc import QuadrotorParams, vehicles
from quadmpc.control.mpc.heading import (
    body_torques,
    cos_sin,
    heading_torques,
    rate_rotation,
    state_rotation,
    torques_to_body,
    torques_to_heading,
)
from quadmpc.control.mpc.observer import BiasObserver
from quadmpc.control.mpc.observer_model import observer_matrices
from quadmpc.control.mpc.observer_tuning import vehicle_tuning
from quadmpc.linear import linearize
from quadmpc.vehicles.model import NX, PSI, TAUX, TAUY, Quadrotor, rotation_matrix
from quadmpc.vehicles.model import P as ROLL_RATE
from quadmpc.vehicles.model import Q as PITCH_RATE

# Ix/Iy = 0.5: far from the paper's Ix = Iy, so a rotation that ignores the inertias is off
# by tens of per cent (the Hummingbird preset's 0.992 would hide it at the 1e-2 level)
PRM = dataclasses.replace(QuadrotorParams(), Ix=4.05e-3, Iy=8.1e-3, motor_tau=0.03)
DT = 0.02


def _body_accel(params: QuadrotorParams, psi: float, tx: float, ty: float) -> np.ndarray:
    """(ṗ, q̇) [rad/s²] of body torques (tx, ty) at level attitude, yaw ψ, zero rates,
    from the nonlinear model."""
    x = np.zeros(NX)
    x[PSI] = psi
    u = np.array([params.m * params.g, tx, ty, 0.0])
    return np.asarray(Quadrotor(params).f(x, u), float)[[ROLL_RATE, PITCH_RATE]]


def _heading_from_accel(params: QuadrotorParams, psi: float, accel_body: np.ndarray
                        ) -> np.ndarray:
    """The heading-frame torques (2,) that make the yaw-0 hover model's (ṗ, q̇) equal the
    body angular acceleration turned by the yaw's rotation matrix."""
    accel_heading = rotation_matrix(0.0, 0.0, psi)[:2, :2] @ accel_body
    Bt = linearize(params).B[np.ix_([ROLL_RATE, PITCH_RATE], [TAUX, TAUY])]
    return np.linalg.solve(Bt, accel_heading)


def _body_from_heading(params: QuadrotorParams, psi: float, tau_w: np.ndarray) -> np.ndarray:
    """The body torques (2,) whose angular acceleration the heading-frame torques ``tau_w``
    stand for (solved against the nonlinear model, which is linear in the torques here)."""
    J = np.column_stack([_body_accel(params, psi, 1.0, 0.0), _body_accel(params, psi, 0.0, 1.0)])
    accel_heading = linearize(params).B[np.ix_([ROLL_RATE, PITCH_RATE], [TAUX, TAUY])] @ tau_w
    accel_body = rotation_matrix(0.0, 0.0, psi)[:2, :2].T @ accel_heading
    return np.linalg.solve(J, accel_body)


@pytest.mark.parametrize("params", [PRM, vehicles.get("hummingbird")], ids=["half", "hb"])
def test_heading_torques_are_the_physics(params: QuadrotorParams) -> None:
    rng = np.random.default_rng(21)
    ixy = params.Ix / params.Iy
    for _ in range(20):
        psi = float(rng.uniform(-math.pi, math.pi))
        tx, ty = (float(v) for v in rng.normal(scale=1e-2, size=2))
        want = _heading_from_accel(params, psi, _body_accel(params, psi, tx, ty))
        c, s = cos_sin(psi)
        np.testing.assert_allclose(heading_torques(tx, ty, c, s, ixy), want, rtol=1e-12,
                                   atol=1e-15)
        u = np.array([0.3, tx, ty, 0.1])
        torques_to_heading(u, c, s, ixy)
        np.testing.assert_allclose(u[[TAUX, TAUY]], want, rtol=1e-12, atol=1e-15)
        assert u[0] == 0.3 and u[3] == 0.1
        # and back: the body torques that give that acceleration
        back = _body_from_heading(params, psi, want)
        np.testing.assert_allclose(body_torques(*want, c, s, ixy), back, rtol=1e-12,
                                   atol=1e-15)
        torques_to_body(u, c, s, ixy)
        np.testing.assert_allclose(u[[TAUX, TAUY]], [tx, ty], rtol=1e-12, atol=1e-15)


def test_rotation_matrices_are_the_state_rotation() -> None:
    """The matrices of the rotations: a body angular acceleration turned by the yaw's
    rotation matrix, and the state rotation as a (12, 12) product."""
    from quadmpc.control.mpc.heading import rotate_state

    rng = np.random.default_rng(4)
    for _ in range(10):
        psi = float(rng.uniform(-math.pi, math.pi))
        c, s = cos_sin(psi)
        np.testing.assert_allclose(rate_rotation(c, s), rotation_matrix(0.0, 0.0, psi)[:2, :2],
                                   rtol=0, atol=1e-15)
        x = rng.normal(size=NX)
        want = x.copy()
        rotate_state(want, c, s)
        np.testing.assert_allclose(state_rotation(c, s) @ x, want, rtol=0, atol=1e-15)


def _lagged_observer(params: QuadrotorParams) -> tuple[BiasObserver, float]:
    A, B, G_a, G_al, lag = observer_matrices(params, DT)
    assert lag is not None
    obs = BiasObserver(A, B, G_a, G_al, vehicle_tuning(params, DT), True, lag,
                       ixy=params.Ix / params.Iy)
    return obs, lag[2]


@pytest.mark.parametrize("params", [PRM, vehicles.get("hummingbird")], ids=["half", "hb"])
def test_lagged_torques_turn_with_the_heading_as_torques(params: QuadrotorParams) -> None:
    """A heading-frame torque command goes into the motor lag at yaw ψ₀; the vehicle then
    turns to ψ₁. The lagged torque the observer carries must be, in the new heading frame,
    the torque of the same body angular acceleration (the lag decays by ``a`` per sample)."""
    obs, a = _lagged_observer(params)
    psi0, psi1 = 0.4, 1.9
    cmd = np.array([0.0, 2e-3, -3e-3, 0.0])  # heading-frame command at ψ₀ [N, N·m]
    y = np.zeros(NX)
    y[PSI] = psi0
    obs.update(y, np.zeros(4), psi0)  # initialises
    obs.update(y, cmd, psi0)  # the command enters the lag: (1 − a) cmd, no turn
    np.testing.assert_allclose(obs.applied_input, (1 - a) * cmd, rtol=1e-15)
    y[PSI] = psi1
    obs.update(y, np.zeros(4), psi1)  # the lag decays by a, the frame turns to ψ₁
    held = a * (1 - a) * cmd[[TAUX, TAUY]]  # heading frame at ψ₀
    body = _body_from_heading(params, psi0, held)
    want = _heading_from_accel(params, psi1, _body_accel(params, psi1, *body))
    got = obs.applied_input[[TAUX, TAUY]]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-18)
    # the test can tell: a plain rotation (inertias ignored) is off for Ix ≠ Iy
    plain = rate_rotation(*cos_sin(psi1 - psi0)) @ held
    gap = float(np.abs(plain - want).max() / np.abs(want).max())
    assert gap > (0.1 if params is PRM else 1e-3), gap


def test_a_rounding_level_yaw_leaves_the_observer_unturned() -> None:
    """The observer's heading rotation snaps a rounding-level yaw (|sin ψ| < 1e-12) to none,
    as the MPC's does: at headings ±1e-14 it computes bit for bit what it computes at 0."""
    obs0, _ = _lagged_observer(PRM)
    obs1, _ = _lagged_observer(PRM)
    rng = np.random.default_rng(8)
    for k in range(30):
        y = rng.normal(scale=1e-3, size=NX)
        u = rng.normal(scale=1e-3, size=4)
        psi = 1e-14 * (-1) ** k
        assert np.array_equal(obs0.update(y, u, 0.0), obs1.update(y, u, psi))
        assert np.array_equal(obs0.applied_input, obs1.applied_input)
        assert np.array_equal(obs0.P, obs1.P)
        assert np.array_equal(obs0.state_disturbance(0.0), obs1.state_disturbance(psi))


def test_observer_reads_the_inertia_ratio_from_its_model() -> None:
    """Without ``ixy`` the observer takes Ix/Iy from the hover model's torque columns."""
    A, B, G_a, G_al, lag = observer_matrices(PRM, DT)
    obs = BiasObserver(A, B, G_a, G_al, vehicle_tuning(PRM, DT), True, lag)
    assert obs.ixy == pytest.approx(PRM.Ix / PRM.Iy, rel=1e-12)
    with pytest.raises(ValueError, match="ixy"):
        BiasObserver(A, B, G_a, G_al, vehicle_tuning(PRM, DT), True, lag, ixy=-1.0)
