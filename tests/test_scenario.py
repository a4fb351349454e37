"""Scenario files and validated configuration: every bad value names its field."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadmpc.config.overrides import apply_overrides, parse_value
from quadmpc.config.reader import Section
from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import build_controller
from quadmpc.experiments.scenario import builtin_scenarios, load_scenario, run_scenario
from quadmpc.references import Circle, Helix, Hover
from quadmpc.vehicles.params import QuadrotorParams


def test_builtin_scenarios_are_the_design_defaults() -> None:
    assert {"hover", "circle", "helix"} <= set(builtin_scenarios())
    h = load_scenario("hover")
    assert (h.duration, h.dt, h.substeps) == (20.0, 0.05, 5)
    assert h.x0[0] == pytest.approx(math.radians(40.0))
    assert isinstance(h.reference, Hover) and h.reference.position == (0.0, 0.0, -4.0)
    assert h.params == QuadrotorParams()
    c = load_scenario("circle")
    assert isinstance(c.reference, Circle) and (c.reference.radius, c.reference.omega) == (1, 0.5)
    hx = load_scenario("helix")
    assert isinstance(hx.reference, Helix) and hx.reference.climb_rate == -0.1


def test_overrides_and_aliases() -> None:
    s = load_scenario("circle", {"duration": 2.0, "controller": "lqr",
                                 "reference.radius": 2.0, "controller.lqr.q_scale": 3.0})
    assert s.duration == 2.0 and s.controller == "lqr"
    assert isinstance(s.reference, Circle) and s.reference.radius == 2.0
    assert s.controller_options == {"q_scale": 3.0}
    data = apply_overrides({"a": {"b": 1}}, {"a.c": 2, "horizon": 5})
    assert data == {"a": {"b": 1, "c": 2}, "controller": {"mpc": {"horizon": 5}}}
    with pytest.raises(ConfigError, match=r"b is not a table"):
        apply_overrides({"a": {"b": 1}}, {"a.b.c": 2})
    assert parse_value("20") == 20 and parse_value("true") is True
    assert parse_value("[1, 2]") == [1, 2] and parse_value("paper") == "paper"


@pytest.mark.parametrize(
    ("override", "msg"),
    [
        ({"duration": -1.0}, r"duration must be a finite number in \(0.0, 3600.0\]"),
        ({"dt": float("nan")}, r"dt must be a finite number in \[0.0001, 1.0\], got nan"),
        ({"dt": 30.0, "duration": 10.0},
         r"dt must be a finite number in \[0.0001, 1.0\], got 30.0"),
        ({"substeps": 2.5}, r"substeps must be an integer"),
        ({"params.m": 0.0}, r"params.m must be > 0"),
        ({"params.mass": 1.0}, r"unknown key\(s\) params.mass"),
        ({"plant.model": "quantum"}, r"plant.model must be one of"),
        ({"initial.position": [1.0, 2.0]}, r"initial.position must have 3 entries"),
        ({"initial.attitude_deg": [95.0, 0.0, 0.0]}, r"initial.attitude_deg: roll and pitch"),
        ({"reference.kind": "spiral"}, r"reference.kind must be one of"),
        ({"reference.yaw_deg": "north"}, r"reference.yaw_deg must be a number"),
        ({"reference.radius": 2.0}, r"unknown key\(s\) reference.radius"),
        ({"controller.kind": "magic"}, r"controller.kind must be one of"),
        ({"colour": "red"}, r"unknown key\(s\) colour"),
        ({"controller.lqr.q_scale": -1.0}, r"controller.lqr.q_scale must be >= 0"),
        ({"controller.lqr.gain": 1.0}, r"unknown key\(s\) controller.lqr.gain"),
    ],
)
def test_bad_values_are_config_errors_naming_the_field(override: dict, msg: str) -> None:
    with pytest.raises(ConfigError, match=msg):
        s = load_scenario("hover", {"controller.kind": "lqr", **override})
        s.build_controller()


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no scenario named"):
        load_scenario(str(tmp_path / "nope.toml"))
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = [\n")
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ConfigError, match="is a directory"):
        load_scenario(tmp_path)


def test_scenario_file_round_trip_and_run(tmp_path: Path) -> None:
    f = tmp_path / "mine.toml"
    f.write_text('name = "mine"\nduration = 1.0\n[reference]\nkind = "figure_eight"\n'
                 'amplitude = 0.5\n[controller]\nkind = "lqr"\n[controller.lqr]\n'
                 'structure = "full"\n')
    s = load_scenario(f)
    res = run_scenario(s)
    assert res.exit_reason.value == "completed" and res.t[-1] == pytest.approx(1.0)
    assert res.metadata["scenario"] == "mine" and res.metadata["controller"] == "lqr"


def test_linear_plant_and_motor_lag_from_a_scenario() -> None:
    s = load_scenario("hover", {"controller": "lqr", "duration": 1.0, "plant.model": "linear"})
    assert run_scenario(s).metadata["plant_model"] == "linear"
    s = load_scenario("hover", {"controller": "lqr", "duration": 1.0, "plant.motor_tau": 0.02})
    assert s.motor_tau == 0.02 and run_scenario(s).rotor_speeds is not None


def test_section_reader() -> None:
    sec = Section({"a": 1, "v": [1, 2, 3], "s": 2.0, "b": True}, "top")
    assert sec.number("a", positive=True) == 1.0
    assert sec.vector("v", 3) == [1.0, 2.0, 3.0]
    assert sec.scalar_or_vector("s", 2) == [2.0, 2.0]
    assert sec.boolean("b") is True
    assert sec.integer("missing", 7) == 7
    sec.finish()
    with pytest.raises(ConfigError, match=r"top\.x is required"):
        Section({}, "top").number("x")
    with pytest.raises(ConfigError, match="top must be a table"):
        Section([1, 2], "top")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"top.v\[1\] must be finite"):
        Section({"v": [1.0, math.inf]}, "top").vector("v", 2)


def test_factory_names_the_table_and_rejects_unknown_kinds() -> None:
    with pytest.raises(ConfigError, match="controller must be one of"):
        build_controller("fuzzy", {}, QuadrotorParams(), 0.05)
    with pytest.raises(ConfigError, match=r"controller\.lqr\.structure must be one of"):
        build_controller("lqr", {"structure": "weird"}, QuadrotorParams(), 0.05)
    ctrl = build_controller("lqr", {"input_bounds": "none"}, QuadrotorParams(), 0.05)
    assert np.all(np.isfinite(ctrl.step(0.0, np.zeros(12), Hover())))
