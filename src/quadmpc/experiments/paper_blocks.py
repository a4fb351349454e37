"""The reproduction report's tables and certificate sections as report blocks
(:mod:`quadmpc.experiments.report`), built from table rows, run records and the certificate
summary."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from quadmpc.experiments.findings import settling_text
from quadmpc.experiments.paper_data import (
    OUR_AXIS_OF_PAPER_ROW,
    PAPER_HORIZONS,
    PAPER_TABLE_II,
    PAPER_TABLE_IV,
)
from quadmpc.experiments.report import Para, Table, fmt_num
from quadmpc.experiments.studies import SCENARIOS, StudySettings

__all__ = [
    "CERTIFICATE_SCOPE",
    "certificate_blocks",
    "compare_block",
    "feasibility_text",
    "flight_check_blocks",
    "scenario_block",
    "setup_block",
    "table_ii_blocks",
    "weight_block",
]

CERTIFICATE_SCOPE = (
    "Scope: the certificate is about the *regulation* MPC with the terminal **set** X_f "
    "(and the DARE terminal cost) on the *linear* decoupled subsystems. The reproduction "
    "flies the *tracking* MPC with the DARE terminal **cost** only, on the *nonlinear* plant; "
    "the certificate does not cover those runs. What they do is measured below "
    "('Along every reproduced run')."
)
"""Stated next to the certificate's verdict wherever it is shown."""

_PAPER_ROW_OF: dict[str, str] = {ours: paper for paper, ours in OUR_AXIS_OF_PAPER_ROW.items()}


def table_ii_blocks(rows: Sequence[Mapping[str, Any]], s: StudySettings) -> list[Any]:
    """Table II with the paper's rows mapped onto our axes (the paper swaps X and Y)."""
    cols = ["scenario", "our axis", "source", *[f"N={n}" for n in s.horizons]]
    body = []
    for sc in SCENARIOS:
        for a in ("x", "y", "z"):
            prow = _PAPER_ROW_OF[a]
            paper = [fmt_num(PAPER_TABLE_II[sc][prow][PAPER_HORIZONS.index(n)])
                     if n in PAPER_HORIZONS else "—" for n in s.horizons]
            body.append([sc, a, f"paper, its {prow.upper()} row", *paper])
            for mode, term in s.horizon_variants():
                cells = []
                for n in s.horizons:
                    r = next(r for r in rows if r["scenario"] == sc and r["mode"] == mode
                             and r["terminal"] == term and r["horizon"] == n)
                    cell = fmt_num(r[f"rmse_{a}"])
                    if r["status"] != "ok":
                        cell += " †"
                    cells.append(cell)
                label = f"ours, {mode} mode" + ("" if term == "cost" else
                                                ", no terminal cost")
                body.append(["", "", label, *cells])
    mapping = ", ".join(f"its {p.upper()} row → our {o}" for p, o in
                        OUR_AXIS_OF_PAPER_ROW.items())
    return [Table(cols, body, "Table II — RMS position error [m], paper vs ours (both MPC "
                              "modes), on our axes. The paper swaps System-X and System-Y "
                              f"(erratum 1), so its rows are mapped: {mapping}. † = the run "
                              "did not complete (see 'Runs that failed'). In "
                              "`tables/horizon.csv`, `paper_x`/`paper_y` are the paper's rows "
                              "as printed (not mapped).")]


def weight_block(rows: Sequence[Mapping[str, Any]], which: str, duration: float,
                 dt: float) -> Table:
    """Figs 3–5 table; a settling time within one sample of the run's end is 'did not
    settle'."""
    cols = [f"{which.upper()} scale", "mode", "RMSE y [m]", "RMSE z [m]", "z settling [s]",
            "z overshoot [%]", "max |y| [m]", "effort ∫‖u−ū‖²dt", "ω1 range [rad/s]", "status"]
    body = [[fmt_num(r["scale"]), r["mode"], fmt_num(r["rmse_y"]), fmt_num(r["rmse_z"]),
             settling_text(float(r["settling_z_s"]), duration, dt),
             fmt_num(r["overshoot_z_pct"]), fmt_num(r["max_abs_y_m"]),
             fmt_num(r["effort"]), f"{fmt_num(r['omega1_min'])} – {fmt_num(r['omega1_max'])}",
             r["status"]] for r in rows]
    fixed = "R = I" if which == "q" else "Q = I"
    return Table(cols, body, f"{which.upper()} study on hover ({fixed}); settling to 2 % of "
                             f"the 4 m step; 'did not settle' = not within the {duration:g} s "
                             "run")


def compare_block(rows: Sequence[Mapping[str, Any]]) -> Table:
    """Table IV: the paper's rows, then ours (the PID rows name their gains)."""
    cols = ["controller", "source", "RMSE x [m]", "RMSE y [m]", "RMSE z [m]", "RMSE xyz [m]",
            "median solve [µs]", "status"]
    body: list[list[str]] = []
    for name in ("PID", "MPC"):
        p = PAPER_TABLE_IV[name]
        body.append([name + (" (Table III gains)" if name == "PID" else ""), "paper (Table IV)",
                     fmt_num(p["x"]), fmt_num(p["y"]), fmt_num(p["z"]),
                     fmt_num(math.sqrt(p["x"] ** 2 + p["y"] ** 2 + p["z"] ** 2)), "—", ""])
    for r in rows:
        label = r["controller"] + (f", {r['mode']} mode" if r["controller"] == "MPC" else
                                   ", tuned preset" if r["mode"] == "tuned" else
                                   ", Table III gains" if r["controller"] == "PID" else "")
        body.append([label, "ours", fmt_num(r["rmse_x"]), fmt_num(r["rmse_y"]),
                     fmt_num(r["rmse_z"]), fmt_num(r["rmse_xyz"]), fmt_num(r["solve_median_us"]),
                     r["status"]])
    return Table(cols, body, "Table IV — MPC vs PID on the circle (solve time is wall clock, "
                             "this machine; the circle is symmetric, so the paper's X/Y swap "
                             "hardly matters here)")


def scenario_block(rows: Sequence[Mapping[str, Any]], horizon: int) -> Table:
    """The final design on the three scenarios."""
    cols = ["scenario", "mode", "RMSE x", "RMSE y", "RMSE z", "RMSE xyz", "max err x",
            "max err y", "max err z", "median solve [µs]", "status"]
    body = [[r["scenario"], r["mode"], *(fmt_num(r[f"rmse_{a}"]) for a in ("x", "y", "z", "xyz")),
             *(fmt_num(r[f"max_error_{a}"]) for a in ("x", "y", "z")),
             fmt_num(r["solve_median_us"]), r["status"]] for r in rows]
    return Table(cols, body, f"Final design (N = {horizon}, Q = R = I) on the three "
                             "scenarios [m]")


def setup_block(s: StudySettings) -> Table:
    """Every choice the paper leaves out, from the scenario files."""
    from quadmpc.experiments.scenario import load_scenario

    body = []
    for sc in SCENARIOS:
        try:
            scen = load_scenario(sc, {} if s.duration is None else {"duration": s.duration})
        except Exception as exc:  # pragma: no cover - built-ins always load
            body.append([sc, f"cannot load: {exc}", "", "", "", ""])
            continue
        ref = scen.raw.get("reference", {})
        ref_txt = ", ".join(f"{k}={v}" for k, v in ref.items())
        ini = scen.raw.get("initial", {})
        ini_txt = ", ".join(f"{k}={v}" for k, v in ini.items())
        sat = "on" if scen.rotor_saturation else "off"
        body.append([sc, fmt_num(scen.dt), fmt_num(scen.duration), ini_txt, ref_txt,
                     f"{scen.plant_model}, rotor saturation {sat}, "
                     f"ω_max = {scen.params.omega_max:g} rad/s"])
    return Table(["scenario", "Ts [s]", "duration [s]", "initial state (NED)",
                  "reference (NED)", "plant"], body,
                 "Set-up: every choice the paper leaves out (from the scenario files "
                 "in quadmpc/scenarios/, which users can copy and edit)")


def certificate_blocks(summary: Mapping[str, Any]) -> list[Any]:
    """The certificate's verdict with its scope, and one row per subsystem."""
    st = summary.get("status")
    if st in ("unavailable", "failed"):
        return [Para(f"Certificate {st}: {summary.get('reason', '')}")]
    blocks: list[Any] = [Para(
        f"Decoupled MPC, N = {summary.get('settings', {}).get('horizon', '?')}, Q = R = I, "
        f"DARE terminal cost, terminal set invariant under the LQR law; computed by "
        f"`quadmpc.analysis.stability.certify` in {fmt_num(summary.get('wall_s'))} s. "
        f"**Overall: {st}.** The full certificate is in `certificate.json`; "
        "`quadmpc stability` shows it in detail."), Para(CERTIFICATE_SCOPE)]
    body = []
    for name, sub in summary.get("subsystems", {}).items():
        ass = sub.get("assumptions", {})
        ass_txt = ", ".join(f"{k}: {'✓' if v else '✗'}" for k, v in ass.items())
        cl = ("✓" if sub.get("closed_loop_passed") else
              "not run" if not sub.get("closed_loop_ran") else "✗")
        body.append([name, " ".join(sub.get("states") or []),
                     "✓" if sub.get("controllable") else "✗",
                     f"{sub.get('terminal_set_facets')} facets, "
                     f"{sub.get('terminal_set_iterations')} iterations"
                     + ("" if sub.get("terminal_set_converged") else " (not converged)"),
                     ass_txt, cl])
    if body:
        blocks.append(Table(["subsystem", "states", "controllable", "terminal set X_f",
                             "Rawlings–Mayne assumptions", "closed-loop check"], body))
    return blocks


def feasibility_text(merged: Mapping[str, Any]) -> str:
    """What :func:`~quadmpc.experiments.flight_check.merge_checks` found about the steps'
    solutions, in words: the steps not solved or on a fallback (the infeasible ones, in
    bold) and, apart from them, the steps whose soft state constraints used slack (a state
    bound exceeded, which the soft constraints allow: the step was solved)."""
    n, k = merged["unsolved_steps"], merged["slack_steps"]
    solved = (f"**{n} of {merged['steps']} step(s) not solved or on a fallback**" if n else
              "every step solved, with no fallback")
    if not k:
        return f"{solved}; no soft-constraint slack above {merged['slack_tol']:g}"
    return (f"{solved}; the soft state constraints used slack at {k} of {merged['steps']} "
            f"steps (worst {fmt_num(merged['max_slack'])}: a state bound exceeded, which "
            "the soft constraints allow — not an unsolved step)")


def flight_check_blocks(merged: Mapping[str, Any],
                        per_run: Mapping[str, Mapping[str, Any]]) -> list[Any]:
    """Recursive feasibility and cost decrease measured along every reproduced MPC run:
    the worst margins overall, then per scenario and MPC mode (run keys
    ``mpc/<scenario>/<mode>/…``)."""
    from quadmpc.experiments.flight_check import merge_checks

    if not merged.get("runs"):
        return [Para("No MPC run completed, so nothing was measured.")]
    feas = feasibility_text(merged)
    keys: dict[tuple[str, str], dict[str, Mapping[str, Any]]] = {}
    for k, v in per_run.items():
        parts = k.split("/")
        if len(parts) >= 3:
            keys.setdefault((parts[1], parts[2]), {})[k] = v
    groups = {g: merge_checks(runs) for g, runs in keys.items()}
    dec = ("the optimal cost never rose" if merged["decreasing"] else
           f"the optimal cost rose at {merged['increase_steps']} of {merged['steps']} steps "
           f"(by more than {merged['decrease_tol']:g} relative), in "
           f"{len(merged['runs_with_increase'])} of {merged['runs']} runs")
    return [
        Para(f"Measured with `FlightMonitor` at every step of the {merged['runs']} MPC runs "
             f"({merged['steps']} steps): **recursive feasibility** — {feas}; "
             f"**cost decrease** — {dec}."),
        Table(["margin", "worst value", "run"], [
            ["largest state-constraint slack", fmt_num(merged["max_slack"]),
             str(merged["max_slack_run"] or "—")],
            ["largest relative cost change (V_{k+1} − V_k)/max(1, V_k)",
             fmt_num(merged["max_relative_increase"]),
             str(merged["max_relative_increase_run"] or "—")],
            ["steps not solved / on a fallback", str(merged["unsolved_steps"]), ""],
            ["steps with a cost increase", f"{merged['increase_steps']} of {merged['steps']}",
             ""]],
            "Worst margins over every MPC run of the reproduction (per run: "
            "`metrics.flight_check` in `runs/*.json`). A tracking MPC on the nonlinear plant "
            "has no guaranteed cost decrease: a moving reference and model mismatch can "
            "raise the cost; these numbers say by how much."),
        Table(["scenario", "mode", "runs", "steps", "steps with slack", "largest slack",
               "steps with a cost increase", "largest relative cost change"],
              [[sc, mode, str(m["runs"]), str(m["steps"]), str(m["slack_steps"]),
                fmt_num(m["max_slack"]), str(m["increase_steps"]),
                fmt_num(m["max_relative_increase"])]
               for (sc, mode), m in groups.items()],
              "The same margins per scenario and MPC mode."),
    ]
