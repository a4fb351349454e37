"""Closed loop on the nonlinear plant: paper mode lags a circle, preview tracks it; the CLI
writes MPC metrics. Short runs only."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quadmpc.control.mpc import CoupledMPC, DecoupledMPC
from quadmpc.references import Circle, Hover
from quadmpc.sim import simulate
from quadmpc.vehicles.model import Quadrotor
from quadmpc.vehicles.params import QuadrotorParams

PRM = QuadrotorParams()


def _circle_rmse(ctrl: DecoupledMPC | CoupledMPC, t_final: float = 8.0) -> float:
    x0 = np.zeros(12)
    x0[9] = 1.0  # at rest on the circle's start point
    res = simulate(Quadrotor(PRM), ctrl, Circle(radius=1.0, omega=0.5), x0, t_final)
    assert res.exit_reason.value == "completed"
    assert res.metrics["fallbacks"] == 0
    # skip the first 2 s (start from rest) to compare steady tracking
    t = res.t
    err = np.linalg.norm(res.x[:, 9:12] - res.ref_position, axis=1)[t >= 2.0]
    return float(np.sqrt(np.mean(err**2)))


def test_paper_mode_lags_preview_tracks() -> None:
    paper = _circle_rmse(DecoupledMPC(PRM, 0.05, horizon=20, mode="paper"))
    preview = _circle_rmse(DecoupledMPC(PRM, 0.05, horizon=20, mode="preview"))
    assert paper > 0.2  # a clear lag: tens of centimetres behind on a 1 m circle
    assert paper > 10 * preview


def test_coupled_preview_tracks_circle() -> None:
    assert _circle_rmse(CoupledMPC(PRM, 0.05, horizon=10, mode="preview"), 5.0) < 0.05


def test_hover_from_tilted_start_converges() -> None:
    x0 = np.zeros(12)
    x0[0] = np.radians(40.0)
    ctrl = DecoupledMPC(PRM, 0.05, horizon=20, mode="paper")
    res = simulate(Quadrotor(PRM), ctrl, Hover(position=(0.0, 0.0, -4.0)), x0, 8.0)
    assert res.exit_reason.value == "completed"
    assert np.linalg.norm(res.x[-1, 9:12] - [0, 0, -4.0]) < 0.05
    assert abs(res.x[-1, 0]) < 0.01


def test_cli_run_writes_mpc_metrics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from quadmpc.cli import main

    out = tmp_path / "run"
    rc = main(["run", "circle", "--controller", "mpc", "--mode", "paper", "--horizon", "10",
               "--duration", "2", "--no-plot", "--out", str(out)])
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["controller_options"]["mode"] == "paper"
    assert m["solve_time_us"]["median"] > 0 and m["solve_time_us"]["p99"] >= \
        m["solve_time_us"]["median"]
    assert m["fallbacks"] == 0 and "slack_steps" in m
    rc = main(["run", "hover", "--coupled", "--terminal", "none", "--duration", "1",
               "--no-plot", "--out", str(tmp_path / "c")])
    assert rc == 0
    assert "hover / mpc" in capsys.readouterr().out
