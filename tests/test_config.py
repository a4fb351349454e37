"""The configuration layer: typed settings, eager validation, overrides, plug-ins, and the
outputs that must not change when controllers are built from settings."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from conftest import DT, PRM
from quadmpc.cli import error_message, main
from quadmpc.config import (
    DEFAULT_PID_PRESET,
    FieldError,
    LQRSettings,
    MonteCarloSettings,
    MPCSettings,
    ObserverSettings,
    PlantSettings,
    VehicleSettings,
    parse_overrides,
)
from quadmpc.control.lqr import LQRController
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.control.pid import CascadedPID
from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import build_controller, controller_settings
from quadmpc.experiments.scenario import load_scenario, run_scenario
from quadmpc.experiments.tasks import RunSpec, run_spec, validate_specs
from quadmpc.pid_gains import PRESETS
from quadmpc.references import Circle

# RMSEs [m] of 20 s runs measured before controllers were built from typed settings
# (python pin script over load_scenario/run_scenario); they must be reproduced to
# ``pins.RUN_ATOL`` (measured: ≤ 1e-14 m, the MPC's rebuilt step included).
PINNED = {
    ("circle", "mpc"): {"x": 0.004103283073933835, "y": 0.04586419758841335},
    ("circle", "lqr"): {"x": 0.010555384251312194, "y": 0.041794432820720914},
    ("circle", "pid_table3"): {"x": 1.1842217701519975, "y": 1.1536639343530206},
    ("circle", "pid_tuned"): {"x": 0.0067169921999382974, "y": 0.033861346779947094},
    # the default (bias) observer, measured on the code before the legacy observer was removed
    ("circle", "offset_free"): {"x": 0.004077029440422352, "z": 0.00029565203004038054},
}
CASES = {"mpc": {}, "lqr": {"controller.kind": "lqr"},
         "pid_table3": {"controller.kind": "pid", "controller.pid.preset": "table3"},
         "pid_tuned": {"controller.kind": "pid", "controller.pid.preset": "tuned"},
         "offset_free": {"controller.mpc.offset_free": True}}


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "case"), sorted(PINNED))
def test_pinned_rmse_is_unchanged(scenario: str, case: str) -> None:
    from pins import RUN_ATOL

    r = run_scenario(load_scenario(scenario, CASES[case])).metrics["rmse"]
    for axis, value in PINNED[(scenario, case)].items():
        assert abs(r[axis] - value) <= RUN_ATOL, (axis, r[axis], value)


def test_pid_default_is_the_stable_tuned_preset() -> None:
    assert DEFAULT_PID_PRESET == "tuned"
    s = load_scenario("circle", {"controller.kind": "pid"}).controller_settings
    np.testing.assert_array_equal(s.position.kp, [PRESETS["tuned"]["position"][0]] * 3)
    lib = CascadedPID(PRM, DT).settings  # the class itself keeps Table III
    np.testing.assert_array_equal(lib.position.kp, [PRESETS["table3"]["position"][0]] * 3)


def test_mpc_settings_round_trip_and_defaults() -> None:
    s = MPCSettings.from_dict({})
    assert s == MPCSettings() and MPCSettings.from_dict(s.to_dict()) == s
    off = MPCSettings.from_dict({"offset_free": True, "observer_measurement_std": 0.5})
    assert off.observer == ObserverSettings(measurement_std=0.5)
    assert MPCSettings.from_dict(off.to_dict()) == off
    assert MPCSettings(offset_free=True).observer == ObserverSettings()


@pytest.mark.parametrize(("table", "field", "text"), [
    ({"horizon": 0}, "controller.mpc.horizon", r"an integer in \[1, 200\], got 0"),
    ({"mode": "fast"}, "controller.mpc.mode", "one of"),
    ({"q_scale": 0.0}, "controller.mpc.q_scale", ">= 1e-06"),
    ({"q_scale": 1e-9}, "controller.mpc.q_scale", ">= 1e-06"),
    ({"r_scale": 1e7}, "controller.mpc.r_scale", "<= 1000000"),
    ({"horizn": 5}, "controller.mpc.horizn", "unknown key"),
    ({"observer_state_std": 1.0}, "controller.mpc.observer_state_std", "unknown key"),
    ({"offset_free": True, "observer_measurement_std": -1.0},
     "controller.mpc.observer_measurement_std", "> 0"),
    ({"offset_free": True, "observer_state_std": 1.0}, "controller.mpc.observer_state_std",
     "removed legacy observer"),
    ({"offset_free": True, "observer_kind": "legacy"}, "controller.mpc.observer_kind",
     "removed: use 'bias'"),
])
def test_mpc_settings_errors_name_the_field(table: dict[str, object], field: str,
                                            text: str) -> None:
    with pytest.raises(FieldError, match=text) as e:
        MPCSettings.from_dict(table)
    assert e.value.field == field and field in str(e.value)


def test_direct_construction_is_validated_too() -> None:
    with pytest.raises(ValueError, match="horizon"):
        MPCSettings(horizon=0)
    with pytest.raises(ValueError, match="structure"):
        LQRSettings(structure="weird")
    with pytest.raises(ValueError, match="model"):
        PlantSettings(model="quantum")


@pytest.mark.parametrize(("table", "build"), [
    ({}, lambda: DecoupledMPC(PRM, DT)),
    ({"coupled": True, "horizon": 4, "mode": "paper"},
     lambda: CoupledMPC(PRM, DT, 4, mode="paper")),
    ({"offset_free": True, "horizon": 5}, lambda: OffsetFreeMPC(DecoupledMPC(PRM, DT, 5))),
    ({"terminal": "none", "q_scale": 3.0, "heading_frame": False},
     lambda: DecoupledMPC(PRM, DT, Q=3.0, terminal="none", heading_frame=False))])
def test_mpc_from_settings_matches_the_constructor(table: dict[str, object],
                                                   build: Callable[[], object]) -> None:
    a = build_controller("mpc", table, PRM, DT)
    b = build()
    assert type(a) is type(b)
    ref = Circle(1.0, 0.5)
    x = np.zeros(12)
    x[9] = 0.8
    np.testing.assert_array_equal(a.step(0.0, x, ref), b.step(0.0, x, ref))


def test_factory_builds_each_kind_from_its_settings() -> None:
    assert isinstance(build_controller("mpc", {}, PRM, DT), DecoupledMPC)
    assert isinstance(build_controller("mpc", {"coupled": True, "horizon": 3}, PRM, DT),
                      CoupledMPC)
    assert isinstance(build_controller("mpc", MPCSettings(offset_free=True, horizon=3), PRM,
                                       DT), OffsetFreeMPC)
    lqr = build_controller("lqr", LQRSettings(input_bounds="none"), PRM, DT)
    assert isinstance(lqr, LQRController) and lqr.input_box is None
    with pytest.raises(FieldError, match="controller must be one of"):
        controller_settings("fuzzy", {})


def test_vehicle_and_plant_settings() -> None:
    v = VehicleSettings.from_dict({"preset": "bresciani", "m": 1.2})
    assert v.params.m == 1.2 and v.params.Ix == PRM.Ix and v.preset == "bresciani"
    assert VehicleSettings.from_dict(v.to_dict()) == v
    with pytest.raises(FieldError, match=r"params.preset must be one of") as e:
        VehicleSettings.from_dict({"preset": "nosuchcopter"})
    assert e.value.field == "params.preset"
    assert PlantSettings.from_dict({"motor_tau": 0.0}).motor_tau is None
    assert PlantSettings.from_dict({"motor_tau": 0.02}).motor_tau == 0.02


def test_parse_overrides() -> None:
    assert parse_overrides(["reference.radius=2", "mode=paper", "x=[1, 2]", "b=true"]) == {
        "reference.radius": 2, "mode": "paper", "x": [1, 2], "b": True}
    with pytest.raises(FieldError, match=r"^overrides expects KEY=VALUE") as e:
        parse_overrides(["novalue"])
    assert error_message(e.value, {"overrides": "--set"}).startswith("--set expects")
    with pytest.raises(FieldError):
        parse_overrides(["=3"])


def test_montecarlo_settings_name_fields_and_cli_maps_them(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]
                                                           ) -> None:
    s = MonteCarloSettings.from_dict({"runs": 3, "controllers": "pid,mpc_paper"},
                                     known_controllers=["pid", "mpc_paper"])
    assert s.controllers == ("pid", "mpc_paper") and s.runs == 3
    with pytest.raises(FieldError, match=r"^runs must be an integer in \[1, 1000000\], got 0") as e:
        MonteCarloSettings.from_dict({"runs": 0})
    assert e.value.field == "runs"
    with pytest.raises(FieldError, match="unknown controller"):
        MonteCarloSettings.from_dict({"controllers": "nope"}, known_controllers=["pid"])
    rc = main(["montecarlo", "--runs", "0", "--out", str(tmp_path / "m")])
    assert rc == 2
    assert "error: --runs must be an integer in [1, 1000000], got 0" in capsys.readouterr().err


def test_scenario_validates_controller_options_eagerly() -> None:
    with pytest.raises(ConfigError, match=r"controller.mpc.horizn"):
        load_scenario("circle", {"controller.mpc.horizn": 3})
    sc = load_scenario("circle", {"horizon": 7})
    assert sc.controller_settings == MPCSettings(horizon=7, constraints="table1")
    assert sc.describe()["controller_settings"]["horizon"] == 7


def test_validate_specs_rejects_any_bad_point_before_running() -> None:
    specs = [RunSpec("hover", {"duration": 1.0}), RunSpec("hover", {"horizn": 3}),
             RunSpec("hover", {"controller.lqr.q_scale": -1.0, "controller": "lqr"})]
    with pytest.raises(ConfigError, match="2 of 3 points are invalid"):
        validate_specs(specs)
    with pytest.raises(ValueError, match="seed"):
        RunSpec("hover", seed=-1)


def test_run_spec_records_success_and_failure() -> None:
    ok = run_spec(RunSpec("hover", {"controller": "lqr", "duration": 1.0}, key="a"))
    assert ok.ok and ok.key == "a" and ok.t.shape == (21,) and ok.x.shape == (21, 12)
    short = run_spec(RunSpec("hover", {"controller": "lqr", "duration": 1.0},
                             keep_series=False))
    assert short.metrics["rmse"] == ok.metrics["rmse"] and short.t.size == 0
    bad = run_spec(RunSpec("hover", {"horizn": 1}))
    assert not bad.ok and "horizn" in (bad.error or "")


@pytest.mark.usefixtures("plugin_path")
def test_plugin_controller_flies_in_run_and_sweep(tmp_path: Path) -> None:
    base = {"controller": "example_plugins:make_lqr", "duration": 1.0}
    plug = run_scenario(load_scenario("hover", base)).metrics["rmse"]
    builtin = run_scenario(load_scenario("hover", {"controller": "lqr",
                                                   "duration": 1.0})).metrics["rmse"]
    assert plug == builtin
    rc = main(["run", "hover", "--controller", "example_plugins:make_lqr", "--duration", "1",
               "--set", "controller.plugin.q_scale=2.0", "--no-plot",
               "--out", str(tmp_path / "r")])
    assert rc == 0
    meta = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert meta["settings"]["controller_settings"] == {
        "target": "example_plugins:make_lqr", "options": {"q_scale": 2.0}}
    rc = main(["sweep", "hover", "--controller", "example_plugins:make_lqr", "--set",
               "duration=1", "--param", "controller.plugin.q_scale=1.0,2.0", "--workers", "1",
               "--progress", "off", "--out", str(tmp_path / "s")])
    assert rc == 0
    assert len((tmp_path / "s" / "sweep.csv").read_text().splitlines()) == 3


@pytest.mark.usefixtures("plugin_path")
def test_plugin_errors_are_clear() -> None:
    with pytest.raises(FieldError, match="cannot import module 'nosuchmodule'"):
        load_scenario("hover", {"controller": "nosuchmodule:make"})
    with pytest.raises(FieldError, match="has no attribute"):
        load_scenario("hover", {"controller": "example_plugins:nothing_here"})
    sc = load_scenario("hover", {"controller": "example_plugins:not_a_controller"})
    with pytest.raises(FieldError, match="not a controller"):
        sc.build_controller()
    rec = run_spec(RunSpec("hover", {"controller": "example_plugins:broken",
                                     "duration": 1.0}))
    assert rec.error is not None and "cannot be built" in rec.error


@pytest.mark.usefixtures("plugin_path")
def test_plugin_reference() -> None:
    sc = load_scenario("hover", {"reference": {"kind": "example_plugins:small_circle",
                                               "radius": 0.3}, "controller": "lqr"})
    assert isinstance(sc.reference, Circle) and sc.reference.radius == 0.3
    with pytest.raises(FieldError, match=r"reference plug-in .* failed"):
        load_scenario("hover", {"reference": {"kind": "example_plugins:small_circle",
                                              "bogus": 1}, "controller": "lqr"})


def test_vehicle_preset_in_a_scenario() -> None:
    sc = load_scenario("hover", {"params": {"preset": "bresciani", "m": 1.1},
                                 "controller": "lqr"})
    assert sc.params.m == 1.1 and sc.vehicle is not None and sc.vehicle.preset == "bresciani"
    with pytest.raises(FieldError, match=r"params\.preset must be one of"):
        load_scenario("hover", {"params": {"preset": "nope"}})


@pytest.mark.parametrize("kind", [["mpc"], 3, None, {"a": 1}])
def test_controller_kind_of_the_wrong_type_is_a_field_error(kind: object) -> None:
    with pytest.raises(FieldError, match=r"controller\.kind must be one of"):
        load_scenario("hover", {"controller.kind": kind})


@pytest.mark.usefixtures("plugin_path")
def test_plugin_controller_flies_in_montecarlo(tmp_path: Path) -> None:
    rc = main(["montecarlo", "--runs", "2", "--seed", "3", "--duration", "2", "--settle-time", "1",
               "--controllers", "example_plugins:make_lqr", "--workers", "1", "--no-plot",
               "--progress", "off", "--out", str(tmp_path / "m")])
    assert rc == 0
    rows = (tmp_path / "m" / "runs.csv").read_text().splitlines()
    assert len(rows) == 3 and "example_plugins:make_lqr" in rows[1]
    assert main(["montecarlo", "--runs", "2", "--controllers", "example_plugins:nothing_here",
                 "--out", str(tmp_path / "bad")]) == 2
