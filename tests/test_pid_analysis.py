"""Linear closed-loop analysis of the cascaded PID: closed forms and the Table III finding."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.control.pid_analysis import closed_loop_matrix, continuous_poles, spectral_radius
from quadmpc.pid_gains import LoopGains, PIDSettings, preset_gains


def _sorted(p: np.ndarray) -> np.ndarray:
    return np.sort_complex(np.asarray(p, complex))


def test_z_axis_poles_approach_the_continuous_pid_polynomial() -> None:
    # z̈ = KP e + KI ∫e − KD ż  ⇒  s³ + KD s² + KP s + KI = 0 (Table III: 15/3/3)
    poles = continuous_poles(PIDSettings(), dt=1e-3, axis="z")
    exact = np.roots([1.0, 3.0, 15.0, 3.0])
    np.testing.assert_allclose(_sorted(poles), _sorted(exact), rtol=5e-3, atol=5e-3)


def test_cascade_angle_row_is_a_second_order_loop_with_zeta_0707() -> None:
    # position loop off: θ̈ = KD (KP e − q) ⇒ s² + KD s + KD KP = s² + 10 s + 50
    s = PIDSettings(position=LoopGains(0.0, 0.0, 0.0, 3, "position"))
    F = closed_loop_matrix(s, dt=1e-3, axis="x")
    assert F.shape == (4, 4)  # unused integrators are dropped
    poles = continuous_poles(s, dt=1e-3, axis="x")
    att = poles[np.abs(poles) > 1.0]
    np.testing.assert_allclose(_sorted(att), _sorted(np.roots([1.0, 10.0, 50.0])), rtol=5e-3)
    assert np.abs(att) == pytest.approx(np.sqrt(50.0), rel=5e-3)


def test_table_iii_xy_cascade_is_unstable_and_tuned_preset_is_stable() -> None:
    assert spectral_radius(PIDSettings(), axis="x") > 1.02       # 20 Hz
    assert spectral_radius(PIDSettings(), dt=1e-3, axis="x") > 1.0  # and in continuous time
    assert spectral_radius(PIDSettings(), axis="z") < 1.0
    assert spectral_radius(PIDSettings(angle_form="parallel"), axis="x") > 1.0
    p, a, m = preset_gains("tuned")
    tuned = PIDSettings(p, a, m)
    for axis in ("x", "z"):
        assert spectral_radius(tuned, axis=axis) < 1.0
        poles = continuous_poles(tuned, axis=axis)
        assert np.min(-poles.real / np.abs(poles)) > 0.7   # well damped


def test_bad_axis_and_dt() -> None:
    with pytest.raises(ValueError, match="axis"):
        closed_loop_matrix(axis="yaw")
    with pytest.raises(ValueError, match="dt"):
        closed_loop_matrix(dt=-1.0)
