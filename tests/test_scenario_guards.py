"""Run-time guards from the scenario's ``[controller]`` table (measurement guard on by default,
solver deadline), their counts in the metrics; unused controller tables validated."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from quadmpc.cli import main
from quadmpc.config import FieldError, GuardSettings
from quadmpc.control.deadline import DeadlineGuard
from quadmpc.control.faults import MeasurementGuard
from quadmpc.control.measurement import MeasurementLostError
from quadmpc.experiments.scenario import load_scenario, run_scenario

CIRCLE_2S = {"duration": 2.0}


def _dropout(start: int, steps: int, dt: float = 0.05,
             value: float = np.nan) -> Callable[[float, Any, Any], Any]:
    """A sensor that reports ``value`` in x for ``steps`` samples from sample ``start``."""
    def meas(t: float, x: Any, rng: Any) -> Any:
        k = round(t / dt)
        if start <= k < start + steps:
            x = x.copy()
            x[9] = value
        return x

    return meas


@pytest.mark.parametrize("kind", ["mpc", "lqr", "pid"])
@pytest.mark.parametrize("steps", [1, 5, 20])
def test_dropouts_are_survived_by_default(kind: str, steps: int) -> None:
    sc = load_scenario("circle", {**CIRCLE_2S, "controller.kind": kind})
    assert sc.guards == GuardSettings()  # on by default
    res = run_scenario(sc, measurement=_dropout(10, steps))
    assert res.exit_reason.value == "completed"
    counts = res.metrics["measurement_guard"]
    assert counts["replaced"] == steps and counts["non_finite"] == steps
    clean = run_scenario(load_scenario("circle", {**CIRCLE_2S, "controller.kind": kind}))
    # a prediction-fed controller keeps tracking: the RMSE moves by little
    assert abs(res.metrics["rmse"]["x"] - clean.metrics["rmse"]["x"]) < 0.02


def test_guard_is_transparent_when_every_measurement_is_plausible() -> None:
    on = run_scenario(load_scenario("circle", CIRCLE_2S))
    off = run_scenario(load_scenario("circle", {**CIRCLE_2S,
                                                "controller.measurement_guard": False}))
    assert np.array_equal(on.x, off.x) and np.array_equal(on.u_cmd, off.u_cmd)
    assert on.metrics["measurement_guard"]["replaced"] == 0
    assert "measurement_guard" not in off.metrics


def test_without_the_guard_a_nan_still_aborts() -> None:
    sc = load_scenario("circle", {**CIRCLE_2S, "controller.measurement_guard": False})
    with pytest.raises(ValueError):
        run_scenario(sc, measurement=_dropout(10, 1))


def test_sensor_lost_beyond_the_hold_bound() -> None:
    sc = load_scenario("circle", {**CIRCLE_2S, "controller.max_hold_steps": 3})
    with pytest.raises(MeasurementLostError, match="refusing to fly blind"):
        run_scenario(sc, measurement=_dropout(10, 5))
    hover = load_scenario("circle", {**CIRCLE_2S, "controller.max_hold_steps": 3,
                                     "controller.on_sensor_lost": "hover"})
    res = run_scenario(hover, measurement=_dropout(10, 5))
    assert res.exit_reason.value == "completed"
    assert res.metrics["measurement_guard"]["hover"] == 2
    assert res.metrics["measurement_guard"]["replaced"] == 3
    stop = load_scenario("circle", {**CIRCLE_2S, "controller.max_hold_steps": 3,
                                    "controller.on_sensor_lost": "stop"})
    res = run_scenario(stop, measurement=_dropout(10, 5))
    # steps 10-12 predicted, step 13 is the fourth unusable one: the run ends before it
    assert res.exit_reason.value == "sensor_lost"
    assert len(res.t) == 14 and res.u_cmd.shape == (13, 4)
    assert np.isfinite(res.x).all()
    assert res.metrics["measurement_guard"]["replaced"] == 3
    # the stop keywords of simulate still reach the run alongside it
    tilted = run_scenario(stop, measurement=_dropout(10, 5), tilt_limit=1e-3)
    assert tilted.exit_reason.value == "tilt_limit"


def test_stop_on_sensor_lost_is_checked() -> None:
    from quadmpc.sim import Stop

    assert Stop().on_sensor_lost == "raise"
    with pytest.raises(ValueError, match="on_sensor_lost must be 'raise' or 'stop'"):
        Stop(on_sensor_lost="land")


def test_one_position_outlier_is_replaced() -> None:
    res = run_scenario(load_scenario("circle", CIRCLE_2S),
                       measurement=_dropout(20, 1, value=100.0))
    assert res.exit_reason.value == "completed"
    assert res.metrics["measurement_guard"]["jump"] == 1


def test_deadline_overruns_are_counted() -> None:
    sc = load_scenario("circle", {**CIRCLE_2S, "controller.deadline_s": 1e-9})
    assert not isinstance(sc.build_controller(), DeadlineGuard)  # bare unless asked
    ctrl = sc.build_controller(guarded=True)
    assert isinstance(ctrl, DeadlineGuard) and isinstance(ctrl.controller, MeasurementGuard)
    res = run_scenario(sc, ctrl)
    d = res.metrics["deadline"]
    assert d["overruns"] == d["steps"] == res.metrics["steps"] == 40
    assert d["budget_s"] == 1e-9
    prev = load_scenario("circle", {**CIRCLE_2S, "controller.deadline_s": 1e-9,
                                    "controller.on_overrun": "previous"})
    res2 = run_scenario(prev)  # every step after the first holds the first input: open loop
    assert res2.metrics["fallbacks"] == res2.metrics["steps"] - 1 >= 5
    assert np.all(res2.u_cmd == res2.u_cmd[0])
    relaxed = run_scenario(load_scenario("circle", {**CIRCLE_2S, "controller.deadline_s": 10}))
    assert relaxed.metrics["deadline"]["overruns"] == 0


def test_guard_counts_reach_metrics_json(tmp_path: Path) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text('duration = 1.0\n[controller]\nkind = "lqr"\ndeadline_s = 0.5\n')
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o"), "--no-plot"]) == 0
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["measurement_guard"]["replaced"] == 0
    assert m["deadline"]["steps"] == 20 and m["deadline"]["budget_s"] == 0.5
    assert m["settings"]["guards"]["measurement_guard"] is True


@pytest.mark.parametrize(("key", "value", "msg"), [
    ("controller.measurement_guard", 1, "controller.measurement_guard must be true or false"),
    ("controller.deadline_s", 0.0, "controller.deadline_s must be > 0"),
    ("controller.deadline_s", 1e9, "controller.deadline_s must be <= 10"),
    ("controller.max_hold_steps", -1, "controller.max_hold_steps must be >= 0"),
    ("controller.on_sensor_lost", "pray", "controller.on_sensor_lost must be one of"),
    ("controller.on_overrun", "skip", "controller.on_overrun must be one of"),
])
def test_guard_settings_are_validated(key: str, value: Any, msg: str) -> None:
    with pytest.raises(FieldError, match=msg):
        load_scenario("circle", {key: value})


@pytest.mark.parametrize(("overrides", "field"), [
    ({"controller.kind": "mpc", "controller.pid.bogus": 1}, "controller.pid.bogus"),
    ({"controller.kind": "mpc", "controller.lqr.bogus": 1}, "controller.lqr.bogus"),
    ({"controller.kind": "lqr", "controller.mpc.horizon": 0}, "controller.mpc.horizon"),
    ({"controller.kind": "pid", "controller.lqr.q_scale": -1.0}, "controller.lqr.q_scale"),
    ({"controller.kind": "lqr", "controller.pid.position.kp": float("nan")},
     "controller.pid.position.kp"),
])
def test_unused_controller_tables_are_validated(overrides: dict[str, Any], field: str) -> None:
    with pytest.raises(FieldError) as ei:
        load_scenario("hover", overrides)
    assert ei.value.field == field


def test_offset_free_mpc_survives_a_100_m_outlier() -> None:
    """One 100 m position outlier at t = 2 s used to throw the observer (exit at 86° tilt)."""
    outlier = _dropout(40, 1, value=np.nan)

    def meas(t: float, x: Any, rng: Any) -> Any:
        y = outlier(t, x, rng)
        if not np.isfinite(y[9]):
            y[9] = x[9] + 100.0
        return y

    on = load_scenario("circle", {"controller.mpc.offset_free": True})
    res = run_scenario(on, measurement=meas)
    assert res.exit_reason.value == "completed"
    assert res.metrics["measurement_guard"]["jump"] == 1
    assert res.metrics["rmse"]["xyz"] < 0.05
    # without the guard, the observer's own innovation gate survives it too
    off = load_scenario("circle", {"controller.mpc.offset_free": True,
                                   "controller.measurement_guard": False})
    assert run_scenario(off, measurement=meas).exit_reason.value == "completed"
