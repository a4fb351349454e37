"""The reproduction's figures (Figs 3–12 and Table II as a figure), drawn from run records.

Each figure is a PNG in ``figures/`` with an axes summary next to it (``NAME.axes.json``:
limits, scales, ticks, inverted axes — see :func:`quadmpc.plots.axes_summary`), which the
tests read to check that each figure shows what its caption says.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from quadmpc.experiments.findings import off_scale
from quadmpc.experiments.studies import MODES, SCENARIOS, StudySettings, final_key, weight_key
from quadmpc.runtime.io import RunRecord
from quadmpc.runtime.outputs import GuardedOutputDir

__all__ = ["draw_figures", "interactive_views"]

def draw_figures(out: GuardedOutputDir, s: StudySettings, recs: Mapping[str, RunRecord],
             htable: Sequence[Mapping[str, Any]], say: Callable[[str], None],
             failures: list[str]) -> dict[str, str]:
    """Draw every figure; returns name → relative path for those that were written."""
    from quadmpc.plots import paper as pp
    from quadmpc.vehicles.params import QuadrotorParams

    prm = QuadrotorParams()
    made: dict[str, str] = {}
    fin = {(sc, m): recs[final_key(sc, m, s)] for sc in SCENARIOS for m in MODES}
    styles = {"paper": "-", "preview": "--"}

    def tr_modes(sc: str) -> list[pp.Trace]:
        return [pp.Trace(f"MPC {m} mode", fin[(sc, m)], styles[m]) for m in MODES]

    def weights(which: str) -> dict[str, list[pp.Trace]]:
        return {m: [pp.Trace(f"{which.upper()} = {w:g}·I", recs[weight_key(which, m, w, s)])
                    for w in s.weights] for m in MODES}

    hover_states = [pp.Y_POS, pp.Z_POS, pp.ROLL]
    move_states = [pp.X_POS, pp.Y_POS, pp.Z_POS, pp.ROLL, pp.PITCH]
    compare = [*tr_modes("circle"), pp.Trace("PID (Table III)", recs["pid/circle"], "-."),
               pp.Trace("PID (tuned preset)", recs["pid-tuned/circle"], "-."),
               pp.Trace("LQR", recs["lqr/circle"], ":")]
    growing = off_scale({tr.label: tr.run for tr in compare})
    stable = [tr.label for tr in compare if tr.label not in growing]
    specs: list[tuple[str, Callable[[Path], Path]]] = [
        ("horizon", lambda p: pp.fig_horizon(
            htable, p, "Table II as a figure: position RMSE vs horizon N")),
        ("fig03_q_study", lambda p: pp.fig_weight_study(
            weights("q"), hover_states, p,
            f"Fig. 3 — hover response for Q = s·I, R = I (N = {s.final_horizon})")),
        ("fig04_r_study", lambda p: pp.fig_weight_study(
            weights("r"), hover_states, p,
            f"Fig. 4 — hover response for R = s·I, Q = I (N = {s.final_horizon})")),
        ("fig05_r_rotor", lambda p: pp.fig_rotor_speeds(
            weights("r"), p, "Fig. 5 — rotor 1 speed for R = s·I (inverse mixing of the "
            "applied input)", 0, prm.omega_max, prm.hover_rotor_speed)),
        ("fig06_hover_states", lambda p: pp.fig_states(
            tr_modes("hover"), hover_states, p,
            "Fig. 6 — hover stability: 40° initial roll, climb to 4 m")),
        ("fig07_circle_states", lambda p: pp.fig_states(
            tr_modes("circle"), move_states, p, "Fig. 7 — states, circular trajectory")),
        ("fig08_circle_3d", lambda p: pp.fig_3d(
            tr_modes("circle"), p, "Fig. 8 — circular trajectory tracking")),
        ("fig09_helix_states", lambda p: pp.fig_states(
            tr_modes("helix"), move_states, p, "Fig. 9 — states, helical trajectory")),
        ("fig10_helix_3d", lambda p: pp.fig_3d(
            tr_modes("helix"), p, "Fig. 10 — helical trajectory tracking")),
        ("fig11_mpc_vs_pid", lambda p: pp.fig_states(
            compare, [pp.X_POS, pp.Y_POS, pp.Z_POS], p,
            "Fig. 11 — MPC vs PID on the circle: positions", scale_by=stable)),
        ("fig12_mpc_vs_pid_path", lambda p: pp.fig_xy_compare(
            compare, p, "Fig. 12 — MPC vs PID on the circle: path and error",
            scale_by=stable)),
    ]
    for name, draw in specs:
        rel = f"figures/{name}.png"
        try:
            out.file(rel.replace(".png", ".axes.json"))  # its sidecar: confined, no overwrite
            draw(out.file(rel))
            made[name] = rel
        except Exception as exc:
            failures.append(f"figure {name}: {type(exc).__name__}: {exc}")
            say(f"  figure {name} failed: {exc}")
    return made


def interactive_views(s: StudySettings, recs: Mapping[str, RunRecord]) -> dict[str, str]:
    from quadmpc.plots import paper as pp
    out: dict[str, str] = {}
    for sc in ("circle", "helix"):
        traces = [pp.Trace(f"MPC {m} mode", recs[final_key(sc, m, s)]) for m in MODES]
        if sc == "circle":
            traces.append(pp.Trace("PID (Table III)", recs["pid/circle"]))
        try:
            div = pp.plotly_3d(traces, f"{sc} — interactive 3-D view")
        except Exception:  # an optional extra must never break the report
            div = None
        if div is not None:
            out[sc] = div
    return out
