"""Rotor-feasible commands with roll/pitch priority (quadmpc.vehicles.allocation)."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc import vehicles
from quadmpc.vehicles.allocation import prioritized_command, rotor_feasible
from quadmpc.vehicles.model import Quadrotor


def _vehicle(name: str) -> tuple[np.ndarray, float, float, np.ndarray]:
    prm = vehicles.get(name)
    quad = Quadrotor(prm)
    return quad.mixing_inverse, prm.omega_min**2, prm.omega_max**2, quad.hover_input()


@pytest.mark.parametrize("name", vehicles.names())
def test_a_feasible_command_is_returned_unchanged(name: str) -> None:
    minv, lo, hi, ubar = _vehicle(name)
    rng = np.random.default_rng(4)
    for _ in range(200):
        u = ubar * (1 + rng.uniform(-0.2, 0.2, 4)) + rng.uniform(-1, 1, 4) * 1e-3 * ubar[0]
        if rotor_feasible(u, minv, lo, hi):
            np.testing.assert_array_equal(prioritized_command(u, minv, lo, hi), u)


@pytest.mark.parametrize("name", vehicles.names())
def test_every_result_is_feasible_and_keeps_roll_pitch_when_some_thrust_allows(name: str
                                                                               ) -> None:
    minv, lo, hi, _ = _vehicle(name)
    mix = np.linalg.inv(minv)
    rng = np.random.default_rng(5)
    kept = 0
    for _ in range(500):
        w = rng.uniform(-0.5 * hi, 1.5 * hi, 4)  # rotor demands in and far outside the range
        u = mix @ w
        out = prioritized_command(u, minv, lo, hi)
        assert rotor_feasible(out, minv, lo, hi, tol=1e-9)
        # roll/pitch kept exactly when they fit some thrust: test by solving for that thrust
        r = minv[:, 1:3] @ u[1:3]
        a = minv[:, 0]
        if np.max((lo - r) / a) <= np.min((hi - r) / a):
            np.testing.assert_allclose(out[1:3], u[1:3], rtol=0, atol=0)
            kept += 1
        else:
            k = out[1] / u[1] if u[1] != 0 else out[2] / u[2]
            assert 0.0 <= k < 1.0
            np.testing.assert_allclose(out[1:3], k * u[1:3], rtol=1e-12)
        # yaw only shrinks, never changes sign
        if u[3] != 0.0:
            assert 0.0 <= out[3] / u[3] <= 1.0
    assert kept > 50


def test_full_thrust_with_a_roll_torque_gives_up_thrust_not_torque() -> None:
    minv, lo, hi, ubar = _vehicle("crazyflie2")
    mix = np.linalg.inv(minv)
    full = mix @ np.full(4, hi)  # every rotor at its top speed
    u = full + np.array([0.0, 0.5 * ubar[0] * 0.01, 0.0, 0.0])
    out = prioritized_command(u, minv, lo, hi)
    assert out[1] == u[1] and out[0] < full[0]
    naive = mix @ np.clip(minv @ u, lo, hi)  # what the rotors' own clip leaves
    assert abs(naive[1]) < abs(out[1])


def test_bad_shapes_and_ranges_are_refused() -> None:
    minv, lo, hi, ubar = _vehicle("bresciani")
    with pytest.raises(ValueError, match="shape"):
        prioritized_command(ubar[:3], minv, lo, hi)
    with pytest.raises(ValueError, match="w_min < w_max"):
        prioritized_command(ubar, minv, hi, lo)
