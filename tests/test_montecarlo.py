"""Monte-Carlo campaigns: Wilson intervals (closed forms), seeded draws, a small campaign
through the CLI producing a well-formed report, and the same numbers on a process pool."""

from __future__ import annotations

import csv
import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from quadmpc.cli import main
from quadmpc.errors import ConfigError
from quadmpc.experiments.montecarlo import (
    CONTROLLER_SPECS,
    MonteCarloConfig,
    draw,
    run_campaign,
    wilson_interval,
)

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

    cfg = mc.MonteCarloConfig(runs=4, seed=3, duration=6.0, controllers=("mpc_offset_free",))
    mc.clear_controller_cache()
    cold = mc.run_chunk((cfg, "mpc_offset_free", [2]))
    warm_first = mc.run_chunk((cfg, "mpc_offset_free", [0, 1]))
    warm = mc.run_chunk((cfg, "mpc_offset_free", [2]))
    assert mc.cached_controller("mpc_offset_free", cfg.dt) is mc.cached_controller(
        "mpc_offset_free", cfg.dt)
    assert warm == cold and len(warm_first) == 2 and cold[0]["rmse_after_settle"] is not None
