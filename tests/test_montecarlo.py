"""Monte-Carlo campaigns: Wilson intervals (closed forms), seeded draws, a small campaign
through the CLI producing a well-formed report, the same numbers on a process pool, a draw
as a RunSpec of the shared runner, and campaigns on other vehicles (scaled perturbations)."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from quadmpc.cli import main
from quadmpc.errors import ConfigError
from quadmpc.experiments.montecarlo import draw_spec, run_campaign, run_chunk
from quadmpc.experiments.montecarlo_config import CONTROLLER_SPECS, MonteCarloConfig, draw
from quadmpc.experiments.montecarlo_stats import wilson_interval

Z = 1.959963984540054


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = int(exc.code or 0)
    return rc, out.getvalue(), err.getvalue()


# ----------------------------------------------------------------------------- Wilson
def test_wilson_interval_closed_forms() -> None:
    n = 20
    lo, hi = wilson_interval(0, n)
    assert lo == 0.0 and hi == pytest.approx(Z**2 / (n + Z**2))
    lo, hi = wilson_interval(n, n)
    assert hi == 1.0 and lo == pytest.approx(n / (n + Z**2))
    lo, hi = wilson_interval(8, 10)  # textbook value
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    # symmetric about 1/2 for k and n - k
    a, b = wilson_interval(3, 17)
    c, d = wilson_interval(14, 17)
    assert (a, b) == pytest.approx((1 - d, 1 - c))
    for bad in ((-1, 5), (6, 5), (0, 0)):
        with pytest.raises(ValueError):
            wilson_interval(*bad)


# ----------------------------------------------------------------------------- draws
def test_draws_are_seeded_in_range_and_independent_of_run_count() -> None:
    cfg = MonteCarloConfig(runs=50, seed=7)
    start = np.asarray(cfg.make_reference().sample(0.0).position)
    draws = [draw(cfg, i) for i in range(50)]
    assert draws[13] == draw(MonteCarloConfig(runs=1000, seed=7), 13)
    assert draws[13] != draw(MonteCarloConfig(runs=50, seed=8), 13)
    for d in draws:
        x0 = np.asarray(d.x0)
        assert np.all(np.abs(x0[9:12] - start) <= 1.0)
        assert np.all(np.abs(x0[0:2]) <= math.radians(30.0))
        assert abs(x0[2]) <= math.pi
        assert np.all(x0[3:9] == 0)
        assert 0.8 <= d.mass_scale <= 1.2
        assert all(0.8 <= s <= 1.2 for s in d.inertia_scale)
        assert math.hypot(*d.wind_velocity[:2]) <= 5.0 and d.wind_velocity[2] == 0.0
        assert 0.65 <= d.weak_effectiveness <= 1.0 and 0 <= d.weak_rotor <= 3
        assert 0.0 <= d.gust_std[0] <= 1.0
    # the draws cover their ranges (not all the same)
    assert np.std([d.x0[2] for d in draws]) > 1.0  # yaw spread over ±180°
    assert len({d.weak_rotor for d in draws}) == 4


@pytest.mark.parametrize("kwargs", [{"runs": 0}, {"seed": -1}, {"duration": 0.0},
                                    {"settle_time": 20.0}, {"threshold": 0.0},
                                    {"controllers": ("lqr",)}, {"controllers": ()},
                                    {"reference": "spiral"}, {"weak_motor_min": 0.0},
                                    {"tilt_spread_deg": 95.0}, {"motor_tau": -1.0}])
def test_config_rejects_bad_values(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        MonteCarloConfig(**kwargs)


# ----------------------------------------------------------------------------- campaigns
def test_small_campaign_cli_writes_a_well_formed_report(tmp_path: Path) -> None:
    out = tmp_path / "mc"
    argv = ["montecarlo", "--runs", "12", "--seed", "5", "--out", str(out), "--workers", "1",
            "--duration", "4", "--settle-time", "2", "--no-progress"]
    rc, stdout, err = _cli(argv)
    assert rc == 0, err
    assert "mpc_offset_free" in stdout
    doc = json.loads((out / "montecarlo.json").read_text())
    assert doc["complete"] is True and doc["failures"] == []
    assert doc["config"]["runs"] == 12 and doc["config"]["seed"] == 5
    assert "tracked" in doc["definitions"]
    assert set(doc["controllers"]) == set(CONTROLLER_SPECS)
    for name, s in doc["controllers"].items():
        assert s["runs"] == 12, name
        assert 0 <= s["tracked"] <= 12
        assert s["fraction_tracked"] == pytest.approx(s["tracked"] / 12)
        lo, hi = s["fraction_tracked_wilson95"]
        assert 0 <= lo <= s["fraction_tracked"] <= hi <= 1
        assert s["completed_runs"] + sum(s["early_exits"].values()) == 12
        if s["completed_runs"]:
            assert 0 <= s["rmse_p50_m"] <= s["rmse_p95_m"] <= s["rmse_max_m"]
        assert s["input_violation_steps"] >= 0 and s["fallback_steps"] >= 0
    with (out / "runs.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 12 * len(CONTROLLER_SPECS)
    by_ctrl: dict[str, set[str]] = {}
    for r in rows:
        by_ctrl.setdefault(r["controller"], set()).add(r["draw"])
    assert all(v == {str(i) for i in range(12)} for v in by_ctrl.values())  # same draws
    assert (out / "montecarlo.png").stat().st_size > 10_000
    # the offset-free MPC beats the plain MPC on these perturbed worlds
    c = doc["controllers"]
    assert c["mpc_offset_free"]["rmse_p50_m"] < 0.5 * c["mpc_preview"]["rmse_p50_m"]
    # no overwrite without --force; bad input is one line, exit 2
    rc, _, err = _cli(argv)
    assert rc == 2 and "--force" in err
    for bad in (["--runs", "0"], ["--runs", "2", "--controllers", "mpc_paper,nope"],
                ["--runs", "2", "--settle-time", "9", "--duration", "4"]):
        rc, _, err = _cli(["montecarlo", *bad, "--out", str(tmp_path / "b"), "--no-progress"])
        assert rc == 2 and "Traceback" not in err, err


def test_campaign_numbers_do_not_depend_on_where_they_ran() -> None:
    cfg = MonteCarloConfig(runs=4, seed=11, duration=2.0, settle_time=1.0,
                           controllers=("mpc_offset_free", "pid"), chunk=2)
    seq = run_campaign(cfg, workers=1, progress=False)
    pool = run_campaign(cfg, workers=2, progress=False)
    assert seq.rows == pool.rows
    assert seq.summary == pool.summary


def test_a_cached_controller_flies_like_a_fresh_one() -> None:
    from quadmpc.experiments import montecarlo as mc
    from quadmpc.experiments.tasks import clear_controller_cache

    cfg = mc.MonteCarloConfig(runs=4, seed=3, duration=6.0, controllers=("mpc_offset_free",))
    clear_controller_cache()
    cold = mc.run_chunk((cfg, "mpc_offset_free", [2]))
    warm_first = mc.run_chunk((cfg, "mpc_offset_free", [0, 1]))
    warm = mc.run_chunk((cfg, "mpc_offset_free", [2]))
    assert mc.campaign_controller(cfg, "mpc_offset_free") is mc.campaign_controller(
        cfg, "mpc_offset_free")
    assert warm == cold and len(warm_first) == 2 and cold[0]["rmse_after_settle"] is not None
    # another vehicle (or sample time) is another controller
    other = mc.MonteCarloConfig(runs=4, vehicle="hummingbird", controllers=("mpc_offset_free",))
    assert mc.campaign_controller(other, "mpc_offset_free") is not mc.campaign_controller(
        cfg, "mpc_offset_free")


def test_a_cached_scenario_is_the_loaded_one_and_only_tables_are_cached(tmp_path: Path) -> None:
    import dataclasses

    import numpy as np

    from quadmpc.experiments import montecarlo as mc
    from quadmpc.experiments import tasks
    from quadmpc.experiments.scenario import load_scenario

    cfg = mc.MonteCarloConfig(runs=4, seed=3)
    table = mc.scenario_table(cfg, "pid_tuned")
    a = tasks.cached_scenario(table, {})
    assert tasks.cached_scenario(mc.scenario_table(cfg, "pid_tuned")) is a
    fresh = load_scenario(table, {})
    assert repr(a) == repr(fresh) and np.array_equal(a.x0, fresh.x0)
    assert a.raw == fresh.raw and a.controller_options == fresh.controller_options
    # another table, other overrides: another scenario
    b = tasks.cached_scenario(mc.scenario_table(cfg, "pid"), {})
    c = tasks.cached_scenario(table, {"duration": 3.0})
    assert b is not a and c is not a and c.duration == 3.0 and a.duration == cfg.duration
    # a value whose repr is not exact (an array) or a file is loaded every time
    assert tasks.cached_scenario({**table, "duration": np.float64(4.0)}) is not \
        tasks.cached_scenario({**table, "duration": np.float64(4.0)})
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\nduration = 2.0\n[reference]\nkind = "hover"\n')
    assert tasks.cached_scenario(path) is not tasks.cached_scenario(path)
    # a spec applies its draw to the shared scenario without changing it
    spec = mc.draw_spec(cfg, "pid_tuned", 1)
    sc = spec.scenario()
    assert sc.perturbation == spec.perturbation and sc.perturbation is not None
    assert tasks.cached_scenario(table).perturbation is None
    assert dataclasses.replace(sc, perturbation=None, x0=a.x0) == a


# ----------------------------------------------------------------------------- one runner
def test_a_draw_is_a_run_spec_flown_by_the_shared_runner() -> None:
    """A row is ``run_spec`` of ``draw_spec``: the draw's perturbation, exact initial state and
    noise seed on the campaign's scenario, reduced by ``DrawOutcome``; a fresh controller
    gives the same row as the reused one."""
    from quadmpc.experiments import montecarlo as mc
    from quadmpc.experiments.tasks import RunSpec, run_spec

    cfg = MonteCarloConfig(runs=3, seed=4, duration=3.0, settle_time=1.0, noise_position=0.01)
    (row,) = mc.run_chunk((cfg, "pid_tuned", [1]))
    d = draw(cfg, 1)
    spec = mc.draw_spec(cfg, "pid_tuned", 1)
    assert isinstance(spec, RunSpec) and spec.reuse_controller and spec.x0 == d.x0
    assert spec.perturbation is not None and spec.perturbation.seed == d.noise_seed
    sc = spec.scenario()
    assert sc.x0.tolist() == list(d.x0) and sc.controller == "pid" and sc.dt == 0.05
    fresh = run_spec(dataclasses.replace(spec, reuse_controller=False))
    assert fresh.error is None and fresh.seed == d.noise_seed
    assert {k: row[k] for k in fresh.metrics} == fresh.metrics
    assert row["draw"] == 1 and row["controller"] == "pid_tuned" and row["steps"] == 60
    # another noise seed flies another run (the seed reaches the sensor noise)
    other = run_spec(dataclasses.replace(spec, seed=d.noise_seed + 1))
    assert other.metrics["rmse_after_settle"] != row["rmse_after_settle"]


def test_a_failing_draw_fails_its_chunk_and_is_listed(plugin_path: Path) -> None:
    cfg = MonteCarloConfig(runs=2, duration=1.0, settle_time=0.5,
                           controllers=("example_plugins:broken",))
    res = run_campaign(cfg, workers=1, progress=False)
    assert not res.complete and res.rows == []
    assert "example_plugins:broken draws 0-1" in res.failures[0]


def test_a_draw_whose_sensor_is_lost_is_a_lost_row_not_a_failed_chunk(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # with the yaw-rate cap of the vehicle's state box lifted, the Crazyflie's draw 24
    # tumbles under the paper-mode MPC: its rates leave the measurement guard's range for
    # more than max_hold_steps steps at t = 1.84 s
    import functools
    import math

    from quadmpc.constraints import vehicle_state_box
    from quadmpc.experiments.tasks import clear_controller_cache

    monkeypatch.setattr("quadmpc.control.mpc.defaults.vehicle_state_box",
                        functools.partial(vehicle_state_box, max_yaw_rate=math.inf))
    cfg = MonteCarloConfig(runs=40, seed=0, vehicle="crazyflie2", duration=3.0,
                           settle_time=1.0, controllers=("mpc_paper",))
    clear_controller_cache()
    try:
        rows = run_chunk((cfg, "mpc_paper", [24]))
    finally:
        clear_controller_cache()
    assert rows[0]["exit_reason"] == "sensor_lost" and not rows[0]["tracked"]
    assert 1.0 < rows[0]["t_end"] < 3.0 and rows[0]["measurement_replaced"] == 20


# ----------------------------------------------------------------------------- vehicles
def test_scaled_perturbation_is_exact_on_the_paper_vehicle_and_forces_scale_with_weight(
) -> None:
    from quadmpc import vehicles
    from quadmpc.experiments.montecarlo_scale import VehicleScale
    from quadmpc.world.forces import ConstantDisturbance

    paper = MonteCarloConfig(runs=5, seed=9)
    assert paper.scale() == VehicleScale(1.0, 1.0)
    d = draw(paper, 3)
    scaled = d.perturbation(paper)
    unscaled = VehicleScale(1.0, 1.0).perturbation(scaled)
    assert scaled.wind is not None and unscaled.wind is not None
    assert np.array_equal(np.asarray(scaled.wind.drag_coefficient), [0.3, 0.3, 0.3])
    ts = np.linspace(0.0, 12.0, 97)
    assert np.array_equal(scaled.wind.wind_velocity(ts), unscaled.wind.wind_velocity(ts))
    for prm_name in ("crazyflie2", "hummingbird"):
        prm, ref = vehicles.get(prm_name), vehicles.get("bresciani")
        cfg = MonteCarloConfig(runs=5, seed=9, vehicle=prm_name)
        s = cfg.scale()
        assert s.force == pytest.approx(prm.m * prm.g / (ref.m * ref.g), rel=1e-15)
        assert s.torque == pytest.approx(prm.m * prm.g * prm.moment_arm
                                         / (ref.m * ref.g * ref.moment_arm), rel=1e-15)
        p = draw(cfg, 3).perturbation(cfg)
        assert p.wind is not None
        # the same draw (angles, speeds, factors), the drag force scaled with m g
        assert draw(cfg, 3) == d
        assert np.allclose(p.wind.drag_coefficient, 0.3 * s.force, rtol=1e-15, atol=0)
        assert np.array_equal(p.wind.wind_velocity(ts), scaled.wind.wind_velocity(ts))
        assert p.mismatch.mass_scale == scaled.mismatch.mass_scale
        const = s.perturbation(dataclasses.replace(
            p, force=ConstantDisturbance((1.0, 0.0, -2.0), (0.1, 0.0, 0.0))))
        assert const.force is not None
        assert np.allclose(const.force.force, np.array([1.0, 0.0, -2.0]) * s.force, rtol=1e-15)
        assert np.allclose(const.force.torque, np.array([0.1, 0.0, 0.0]) * s.torque,
                           rtol=1e-15)
        # the controllers and the plant are the vehicle's, at its recommended dt
        sc = draw_spec(cfg, "mpc_preview", 0).scenario()
        assert sc.params == prm and sc.dt == vehicles.recommended_dt(prm) == cfg.dt


def test_montecarlo_on_another_vehicle_names_it(tmp_path: Path) -> None:
    out = tmp_path / "cf"
    rc, stdout, err = _cli(["montecarlo", "--vehicle", "crazyflie2", "--runs", "4", "--out",
                            str(out), "--workers", "1", "--duration", "1", "--settle-time",
                            "0.5", "--controllers", "mpc_preview,pid_tuned", "--no-plot",
                            "--progress", "off"])
    assert rc == 0, err
    assert "on crazyflie2" in stdout and "dt = 0.02 s" in stdout
    doc = json.loads((out / "montecarlo.json").read_text())
    assert doc["config"]["vehicle"] == "crazyflie2" and doc["config"]["dt"] == 0.02
    v = doc["vehicle"]
    assert v["name"] == "crazyflie2" and v["mass_kg"] == 0.03
    assert v["drag_coefficient_ns_per_m"] == pytest.approx(0.3 * 0.03)
    assert all(s["runs"] == 4 for s in doc["controllers"].values())
    assert json.loads((out / "campaign.json").read_text())["vehicle"] == "crazyflie2"
    rc, _, err = _cli(["montecarlo", "--vehicle", "nope", "--runs", "2", "--out",
                       str(tmp_path / "bad")])
    assert rc == 2 and "Traceback" not in err
    assert "--vehicle must be one of ['bresciani', 'crazyflie2', 'hummingbird']" in err


def test_montecarlo_settings_read_the_vehicle() -> None:
    from quadmpc.config import FieldError, MonteCarloSettings

    assert MonteCarloSettings.from_dict({}).vehicle == "bresciani"
    assert MonteCarloSettings.from_dict({"vehicle": "hummingbird"}).vehicle == "hummingbird"
    s = MonteCarloSettings.from_dict({"params": {"preset": "crazyflie2"}})
    assert s.vehicle == "crazyflie2" and s.to_dict()["vehicle"] == "crazyflie2"
    assert MonteCarloConfig(**s.to_dict()).params().m == 0.03
    with pytest.raises(FieldError, match=r"^vehicle must be one of \['bresciani'"):
        MonteCarloSettings.from_dict({"vehicle": "x500"})
    with pytest.raises(FieldError, match="not both"):
        MonteCarloSettings.from_dict({"vehicle": "hummingbird",
                                      "params": {"preset": "crazyflie2"}})
    with pytest.raises(FieldError, match=r"unknown key\(s\) params.m"):
        MonteCarloSettings.from_dict({"params": {"preset": "crazyflie2", "m": 0.04}})
    with pytest.raises(ConfigError, match=r"^vehicle must be one of \['bresciani'"):
        MonteCarloConfig(vehicle="x500")


def test_resume_accepts_a_campaign_record_without_a_vehicle(tmp_path: Path) -> None:
    """A campaign recorded before vehicles were named was flown on the paper's vehicle."""
    argv = ["montecarlo", "--runs", "2", "--duration", "1", "--settle-time", "0.5",
            "--controllers", "pid_tuned", "--workers", "1", "--no-plot", "--progress", "off",
            "--out", str(tmp_path / "mc")]
    assert _cli(argv)[0] == 0
    rec_path = tmp_path / "mc" / "campaign.json"
    record = json.loads(rec_path.read_text())
    assert record.pop("vehicle") == "bresciani"
    rec_path.write_text(json.dumps(record))
    table = (tmp_path / "mc" / "runs.csv").read_text()
    (tmp_path / "mc" / "runs.csv").write_text("".join(table.splitlines(keepends=True)[:2]))
    rc, stdout, err = _cli([*argv, "--resume"])
    assert rc == 0, err
    assert "resuming: 1 of 2 runs already done" in stdout
    assert (tmp_path / "mc" / "runs.csv").read_text() == table
    rc, _, err = _cli([*argv, "--resume", "--vehicle", "hummingbird"])
    assert rc == 2 and "vehicle" in err
