"""The offset-free MPC's estimator sees the thrust as the hover model does: with the tilt
feed-forward on (every vehicle but the paper's), the applied thrust is divided by
``cos φ cos θ``, and the estimator must not read that division as a downward force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc import Circle, QuadrotorParams, simulate, vehicles
from quadmpc.control.mpc import DecoupledMPC, OffsetFreeMPC
from quadmpc.control.mpc.observer_model import hover_model_input
from quadmpc.vehicles.model import PHI, POS, THETA, VEL
from quadmpc.vehicles.plant import Actuators, Plant


def test_hover_model_input_is_the_vertical_part_of_the_thrust() -> None:
    u = np.array([0.4, 1e-3, -2e-3, 3e-4])
    x = np.zeros(12)
    x[PHI], x[THETA] = 0.3, -0.2
    um = hover_model_input(u, x, True)
    assert um[0] == pytest.approx(0.4 * math.cos(0.3) * math.cos(-0.2), rel=1e-15)
    np.testing.assert_array_equal(um[1:], u[1:])
    off = hover_model_input(u, x, False)
    np.testing.assert_array_equal(off, u)
    assert off is not u  # a copy: the caller's input is not changed
    np.testing.assert_array_equal(hover_model_input(u, np.zeros(12), True), u)


def test_paper_vehicle_has_no_tilt_feed_forward() -> None:
    """The paper's vehicle flies without the feed-forward: its estimator input is unchanged
    (its pinned results stay bit for bit)."""
    assert not DecoupledMPC(QuadrotorParams(), 0.05).tilt_feedforward


@pytest.mark.parametrize("name", ["crazyflie2", "hummingbird"])
def test_fast_circle_is_not_read_as_a_vertical_force(name: str) -> None:
    """No disturbance, a 1 m circle at 2 rad/s (≈ 22° of tilt): the vertical force estimate
    stays near zero. Fed the divided thrust, the estimator learnt ≈ 0.8 m/s² downward
    (the feed-forward's ``T (1 − cos φ cos θ) / m``) and the MPC pushed against it."""
    p = vehicles.get(name)
    ref = Circle(radius=1.0, omega=2.0)
    s = ref.sample(0.0)
    x0 = np.zeros(12)
    x0[POS], x0[VEL] = s.position, s.velocity
    ctrl = OffsetFreeMPC(DecoupledMPC(p, 0.02))
    assert ctrl.mpc.tilt_feedforward
    res = simulate(Plant(p, Actuators(motor_tau=p.motor_tau)), ctrl, ref, x0, 3.0)
    assert res.exit_reason.value == "completed"  # type: ignore[attr-defined]
    assert abs(ctrl.force_estimate[2]) < 0.2
