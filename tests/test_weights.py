"""Default weights that scale with the vehicle: Bryson's rule, the bandwidth cap, scaled DARE."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc import QuadrotorParams, vehicles
from quadmpc.constraints import vehicle_input_box, vehicle_state_box
from quadmpc.control.lqr import dlqr
from quadmpc.control.weights import (
    Weights,
    bryson_weights,
    characteristic_values,
    closed_loop_poles,
    paper_weights,
    scaled_dlqr,
    vehicle_weights,
)
from quadmpc.linear import Scaling, subsystems

# the documented band (docs/parameters.md, "Default weights") at Ts = 0.02 s
BAND_TRANSLATION_SLOWEST = (3.0, 6.0)  # rad/s, slowest pole of x, y, z
BAND_FASTEST = 10.0  # rad/s, every pole
BAND_YAW = (1.5, 6.0)  # rad/s
DAMPING_MIN = 0.6


def _wn_zeta(poles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    wn = np.abs(poles)
    return wn, -poles.real / wn


@pytest.mark.parametrize("name", vehicles.names())
def test_lqr_poles_of_every_preset_lie_in_the_documented_band(name: str) -> None:
    prm = vehicles.get(name)
    poles = closed_loop_poles(prm, 0.02, vehicle_weights(prm, 0.02))
    for sub in ("x", "y", "z"):
        wn, zeta = _wn_zeta(poles[sub])
        assert BAND_TRANSLATION_SLOWEST[0] <= wn.min() <= BAND_TRANSLATION_SLOWEST[1], sub
        assert wn.max() <= BAND_FASTEST and zeta.min() >= DAMPING_MIN, sub
    wn, zeta = _wn_zeta(poles["yaw"])
    assert BAND_YAW[0] <= wn.min() and wn.max() <= BAND_YAW[1] and zeta.min() >= DAMPING_MIN


def test_a_30_g_and_a_1_kg_vehicle_get_comparable_loops() -> None:
    slow = {}
    for name in ("crazyflie2", "bresciani"):
        prm = vehicles.get(name)
        poles = closed_loop_poles(prm, 0.02, vehicle_weights(prm, 0.02))
        slow[name] = [np.abs(poles[s]).min() for s in ("x", "y", "z")]
    ratio = np.array(slow["crazyflie2"]) / np.array(slow["bresciani"])
    assert np.all((ratio > 0.8) & (ratio < 1.25))


def test_paper_weights_fall_outside_the_band_on_the_crazyflie() -> None:
    prm = vehicles.get("crazyflie2")
    poles = closed_loop_poles(prm, 0.02, paper_weights())
    assert max(np.abs(p).max() for p in poles.values()) > 10 * BAND_FASTEST
    assert all(np.array_equal(q, np.eye(q.shape[0])) for q in paper_weights().Q.values())


@pytest.mark.parametrize("name", vehicles.names())
def test_bandwidth_cap_holds_and_is_tight_where_it_binds(name: str) -> None:
    prm = vehicles.get(name)
    for dt in (0.02, 0.05):
        w = vehicle_weights(prm, dt)
        cap = 1.0 / (2.0 * ((prm.motor_tau or 0.0) + dt))
        base = bryson_weights(*characteristic_values(prm))
        for sub, poles in closed_loop_poles(prm, dt, w).items():
            fastest = np.abs(poles).max()
            assert fastest <= cap * (1 + 1e-6)
            np.testing.assert_array_equal(w.Q[sub], base.Q[sub])  # only R is raised
            if w.R[sub][0, 0] > base.R[sub][0, 0]:
                assert fastest == pytest.approx(cap, rel=1e-5)
    with pytest.raises(ValueError, match="max_bandwidth must be a positive"):
        vehicle_weights(prm, 0.02, max_bandwidth=0.0)


def test_bryson_rule_is_one_over_the_squares() -> None:
    prm = QuadrotorParams()
    xc, uc = characteristic_values(prm, length=0.5, heading=0.25)
    sb = vehicle_state_box(prm)
    ub = vehicle_input_box(prm)
    assert xc[9] == xc[10] == xc[11] == 0.5 and xc[2] == 0.25
    assert xc[0] == sb.upper[0] and xc[6] == 5.0
    np.testing.assert_array_equal(uc, np.minimum(-ub.lower, ub.upper))
    w = bryson_weights(xc, uc)
    np.testing.assert_allclose(np.diag(w.Q["x"]), 1 / xc[[1, 4, 6, 9]] ** 2)  # (θ, q, vx, x)
    assert w.R["z"][0, 0] == pytest.approx(1 / uc[0] ** 2)
    Q, R = w.full()
    np.testing.assert_allclose(np.diag(Q), 1 / xc**2)
    np.testing.assert_allclose(np.diag(R), 1 / uc**2)
    with pytest.raises(ValueError, match="length must be a positive"):
        characteristic_values(prm, length=-1.0)
    with pytest.raises(ValueError, match="x_char must have 12"):
        bryson_weights(xc[:4], uc)


def test_weights_validation() -> None:
    good = paper_weights()
    with pytest.raises(ValueError, match=r"Weights\.Q must be a dict with the keys"):
        Weights({"x": np.eye(4)}, good.R)
    with pytest.raises(ValueError, match="R must be positive definite"):
        Weights(good.Q, {**good.R, "z": np.zeros((1, 1))})


def test_crazyflie_scaled_dare_matches_the_unscaled_one() -> None:
    prm = vehicles.get("crazyflie2")
    w = vehicle_weights(prm, 0.02)
    xc, uc = characteristic_values(prm)
    for name, sub in subsystems(prm, 0.02).items():
        A, B = sub.system.A, sub.system.B
        sc = Scaling.from_bounds(xc[list(sub.state_indices)], uc[[sub.input_index]])
        Ks, Ps = scaled_dlqr(A, B, w.Q[name], w.R[name], sc)
        K, P = dlqr(A, B, w.Q[name], w.R[name])
        np.testing.assert_allclose(Ks, K, rtol=1e-7)
        np.testing.assert_allclose(Ps, P, rtol=1e-7)
        # and the scaled problem is the better conditioned one
        _, Bs = sc.system(A, B)
        assert np.abs(Bs).max() < np.abs(B).max()
