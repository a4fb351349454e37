"""The report's figures show what their captions and the text say, checked on each figure's
axes summary (``figures/NAME.axes.json``: limits, scales, ticks, inverted axes), and the
report's findings are computed from the numbers.

One quick reproduction without the certificate (module fixture) provides the real figures;
the finding functions and figure helpers are also checked on synthetic data with known
answers.
"""

from __future__ import annotations

import ast
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import quadmpc
from quadmpc.experiments.findings import (
    BIND_FRACTION,
    GROWTH_RATIO,
    constraint_usage,
    error_growth,
    settling_text,
)
from quadmpc.experiments.flight_check import FlightMonitor, merge_checks
from quadmpc.experiments.report import fmt_num
from quadmpc.experiments.reproduce import reproduce
from quadmpc.experiments.studies import Job, StudySettings, plan_jobs
from quadmpc.plots import axes_summary, new_figure, plot_run
from quadmpc.plots.paper import Trace, action_window, readable_log_ticks
from quadmpc.runtime.io import RunRecord

pytestmark = pytest.mark.xdist_group("reproduce")

SETTINGS = StudySettings.make(quick=True, certificate=False)


@pytest.fixture(scope="module")
def rep(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A quick reproduction (no certificate) and its terminal summary."""
    out = tmp_path_factory.mktemp("figures") / "r"
    res = reproduce(out, settings=SETTINGS, workers=1, progress=False, log=lambda m: None)
    from quadmpc.commands.reproduce import check_lines

    return {"out": out, "summary": res.summary, "terminal": "\n".join(check_lines(res.summary))}


def _axes(out: Path, name: str) -> list[dict[str, Any]]:
    d: dict[str, Any] = json.loads((out / "figures" / f"{name}.axes.json").read_text())
    return list(d["axes"])


def _suptitle(out: Path, name: str) -> str:
    return str(json.loads((out / "figures" / f"{name}.axes.json").read_text())["suptitle"])


def _span(lim: list[float]) -> float:
    return abs(lim[1] - lim[0])


# ----------------------------------------------------------------------------- the figures
@pytest.mark.parametrize("name", ["fig08_circle_3d", "fig10_helix_3d"])
def test_3d_views_have_equal_scales_and_z_up(rep: dict[str, Any], name: str) -> None:
    (a,) = _axes(rep["out"], name)
    sx, sy, sz = _span(a["xlim"]), _span(a["ylim"]), _span(a["zlim"])
    # a 1 cm sag must not fill the z axis: z spans as much as x and y
    assert sz >= min(sx, sy) * 0.999 and sx == pytest.approx(sy) == pytest.approx(sz)
    assert a["z_inverted"] and "down" in a["zlabel"] and "NED" in a["title"]


def test_fig11_range_set_by_the_stable_controllers(rep: dict[str, Any]) -> None:
    axes = _axes(rep["out"], "fig11_mpc_vs_pid")
    pid = error_growth_of(rep, "pid/circle")
    assert pid == "grows"  # Table III's gains are unstable in this model, also in 8 s runs
    panels = {a["ylabel"]: a for a in axes}
    for label in ("x [m]", "y [m]"):
        a = panels[label]
        note = next(t for t in a["texts"] if "PID (Table III): off scale" in t)
        lo, hi = (float(v) for v in re.findall(r"-?\d+\.\d+", note)[:2])
        # the circle has radius 1 m; the stable curves stay within ±1.2 m, the PID does not
        assert _span(a["ylim"]) < 2.6 and _span(a["ylim"]) < (hi - lo)
    z = panels["z [m] (down)"]
    assert z["y_inverted"]
    err = next(a for a in axes if a["ylabel"].startswith("‖p − p_ref‖"))
    assert err["yscale"] == "log" and "full range" in err["title"]
    assert "NED" in _suptitle(rep["out"], "fig11_mpc_vs_pid")


def error_growth_of(rep: dict[str, Any], key: str) -> str:
    md = (rep["out"] / "report.md").read_text()
    label = {"pid/circle": "PID Table III"}[key]
    line = next(ln for ln in md.splitlines() if ln.startswith(f"- {label}:"))
    return "grows" if " grows (ratio" in line else "other"


def test_fig12_error_on_a_log_axis_with_plain_tick_labels(rep: dict[str, Any]) -> None:
    path, err = _axes(rep["out"], "fig12_mpc_vs_pid_path")
    assert err["yscale"] == "log"
    for lab in err["yticklabels"]:
        float(lab)  # plain numbers, never "6×10⁰"
    assert _span(path["xlim"]) == pytest.approx(_span(path["ylim"]), rel=1e-6)  # equal aspect


def test_horizon_axis_is_categorical_with_readable_log_ticks(rep: dict[str, Any]) -> None:
    for a in _axes(rep["out"], "horizon"):
        assert a["xticklabels"] == [str(n) for n in SETTINGS.horizons]
        assert a["xticks"] == [float(i) for i in range(len(SETTINGS.horizons))]
        assert a["yscale"] == "log" and len(a["yticklabels"]) >= 2
        for lab in a["yticklabels"]:
            assert re.fullmatch(r"[0-9.e+-]+", lab), lab
        # the hover curves of both modes coincide: both must be drawn (dodged, own markers)
        assert {"ours, paper mode", "ours, preview mode"} <= set(a["lines"])


def test_fig5_zooms_on_the_rotor_action(rep: dict[str, Any]) -> None:
    axes = _axes(rep["out"], "fig05_r_rotor")
    zoom = [a for a in axes if "first" in a["title"]]
    whole = [a for a in axes if a["title"] == "whole run"]
    assert len(zoom) == len(whole) == 2
    run_length = SETTINGS.duration or 20.0
    for a in zoom:
        assert a["xlim"][0] == 0.0 and a["xlim"][1] <= 0.25 * run_length
    for a in whole:
        assert a["xlim"][1] >= run_length


def test_every_state_figure_inverts_z_and_names_the_frame(rep: dict[str, Any]) -> None:
    for name in ("fig03_q_study", "fig04_r_study", "fig06_hover_states", "fig07_circle_states",
                 "fig09_helix_states", "fig11_mpc_vs_pid"):
        zs = [a for a in _axes(rep["out"], name) if a["ylabel"].startswith("z [m]")]
        assert zs and all(a["y_inverted"] for a in zs), name
        assert "NED" in _suptitle(rep["out"], name), name


def test_run_png_inverts_z(tmp_path: Path) -> None:
    quad = quadmpc.Quadrotor()
    res = quadmpc.simulate(quad, quadmpc.LQRController(dt=0.05), quadmpc.Hover(
        position=(0.0, 0.0, -1.0)), quad.hover_state(), t_final=0.5)
    plot_run(res, tmp_path / "run.png", sidecar=True)
    d = json.loads((tmp_path / "run.axes.json").read_text())
    z = [a for a in d["axes"] if a["ylabel"].startswith("z [m]")]
    assert len(z) == 1 and z[0]["y_inverted"] and "NED" in d["suptitle"]


def test_stability_figure_titles_name_n_q_r(tmp_path: Path) -> None:
    from quadmpc.analysis.stability import certify_subsystem, subsystem_boxes
    from quadmpc.experiments.stability_report import plot_certificate
    from quadmpc.linear import subsystems

    sub = subsystems(quadmpc.QuadrotorParams(), 0.05)["z"]
    X, U = subsystem_boxes(sub)
    cert = certify_subsystem(sub, 5, 2.0 * np.eye(2), 0.5 * np.eye(1), X, U, quick=True)
    plot_certificate(cert, tmp_path / "s.png", {"q_scale": 2.0, "r_scale": 0.5})
    title = json.loads((tmp_path / "s.axes.json").read_text())["suptitle"]
    assert "N = 5" in title and "Q = 2·I" in title and "R = 0.5·I" in title


# ----------------------------------------------------------------------------- helpers
def test_readable_log_ticks_are_plain_numbers() -> None:
    for lo, hi in ((0.55, 0.62), (3e-3, 2.5), (1e-12, 10.0)):
        fig, ax = new_figure(1, 1, (3, 3))
        a = ax[0, 0]
        a.plot([0, 1], [lo, hi])
        a.set_yscale("log")
        readable_log_ticks(a)
        fig.canvas.draw()
        labs = axes_summary(fig)["axes"][0]["yticklabels"]
        assert len(labs) >= 1 and all(float(x) > 0 for x in labs), (lo, hi, labs)


def test_action_window_finds_where_the_traces_differ() -> None:
    class Run:
        def __init__(self, k: int) -> None:
            self.t = np.arange(401) * 0.05
            self.rotor_speeds = np.full((400, 4), 200.0)
            self.rotor_speeds[:6, 0] += 30.0 * k  # differ over the first 0.3 s only

    w = action_window([Trace(str(k), Run(k)) for k in (1, 2, 3)])
    assert 0.3 <= w <= 0.6


def _record(e: np.ndarray, dt: float = 0.05) -> RunRecord:
    n = e.size
    x = np.zeros((n, 12))
    x[:, 9] = e
    return RunRecord("k", "circle", {}, t=np.arange(n) * dt, x=x, ref_position=np.zeros((n, 3)),
                     u_applied=np.zeros((n - 1, 4)), exit_reason="completed")


def test_error_growth_classifies_growing_decaying_and_sustained() -> None:
    t = np.arange(400) * 0.05
    grow = _record(0.1 * np.exp(0.2 * t) * np.abs(np.sin(3 * t)))
    decay = _record(np.exp(-0.3 * t) * np.abs(np.sin(3 * t)))
    steady = _record(0.5 + 0.0 * t)
    assert error_growth(grow)["kind"] == "grows"
    assert error_growth(grow)["ratio"] > GROWTH_RATIO
    assert error_growth(decay)["kind"] == "decays"
    assert error_growth(steady)["kind"] == "sustained"
    assert error_growth(None)["kind"] == "no data"


def test_settling_at_the_run_length_reads_did_not_settle() -> None:
    assert settling_text(20.0, 20.0, 0.05) == "did not settle"
    assert settling_text(19.96, 20.0, 0.05) == "did not settle"
    assert settling_text(float("nan"), 20.0, 0.05) == "did not settle"
    assert settling_text(5.55, 20.0, 0.05) == "5.55"


def test_constraint_usage_against_table_i() -> None:
    rec = _record(np.zeros(10))
    rec.x[3, 6] = 0.5  # vx = 0.5 of the 1 m/s bound
    rec.u_applied[:, 0] = 9.81
    u = constraint_usage(rec, hover_thrust=9.81)
    assert u["which"] == "vx" and u["fraction"] == pytest.approx(0.5) and not u["binds"]
    rec.x[4, 0] = BIND_FRACTION * math.pi / 4  # roll at 98 % of 45°
    assert constraint_usage(rec, 9.81)["binds"]


def test_flight_monitor_measures_an_mpc_run() -> None:
    quad = quadmpc.Quadrotor()
    mpc = FlightMonitor(quadmpc.DecoupledMPC(dt=0.05, horizon=10, mode="preview"))
    quadmpc.simulate(quad, mpc, quadmpc.Circle(radius=1.0, omega=0.5),
                     quad.hover_state(position=(1.0, 0.0, 0.0)), t_final=1.0)
    s = mpc.summary()
    assert s["monitored"] and s["steps"] == 20 and s["unsolved_steps"] == 0
    assert math.isfinite(s["max_relative_increase"]) and s["cost_first"] > s["cost_last"]
    lqr = FlightMonitor(quadmpc.LQRController(dt=0.05))
    assert lqr.summary() == {"monitored": False}
    m = merge_checks({"a": s, "b": {"monitored": False}})
    assert m["runs"] == 1 and m["steps"] == 20


# ----------------------------------------------------------------------------- the report
def test_findings_match_the_figures_and_every_no_has_a_reason(rep: dict[str, Any]) -> None:
    md = (rep["out"] / "report.md").read_text()
    # the fixed prose is gone: claims appear only with their numbers and thresholds
    assert "the PID oscillates" not in md
    pid_line = next(ln for ln in md.splitlines() if ln.startswith("- PID Table III:"))
    assert "grows (ratio" in pid_line and f"> {GROWTH_RATIO:g}" in pid_line
    bind = next(ln for ln in md.splitlines() if "Table I bounds on the circle" in ln)
    fracs = [float(f) / 100 for f in re.findall(r"([\d.]+)%", bind)]
    assert fracs and all(f <= 1.0 for f in fracs)  # a soft bound exceeded is said in words
    exceeded = "soft state bounds exceeded" in bind
    assert ("no constraint binds" in bind) == (max(fracs) < BIND_FRACTION and not exceeded)
    for name, c in rep["summary"]["checks"].items():
        assert c["reason"].startswith("RMSE"), name
    lines = rep["terminal"].splitlines()
    assert any(": NO (RMSE" in ln for ln in lines)  # quick mode: paper mode loses to the PID
    for line in lines:
        assert line.endswith(": yes") or ": NO (RMSE" in line, line


def test_table_ii_maps_the_papers_rows_to_our_axes(rep: dict[str, Any]) -> None:
    md = (rep["out"] / "report.md").read_text()
    assert "| hover | y | paper, its X row | 0.0589 |" in md
    assert "| hover | x | paper, its Y row | 4.900e-05 |" in md
    assert "its X row → our y" in md


def test_certificate_scope_and_flight_check_in_the_report(rep: dict[str, Any]) -> None:
    md = (rep["out"] / "report.md").read_text()
    assert "not the tracking MPC flown here" in md
    fc = rep["summary"]["flight_check"]
    n_mpc = sum(1 for j in plan_jobs(SETTINGS) if j.key.startswith("mpc/"))
    assert fc["runs"] == n_mpc and fc["steps"] > 0 and fc["unsolved_steps"] == 0
    run = json.loads((rep["out"] / "runs" / "pid__circle.json").read_text())
    assert "flight_check" not in run["metrics"]
    assert "Along every reproduced MPC run" in md and fc["max_slack_run"] in md
    # a soft-constraint slack is not an infeasible step: headline and body say the same
    head = next(ln for ln in md.splitlines() if ln.startswith("- Along every reproduced"))
    body = next(ln for ln in md.splitlines() if ln.startswith("Measured with `FlightMonitor`"))
    assert "infeasible" not in head and "every step solved, with no fallback" in head
    said = head.split("measured): ", 1)[1].split("; largest relative cost")[0]
    assert said in body
    assert f"slack at {fc['slack_steps']} of {fc['steps']} steps" in said
    assert f"worst {fmt_num(fc['max_slack'])}" in said


def test_report_and_console_state_one_measured_time(rep: dict[str, Any]) -> None:
    from quadmpc.commands.reproduce import timing_line

    md = (rep["out"] / "report.md").read_text()
    runs_s = rep["summary"]["timings_s"]["runs_s"]
    assert f"simulations {runs_s:.1f} s wall time" in md
    line = timing_line(rep["summary"], rep["summary"]["runtime_s"])
    assert line == (f"simulations {runs_s:.1f} s; "
                    f"whole command {rep['summary']['runtime_s']:.1f} s")
    assert timing_line({}, 3.25) == "whole command 3.2 s"


def test_hover_bound_use_is_a_meaningful_figure(rep: dict[str, Any]) -> None:
    """The 40° roll recovery drives the roll rate far past its soft 0.4 rad/s bound at the
    first step: said as the rate and its excess (the soft constraint's slack), not as a
    percentage of the bound; the inputs' use of their hard bounds stays below 100 %."""
    md = (rep["out"] / "report.md").read_text()
    para = next(ln for ln in md.splitlines() if ln.startswith("Why N can have no effect"))
    sentence = para.split("In the hover run", 1)[1].split("(threshold")[0]
    fracs = [float(f) for f in re.findall(r"([\d.]+)%", sentence)]
    assert fracs and all(f <= 100.0 for f in fracs)
    m = re.search(r"p \(bound 0\.4 rad/s\) reaches ([\d.]+) rad/s at t = 0\.05 s .*?by up to "
                  r"([\d.]+) rad/s", sentence)
    assert m is not None
    assert float(m.group(1)) - 0.4 == pytest.approx(float(m.group(2)), rel=1e-3)
    fc = rep["summary"]["flight_check"]
    assert float(m.group(2)) == pytest.approx(fc["max_slack"], rel=1e-3)  # the same excess


def test_run_task_is_deterministic_across_processes() -> None:
    """The reproducibility claim of docs/reproduce.md: a run's numbers (everything but the
    wall-clock solve times) are identical in-process and on a 2-process pool."""
    from quadmpc.experiments.parallel import map_tasks
    from quadmpc.experiments.reproduce import run_task

    s = StudySettings.make(quick=True, duration=1.0, certificate=False)
    jobs: list[Job] = [j for j in plan_jobs(s) if j.key in (
        "mpc/circle/preview/N3/q1/r1", "pid/circle", "lqr/circle")]
    seq = map_tasks(run_task, jobs, workers=1, progress=False)
    par = map_tasks(run_task, jobs, workers=2, progress=False)

    def numbers(rec: RunRecord) -> dict[str, Any]:
        return {k: v for k, v in rec.metrics.items() if k != "solve_time_us"}

    for a, b in zip(seq, par, strict=True):
        assert numbers(a) == numbers(b)
        assert np.array_equal(a.x, b.x)


def test_no_import_cycle_between_reproduce_and_its_report() -> None:
    """Every import of the report modules (function-level ones included) points one way."""
    root = Path(quadmpc.__file__).parent / "experiments"
    mine = ("paper_report", "paper_blocks", "paper_figures", "paper_text", "findings",
            "flight_check", "stability_report", "report", "paper_data")
    for mod in mine:
        tree = ast.parse((root / f"{mod}.py").read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and
                    n.level == 1 and n.module}
        assert "reproduce" not in imported, mod


# ----------------------------------------------------------------------------- pinned figures
PINNED_FIGURES = Path(__file__).with_name("data") / "figures_pinned.json"


class _Run:
    """A synthetic run: ``t``, ``x``, ``ref_position`` and ``rotor_speeds``."""

    def __init__(self, k: int, growth: float = 0.0) -> None:
        self.t = np.arange(121) * 0.05
        s = np.sin(1.3 * self.t + 0.4 * k)
        self.ref_position = np.column_stack([np.cos(self.t), np.sin(self.t), -1.0 - 0.1 * self.t])
        self.x = np.zeros((121, 12))
        off = (0.02 * k + growth * self.t ** 2) * s
        self.x[:, 9:12] = self.ref_position + off[:, None]
        self.x[:, 0:3] = 0.05 * k * np.column_stack([s, -s, 0.5 * s])
        self.rotor_speeds = 400.0 + 30.0 * np.exp(-self.t[:120, None] * (1 + k)) + np.zeros((1, 4))


def pinned_figure_summaries(out: Path) -> dict[str, Any]:
    """Draw every figure of :mod:`quadmpc.plots.paper` from synthetic runs and return the
    ``.axes.json`` summaries they write (clipped panels, a failed run, log axes included)."""
    from quadmpc.plots import paper as pp
    runs = [pp.Trace("MPC", _Run(1)), pp.Trace("LQR", _Run(2), "--"),
            pp.Trace("PID", _Run(3, growth=2.0), ":"), pp.Trace("failed", None)]
    states = [pp.X_POS, pp.Y_POS, pp.Z_POS, pp.ROLL, pp.PITCH, pp.YAW]
    weights = {"fixed": runs[:2], "moving": [pp.Trace("w=1", _Run(4)), pp.Trace("w=2", None)]}
    rows = [{"scenario": sc, "horizon": n, "mode": mode, "terminal": term,
             "rmse_xyz": 0.01 * n * (2 if mode == "moving" else 1) + (0 if term == "cost" else 1),
             "paper_x": 0.1, "paper_y": 0.2 / n, "paper_z": 0.05}
            for sc in ("circle", "helix") for n in (5, 10, 20)
            for mode, term in (("fixed", "cost"), ("moving", "cost"), ("fixed", "none"),
                               ("paper", "cost"))]
    paths = [
        pp.fig_states(runs, states, out / "states.png", "states", scale_by=["MPC", "LQR"]),
        pp.fig_states(runs[:2], states[:3], out / "states_all.png", "all"),
        pp.fig_weight_study(weights, states[:3], out / "weights.png", "weights"),
        pp.fig_states(runs[3:], states[:2], out / "states_failed.png", "failed"),
        pp.fig_weight_study({"failed": runs[3:]}, states[:2], out / "weights_failed.png", "f"),
        pp.fig_rotor_speeds(weights, out / "rotors.png", "rotors", omega_max=500.0,
                            omega_hover=400.0),
        pp.fig_3d(runs, out / "3d.png", "3-D"),
        pp.fig_3d(runs[3:], out / "3d_failed.png", "failed"),
        pp.fig_xy_compare(runs, out / "xy.png", "xy", scale_by=["MPC"]),
        pp.fig_xy_compare(runs[:2], out / "xy_all.png", "xy all"),
        pp.fig_horizon(rows, out / "horizon.png", "horizon"),
    ]
    return {p.stem: json.loads(p.with_suffix(".axes.json").read_text()) for p in paths}


def _assert_same(got: Any, want: Any, where: str = "") -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict) and sorted(got) == sorted(want), where
        for k in want:
            _assert_same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_same(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), where
    else:
        assert got == want, where


def test_paper_figures_reproduce_the_pinned_axes(tmp_path: Path) -> None:
    """Limits, scales, ticks, labels, legends and notes of every paper figure, as drawn when
    they were pinned."""
    want = json.loads(PINNED_FIGURES.read_text())
    got = pinned_figure_summaries(tmp_path)
    _assert_same(got, want)
    assert any("off scale" in t for a in got["states"]["axes"] for t in a["texts"])


if __name__ == "__main__":  # rewrite the pins (only when a change is meant to alter figures)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        PINNED_FIGURES.write_text(json.dumps(pinned_figure_summaries(Path(tmp)), indent=1,
                                             ensure_ascii=False) + "\n")
