"""Run metrics on closed-form responses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.constraints import Box
from quadmpc.sim.metrics import compute_metrics, settling_time_and_overshoot


def test_first_order_response_settles_at_ln50_over_a() -> None:
    a = 2.0
    t = np.linspace(0.0, 10.0, 100_001)
    y = 3.0 * (1.0 - np.exp(-a * t))
    ts, os_ = settling_time_and_overshoot(t, y, 3.0)
    assert ts == pytest.approx(math.log(50.0) / a, abs=2e-4)  # |e^{-a t}| ≤ 2 %
    assert os_ == 0.0


def test_second_order_overshoot_is_the_closed_form() -> None:
    zeta, wn = 0.3, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 30.0, 300_001)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2)
                                      * np.sin(wd * t))
    ts, os_ = settling_time_and_overshoot(t, y, 1.0)
    assert os_ == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6)
    # the envelope bound e^{-ζωn t}/sqrt(1-ζ²) ≤ 2 % gives an upper bound on the settling time
    bound = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    assert ts is not None and 0.8 * bound < ts <= bound


def test_downward_step_and_never_settling() -> None:
    t = np.linspace(0, 5, 501)
    y = -4.0 * (1 - np.exp(-3 * t))  # NED climb to z = -4
    ts, os_ = settling_time_and_overshoot(t, y, -4.0)
    assert ts == pytest.approx(math.log(50) / 3, abs=0.01) and os_ == 0.0
    ts, _ = settling_time_and_overshoot(t, np.sin(t), 1.0)
    assert ts is None
    assert settling_time_and_overshoot(t, np.full_like(t, 2.0), 2.0) == (0.0, 0.0)


def test_response_starting_on_target_uses_the_absolute_band() -> None:
    """The hover test's x/y axes start on target, get knocked off, and return."""
    t = np.linspace(0, 10, 10_001)
    y = 0.5 * t * np.exp(-t)  # peaks at 0.18 m at t = 1, back within 1 cm after t ≈ 5.7
    ts, os_ = settling_time_and_overshoot(t, y, 0.0)
    t_exact = t[np.flatnonzero(np.abs(y) > 0.01)[-1] + 1]
    assert ts == pytest.approx(t_exact) and 5.0 < t_exact < 6.5
    assert os_ == 0.0
    ts, _ = settling_time_and_overshoot(t, y, 0.0, abs_band=0.2)
    assert ts == 0.0


def test_compute_metrics_closed_forms() -> None:
    n = 100
    t = np.linspace(0.0, 1.0, n + 1)
    x = np.zeros((n + 1, 12))
    x[:, 9] = 0.3  # constant 0.3 m error in x
    x[:, 11] = np.where(np.arange(n + 1) % 2 == 0, 0.1, -0.1)  # ±0.1 m in z
    ref = np.zeros((n + 1, 3))
    u_hover = np.array([9.81, 0.0, 0.0, 0.0])
    u = np.tile(u_hover + np.array([2.0, 0.0, 0.0, 0.0]), (n, 1))
    box = Box(-np.full(4, 1.0), np.full(4, 1.0))
    m = compute_metrics(t, x, ref, u, u_hover, input_box=box)
    assert m["rmse"]["x"] == pytest.approx(0.3) and m["rmse"]["y"] == 0.0
    assert m["rmse"]["z"] == pytest.approx(0.1)
    assert m["rmse"]["xyz"] == pytest.approx(math.sqrt(0.09 + 0.01))
    assert m["max_error"]["x"] == pytest.approx(0.3)
    assert m["control_effort"] == pytest.approx(4.0 * 1.0)  # ∫ 2² dt over 1 s
    assert m["violations"] == {"state_samples": 0, "input_samples": n}
    m = compute_metrics(t, x, ref, u, u_hover, step_targets=np.array([0.0, 0.0, 0.0]))
    assert set(m["settling_time"]) == {"x", "y", "z"}


def test_rmse_steady_averages_the_samples_from_5_s_on() -> None:
    import numpy as _np

    from quadmpc.sim.metrics import compute_metrics as _cm

    t = _np.arange(0.0, 10.01, 0.5)
    x = _np.zeros((t.size, 12))
    x[:, 9] = _np.where(t < 5.0, 3.0, 0.2)  # large transient, then a 0.2 m x offset
    x[:, 11] = _np.where(t < 5.0, 0.0, -0.1)
    m = _cm(t, x, _np.zeros((t.size, 3)), _np.zeros((t.size - 1, 4)), _np.zeros(4))
    assert m["rmse_steady"]["x"] == pytest.approx(0.2, abs=1e-15)
    assert m["rmse_steady"]["y"] == 0.0 and m["rmse_steady"]["z"] == pytest.approx(0.1)
    assert m["rmse_steady"]["xyz"] == pytest.approx(_np.hypot(0.2, 0.1))
    assert m["rmse"]["x"] > 1.0
    short = _cm(t[:9], x[:9], _np.zeros((9, 3)), _np.zeros((8, 4)), _np.zeros(4))
    assert short["rmse_steady"] is None  # the run ends at 4 s
