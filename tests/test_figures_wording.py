"""What the figures say about themselves, checked on their matplotlib artists: legends that
cover no panel, identical curves said once, lines that stay visible when they coincide, axis
labels clear of their tick labels, and run.png's title naming the vehicle."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import quadmpc
from quadmpc.plots import paper as pp
from quadmpc.plots.paper.traces import PLOT_TOL, identical_groups, joint_label


class _Run:
    """A synthetic hover-like run: ``t``, ``x``, ``ref_position``, ``rotor_speeds``."""

    def __init__(self, k: float, climb: float = 0.0) -> None:
        self.t = np.arange(161) * 0.05
        self.ref_position = np.column_stack([np.cos(self.t / 2), np.sin(self.t / 2),
                                             -climb * self.t])
        self.x = np.zeros((161, 12))
        self.x[:, 9:12] = self.ref_position * (1 - 0.05 * k)
        self.x[:, 0] = 0.7 * np.exp(-self.t * (1 + k))
        self.rotor_speeds = 210.0 + 150.0 * np.exp(-self.t[:160, None] * (2 + k)) * np.ones(4)


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Every figure the paper and run plots save, drawn at the saved dpi."""
    import quadmpc.plots.paper.paths as paths
    import quadmpc.plots.paper.rotors as rotors
    import quadmpc.plots.paper.states as states
    import quadmpc.plots.runs as runs

    figs: list[Any] = []
    real = runs.save_figure

    def keep(fig: Any, path: Any, dpi: int = 110, sidecar: bool = False) -> Path:
        out = real(fig, path, dpi=dpi, sidecar=sidecar)
        fig.set_dpi(dpi)
        FigureCanvasAgg(fig).draw()
        figs.append(fig)
        return out

    for mod in (paths, rotors, states, runs):
        monkeypatch.setattr(mod, "save_figure", keep)
    return figs


def _renderer(fig: Any) -> Any:
    return fig.canvas.get_renderer()


def _covers_no_panel(fig: Any, legend: Any) -> bool:
    box = legend.get_window_extent(_renderer(fig))
    return not any(box.overlaps(a.get_window_extent(_renderer(fig))) for a in fig.axes)


def _legend_texts(legend: Any) -> list[str]:
    return [t.get_text() for t in legend.get_texts()]


# ------------------------------------------------------------------------- identical curves
def test_identical_groups_use_the_plotting_precision() -> None:
    a, b, c = _Run(1), _Run(1), _Run(1)
    b.x = a.x + 0.5 * PLOT_TOL * np.ptp(a.x, axis=0)  # half the tolerance: identical
    c.x = a.x.copy()
    c.x[:, 9] += 3 * PLOT_TOL * np.ptp(a.x[:, 9])  # three times it: a visible difference
    traces = [pp.Trace("a", a), pp.Trace("b", b), pp.Trace("c", c), pp.Trace("failed", None)]
    assert identical_groups(traces, lambda r: r.x[:, [0, 9, 10, 11]]) == [[0, 1], [2], [3]]
    assert joint_label(["MPC paper mode", "MPC preview mode"]) == (
        "MPC paper = preview mode (identical)")


def test_identical_traces_are_drawn_once_with_one_legend_entry(tmp_path: Path,
                                                               drawn: list[Any]) -> None:
    same = [pp.Trace("MPC paper mode", _Run(1)), pp.Trace("MPC preview mode", _Run(1), "--")]
    pp.fig_states(same, [pp.Y_POS, pp.Z_POS, pp.ROLL], tmp_path / "f6.png", "Fig. 6")
    fig = drawn[-1]
    (legend,) = fig.legends
    assert _legend_texts(legend) == ["MPC paper = preview mode (identical)", "reference"]
    assert _covers_no_panel(fig, legend)
    for ax in fig.axes:  # one curve and the reference
        assert len([ln for ln in ax.get_lines() if ln.get_label() != "reference"]) == 1

    differ = [pp.Trace("MPC paper mode", _Run(1)), pp.Trace("MPC preview mode", _Run(2), "--")]
    pp.fig_states(differ, [pp.Y_POS, pp.Z_POS], tmp_path / "f7.png", "Fig. 7")
    assert _legend_texts(drawn[-1].legends[0]) == ["MPC paper mode", "MPC preview mode",
                                                   "reference"]


def test_weight_study_says_when_a_column_repeats_another(tmp_path: Path,
                                                         drawn: list[Any]) -> None:
    def traces() -> list[pp.Trace]:
        return [pp.Trace("Q = 0.001·I", _Run(1)), pp.Trace("Q = 0.01·I", _Run(1)),
                pp.Trace("Q = 1·I", _Run(3))]

    pp.fig_weight_study({"paper": traces(), "preview": traces()},
                        [pp.Y_POS, pp.ROLL], tmp_path / "f3.png", "Fig. 3")
    fig = drawn[-1]
    titles = [a.get_title() for a in fig.axes if a.get_title()]
    assert titles == ["MPC, paper mode", "MPC, preview mode (identical to paper mode)"]
    assert _legend_texts(fig.legends[0]) == [
        "Q = 0.001·I", "Q = 0.01·I (identical to Q = 0.001·I)", "Q = 1·I", "reference"]
    styles = {(ln.get_linestyle(), ln.get_linewidth()) for ln in fig.axes[0].get_lines()
              if ln.get_label() != "reference"}
    assert len(styles) == 3  # each weight its own style and width: none hidden

    other = [pp.Trace("Q = 0.001·I", _Run(2)), pp.Trace("Q = 0.01·I", _Run(4)),
             pp.Trace("Q = 1·I", _Run(5))]
    pp.fig_weight_study({"paper": traces(), "preview": other}, [pp.Y_POS],
                        tmp_path / "f3b.png", "Fig. 3")
    assert [a.get_title() for a in drawn[-1].axes] == ["MPC, paper mode", "MPC, preview mode"]


# ---------------------------------------------------------------------------------- Fig. 5
def test_fig5_legend_covers_no_panel_and_every_line_stays_visible(tmp_path: Path,
                                                                  drawn: list[Any]) -> None:
    def traces() -> list[pp.Trace]:  # R = 0.001 and 0.01 coincide, as in the full study
        return [pp.Trace(f"R = {w:g}·I", _Run(k)) for w, k in
                ((0.001, 1), (0.01, 1), (0.1, 2), (1, 3), (10, 4))]

    pp.fig_rotor_speeds({"paper": traces(), "preview": traces()}, tmp_path / "f5.png",
                        "Fig. 5", 0, 400.0, 212.0)
    fig = drawn[-1]
    (legend,) = fig.legends
    assert all(a.get_legend() is None for a in fig.axes)
    assert _covers_no_panel(fig, legend)
    texts = _legend_texts(legend)
    assert len(texts) == 7 and texts[1] == "R = 0.01·I (identical to R = 0.001·I)"
    for ax in fig.axes:
        lines = [ln for ln in ax.get_lines() if ln.get_label().startswith("R =")]
        widths = [ln.get_linewidth() for ln in lines]
        assert len(lines) == 5 and widths == sorted(widths, reverse=True)
        assert len(set(widths)) == 5  # a line drawn over an identical one leaves it showing
        assert len({ln.get_linestyle() for ln in lines[:4]}) == 4
    assert "identical to paper mode" in fig.axes[1].get_title()


# ------------------------------------------------------------------------------ 3-D views
@pytest.mark.parametrize("climb", [0.0, 0.1])
def test_3d_z_label_is_clear_of_its_tick_labels(climb: float, tmp_path: Path,
                                                drawn: list[Any]) -> None:
    traces = [pp.Trace("MPC paper mode", _Run(1, climb)),
              pp.Trace("MPC preview mode", _Run(0.2, climb), "--")]
    pp.fig_3d(traces, tmp_path / "f8.png", "Fig. 8")
    fig = drawn[-1]
    ax = fig.axes[0]
    r = _renderer(fig)
    ticks = ax.zaxis.get_tightbbox(r, for_layout_only=True)  # tick labels and axis line
    label = ax.zaxis.label.get_window_extent(r)
    assert label.x0 >= ticks.x1 + 2  # at least 2 px apart, on the right
    assert label.x1 <= fig.bbox.x1  # and inside the figure


# --------------------------------------------------------------------------------- run.png
@pytest.mark.parametrize(("vehicle", "named"), [(None, "bresciani (1 kg, + frame)"),
                                                ("crazyflie2", "crazyflie2 (0.03 kg, x frame)")])
def test_run_png_names_the_vehicle_and_its_legends_cover_no_curve(
        vehicle: str | None, named: str, tmp_path: Path, drawn: list[Any]) -> None:
    from quadmpc.cli import main

    args = ["run", "circle", "--controller", "lqr", "--duration", "1", "--out",
            str(tmp_path / "o")]
    assert main(args + (["--vehicle", vehicle] if vehicle else [])) == 0
    fig = drawn[-1]
    assert f"circle — lqr on {named}; exit: completed" in fig.get_suptitle()
    for ax in fig.axes:
        legend = ax.get_legend()
        assert legend is not None and _covers_no_panel(fig, legend), ax.get_ylabel()


def test_run_png_title_of_a_changed_vehicle(tmp_path: Path, drawn: list[Any]) -> None:
    from quadmpc.experiments.scenario import load_scenario, run_scenario
    from quadmpc.plots import plot_run, vehicle_label

    sc = load_scenario("hover", {"params.m": 1.2, "duration": 0.2, "controller.kind": "lqr"})
    plot_run(run_scenario(sc, sc.build_controller()), tmp_path / "run.png")
    assert "hover — lqr on custom vehicle (1.2 kg, + frame); exit" in drawn[-1].get_suptitle()
    assert vehicle_label(quadmpc.QuadrotorParams()) == "bresciani (1 kg, + frame)"
    assert vehicle_label(quadmpc.QuadrotorParams(), "mine") == "mine (1 kg, + frame)"

    quad = quadmpc.Quadrotor()  # a bare simulation records no vehicle: the title says none
    res = quadmpc.simulate(quad, quadmpc.LQRController(dt=0.05), quadmpc.Hover(
        position=(0.0, 0.0, -1.0)), quad.hover_state(), t_final=0.2)
    plot_run(res, tmp_path / "bare.png")
    assert " on " not in drawn[-1].get_suptitle().splitlines()[0]
