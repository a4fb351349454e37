"""Figures in the layout of the paper's §V (Figs 3–12), for the reproduction report.

Every figure states its frame: NED, so **z points down** (an altitude of 4 m is z = −4 m);
3-D views invert the z axis so that up is up on the page. Axes carry units; angles are shown
in degrees. Functions take *traces*: any objects with ``t`` (n+1,), ``x`` (n+1, 12),
``ref_position`` (n+1, 3) and, for rotor plots, ``rotor_speeds`` (n, 4) — a
:class:`~quadmpc.sim.SimResult` or a :class:`~quadmpc.runtime.io.RunRecord`.
All figures use the non-interactive Agg backend.

One module a kind of figure: :mod:`~quadmpc.plots.paper.states` (states over time, the
weight study), :mod:`~quadmpc.plots.paper.rotors` (rotor speeds),
:mod:`~quadmpc.plots.paper.paths` (3-D and horizontal paths, the interactive view),
:mod:`~quadmpc.plots.paper.horizon` (Table II); :mod:`~quadmpc.plots.paper.traces` and
:mod:`~quadmpc.plots.paper.axes` hold what they share. Every name below is importable from
here (``from quadmpc.plots.paper import Trace, fig_states``).

:func:`~quadmpc.plots.paper.paths.plotly_3d` builds the interactive 3-D view of the HTML report
when plotly is installed.
"""

from __future__ import annotations

from quadmpc.plots.paper.axes import readable_log_ticks
from quadmpc.plots.paper.horizon import fig_horizon
from quadmpc.plots.paper.paths import fig_3d, fig_xy_compare, plotly_3d
from quadmpc.plots.paper.rotors import action_window, fig_rotor_speeds
from quadmpc.plots.paper.states import fig_states, fig_weight_study
from quadmpc.plots.paper.traces import (
    DEG,
    NED_NOTE,
    PITCH,
    ROLL,
    X_POS,
    Y_POS,
    YAW,
    Z_POS,
    StateSpec,
    Trace,
)

__all__ = [
    "DEG",
    "NED_NOTE",
    "PITCH",
    "ROLL",
    "X_POS",
    "YAW",
    "Y_POS",
    "Z_POS",
    "StateSpec",
    "Trace",
    "action_window",
    "fig_3d",
    "fig_horizon",
    "fig_rotor_speeds",
    "fig_states",
    "fig_weight_study",
    "fig_xy_compare",
    "plotly_3d",
    "readable_log_ticks",
]
