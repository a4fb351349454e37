"""Target selector (eqs 28-33) and the preview (flat-output) targets."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.constraints import table_i_input_box, table_i_state_box
from quadmpc.control.target import FlatTargets, TargetSelector
from quadmpc.linear import subsystems
from quadmpc.references import Circle
from quadmpc.vehicles.model import PHI, THETA, VX, X, Y, Z
from quadmpc.vehicles.params import QuadrotorParams

SUBS = subsystems(QuadrotorParams(), 0.05)


def _selector(name: str) -> TargetSelector:
    sub = SUBS[name]
    s = sub.system
    sbox = table_i_state_box().select(sub.state_indices)
    ibox = table_i_input_box().select([sub.input_index])
    return TargetSelector(s.A, s.B, s.C, s.D, sbox, ibox)


@pytest.mark.parametrize("name", ["x", "y", "z", "yaw"])
@pytest.mark.parametrize("r", [0.0, 0.3, -0.7])
def test_reachable_reference_gives_output_r_at_rest(name: str, r: float) -> None:
    sel = _selector(name)
    tgt = sel.select([r])
    sub = SUBS[name]
    assert not tgt.unreachable
    assert tgt.output_error == 0.0
    expected = np.zeros(sub.system.n)
    expected[sub.output_index] = r
    np.testing.assert_allclose(tgt.x, expected, atol=1e-12)  # zero velocity, zero tilt
    np.testing.assert_allclose(tgt.u, 0.0, atol=1e-12)
    A, B = sub.system.A, sub.system.B
    np.testing.assert_allclose(A @ tgt.x + B @ tgt.u, tgt.x, atol=1e-12)  # eq. 30


@pytest.mark.parametrize("name,r,closest", [("x", 7.0, 5.0), ("z", -9.0, -5.0),
                                            ("yaw", 2.0, np.pi / 4)])
def test_unreachable_reference_gives_closest_output(name: str, r: float, closest: float) -> None:
    sel = _selector(name)
    tgt = sel.select([r])
    sub = SUBS[name]
    assert tgt.unreachable
    assert tgt.x[sub.output_index] == pytest.approx(closest, abs=1e-6)
    assert tgt.output_error == pytest.approx(abs(r - closest), abs=1e-6)
    A, B = sub.system.A, sub.system.B
    np.testing.assert_allclose(A @ tgt.x + B @ tgt.u, tgt.x, atol=1e-8)


def test_disturbance_is_compensated_in_steady_state() -> None:
    sub = SUBS["z"]
    sel = _selector("z")
    d = np.array([0.01, 0.0])  # velocity disturbance per step
    tgt = sel.select([-2.0], d)
    A, B = sub.system.A, sub.system.B
    np.testing.assert_allclose(A @ tgt.x + B @ tgt.u + d, tgt.x, atol=1e-12)
    assert tgt.x[1] == pytest.approx(-2.0)
    assert tgt.u[0] != 0.0


def test_selector_validation() -> None:
    sel = _selector("x")
    with pytest.raises(ValueError, match="reference r has 2 entries"):
        sel.select([1.0, 2.0])
    with pytest.raises(ValueError, match="not finite"):
        sel.select([np.nan])
    with pytest.raises(ValueError, match="disturbance d"):
        sel.select([0.0], [1.0])
    for bad in (np.array([0.0, np.inf, 0.0, 0.0]), np.array([np.nan, 0.0, 0.0, 0.0])):
        with pytest.raises(ValueError, match="disturbance d must be 4 finite"):
            sel.select(np.zeros(1), bad)
    with pytest.raises(ValueError, match="not finite"):
        sel.select(np.array([np.inf]))
    tgt = sel.select(np.array([0.5]), np.zeros(4))  # array and list inputs agree
    np.testing.assert_array_equal(tgt.x, sel.select([0.5], [0.0] * 4).x)


def test_flat_targets_on_a_circle() -> None:
    prm = QuadrotorParams()
    dt, K = 0.05, 21
    ref = Circle(radius=1.0, omega=0.5)
    s = ref.sample(1.0 + dt * np.arange(K))
    xs, us = FlatTargets(prm, dt, K)(s.position, s.velocity, s.acceleration, s.yaw,
                                      s.yaw_rate)
    np.testing.assert_allclose(xs[:, [X, Y, Z]], s.position)
    np.testing.assert_allclose(xs[:, THETA], -s.acceleration[:, 0] / prm.g)
    np.testing.assert_allclose(xs[:, PHI], s.acceleration[:, 1] / prm.g)
    assert np.all(xs[:, VX] == s.velocity[:, 0])
    # pitch rate is the derivative of pitch: compare with the analytic jerk
    t = 1.0 + dt * np.arange(K)
    q_exact = -(0.5**3) * np.sin(0.5 * t) / prm.g  # theta = cos(w t) w^2 / g
    np.testing.assert_allclose(xs[1:-1, 4], q_exact[1:-1], atol=1e-4)
    np.testing.assert_allclose(us[:, 0], 0.0)  # constant altitude: no thrust deviation


def test_flat_targets_hover_are_static() -> None:
    prm = QuadrotorParams()
    K = 5
    pos = np.tile([1.0, 2.0, -3.0], (K, 1))
    z = np.zeros((K, 3))
    xs, us = FlatTargets(prm, 0.05, K)(pos, z, z, np.zeros(K), np.zeros(K))
    assert np.all(us == 0)
    np.testing.assert_allclose(xs[:, [X, Y, Z]], pos)
    assert np.count_nonzero(xs) == 3 * K
