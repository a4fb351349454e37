"""Turn the reproduction's runs into tables, figures, ``report.md``, ``report.html`` and the
summary — side by side with the paper's published numbers (:mod:`.paper_data`)."""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from quadmpc.experiments.findings import (
    BIND_FRACTION,
    check_reason,
    compare_findings,
    constraint_usage,
    horizon_findings,
    usage_text,
    weight_findings,
)
from quadmpc.experiments.flight_check import collect, merge_checks
from quadmpc.experiments.paper_blocks import (
    CERTIFICATE_SCOPE,
    certificate_blocks,
    compare_block,
    feasibility_text,
    flight_check_blocks,
    scenario_block,
    setup_block,
    table_ii_blocks,
    weight_block,
)
from quadmpc.experiments.paper_data import (
    PAPER_HORIZONS,
    PAPER_TABLE_II,
    PAPER_TABLE_III,
    PAPER_TABLE_IV,
)
from quadmpc.experiments.paper_figures import draw_figures, interactive_views
from quadmpc.experiments.paper_text import ERRATA, WHY_DIFFERENT
from quadmpc.experiments.report import (
    Bullets,
    Figure,
    Heading,
    Para,
    RawHTML,
    Table,
    fmt_num,
    to_html,
    to_markdown,
)
from quadmpc.experiments.studies import (
    MODES,
    SCENARIOS,
    StudySettings,
    compare_table,
    final_key,
    horizon_table,
    scenario_table,
    weight_table,
)
from quadmpc.runtime.io import RunRecord
from quadmpc.runtime.outputs import GuardedOutputDir

__all__ = ["build_outputs", "certificate_summary", "checks", "write_csv"]


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write dict rows as CSV (columns of the first row, then any new ones); NaN → empty."""
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, restval="", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if isinstance(v, float) and not math.isfinite(v) else
                        repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(buf.getvalue())
    return path


# --------------------------------------------------------------------------- checks
def _xyz(recs: Mapping[str, RunRecord], key: str) -> float:
    r = recs.get(key)
    return r.rmse("xyz") if r is not None and r.ok else math.nan


def checks(recs: Mapping[str, RunRecord], s: StudySettings) -> dict[str, Any]:
    """The claims the report checks: preview beats paper mode on the moving references,
    and MPC beats PID on the circle (3-D position RMSE of the final design). Each check has
    ``holds``, the two RMSE values, the keys of the two runs (``runs``) and a one-line
    ``reason`` computed from them (:func:`~.findings.check_reason`)."""
    out: dict[str, Any] = {}

    def add(name: str, c: dict[str, Any], a: str, b: str, mode_a: str) -> None:
        c["runs"] = {"a": a, "b": b}
        c["mode_a"] = mode_a
        c["reason"] = check_reason(c, recs)
        out[name] = c

    for sc in ("circle", "helix"):
        kp, kv = final_key(sc, "paper", s), final_key(sc, "preview", s)
        p, v = _xyz(recs, kp), _xyz(recs, kv)
        add(f"preview_beats_paper_{sc}", {"paper_mode_rmse_xyz": p, "preview_rmse_xyz": v,
                                          "holds": bool(v < p)}, kv, kp, "preview")
    pid = _xyz(recs, "pid/circle")
    tuned = _xyz(recs, "pid-tuned/circle")
    for mode in MODES:
        km = final_key("circle", mode, s)
        m = _xyz(recs, km)
        add(f"mpc_{mode}_beats_pid_circle", {"mpc_rmse_xyz": m, "pid_rmse_xyz": pid,
                                             "holds": bool(m < pid)}, km, "pid/circle", mode)
        add(f"mpc_{mode}_beats_tuned_pid_circle",
            {"mpc_rmse_xyz": m, "tuned_pid_rmse_xyz": tuned, "holds": bool(m < tuned)},
            km, "pid-tuned/circle", mode)
    return out


# --------------------------------------------------------------------------- certificate
def certificate_summary(cert: Mapping[str, Any]) -> dict[str, Any]:
    """A compact view of :func:`quadmpc.analysis.stability.certify`'s result."""
    if not cert.get("available", False):
        return {"status": "unavailable", "reason": cert.get("reason", "")}
    if cert.get("error"):
        return {"status": "failed", "reason": cert["error"]}
    res = cert.get("result", {})
    subs: dict[str, Any] = {}
    for name, sub in (res.get("subsystems") or {}).items():
        if not isinstance(sub, Mapping):
            continue
        ts = sub.get("terminal_set", {}) or {}
        ass = sub.get("assumptions", {}) or {}
        cl = sub.get("closed_loop", {}) or {}
        ctrb = sub.get("controllability", {}) or {}
        subs[name] = {
            "states": sub.get("states"),
            "controllable": ctrb.get("controllable"),
            "terminal_set_converged": ts.get("converged"),
            "terminal_set_facets": len(ts.get("b", ts.get("f", [])) or []) or ts.get("facets"),
            "terminal_set_iterations": ts.get("iterations"),
            "assumptions": {k: (v.get("passed") if isinstance(v, Mapping) else v)
                            for k, v in ass.items()},
            "closed_loop_passed": cl.get("passed"),
            "closed_loop_ran": cl.get("ran"),
        }
    return {"status": "passed" if res.get("all_passed") else "not all checks passed",
            "all_passed": res.get("all_passed"), "settings": res.get("settings", {}),
            "subsystems": subs, "wall_s": cert.get("wall_s")}


# --------------------------------------------------------------------------- the whole report
def _fmt_check(name: str, c: Mapping[str, Any]) -> str:
    return f"{name}: **{'yes' if c['holds'] else 'NO'}** — {c['reason']}"


def _run_length(recs: Mapping[str, RunRecord], s: StudySettings) -> tuple[float, float]:
    """(duration, dt) [s] of the hover runs, from a completed record (defaults 20, 0.05)."""
    r = recs.get(final_key("hover", "paper", s))
    if r is not None and r.t.size > 1:
        return float(r.t[-1]), float(r.t[1] - r.t[0])
    return (s.duration if s.duration is not None else 20.0), 0.05


def build_outputs(out: GuardedOutputDir, s: StudySettings, recs: Mapping[str, RunRecord],
                  cert: Mapping[str, Any], prov: Mapping[str, Any], *, complete: bool,
                  wall_runs_s: float, where: str,
                  say: Callable[[str], None]) -> tuple[dict[str, Any], list[str]]:
    """Write tables, figures, certificate.json, report.md and report.html into ``out``.

    Every file goes through the guarded folder (confined to it, no overwrite without force).

    Returns
    -------
    summary : dict
        The content of ``summary.json`` (the caller adds the total run time and writes it).
    failures : list of str
        One line per run or figure that failed.
    """
    from quadmpc.vehicles.params import QuadrotorParams

    prm = QuadrotorParams()
    hover_thrust = prm.m * prm.g
    t_rep = time.perf_counter()
    failures = [f"run {r.key}: {r.status_text()}" for r in recs.values() if not r.ok]
    htab = horizon_table(recs, s)
    qtab, rtab = weight_table(recs, s, "q"), weight_table(recs, s, "r")
    stab, ctab = scenario_table(recs, s), compare_table(recs, s)
    for name, rows in (("horizon", htab), ("q_study", qtab), ("r_study", rtab),
                       ("scenarios", stab), ("mpc_vs_pid", ctab)):
        write_csv(out.file(f"tables/{name}.csv"), rows)
    t_fig = time.perf_counter()
    figs = draw_figures(out, s, recs, htab, say, failures)
    inter = interactive_views(s, recs)
    t_fig = time.perf_counter() - t_fig
    cert_sum = certificate_summary(cert)
    out.write_text("certificate.json", json.dumps(cert, indent=1, allow_nan=False,
                                                  default=str) + "\n")
    chk = checks(recs, s)
    per_run = collect(recs.values())
    flight = merge_checks(per_run)
    dur = f"{s.duration:g} s" if s.duration is not None else "20 s (the scenario files)"
    run_len, dt = _run_length(recs, s)
    compare_recs = {"MPC paper": recs.get(final_key("circle", "paper", s)),
                    "MPC preview": recs.get(final_key("circle", "preview", s)),
                    "PID Table III": recs.get("pid/circle"),
                    "PID tuned": recs.get("pid-tuned/circle"), "LQR": recs.get("lqr/circle")}
    hover_use = constraint_usage(recs.get(final_key("hover", "paper", s)), hover_thrust)

    def fig(name: str, caption: str) -> list[Any]:
        return [Figure(figs[name], caption)] if name in figs else [
            Para(f"*(figure {name} could not be drawn; see 'Runs that failed')*")]

    def inter_block(sc: str) -> list[Any]:
        if sc in inter:
            return [RawHTML(inter[sc], "")]
        return [RawHTML("<p><em>Interactive 3-D view not available (install the optional "
                        "extra: <code>pip install quadmpc[plotly]</code>).</em></p>")]

    v = prov.get("versions", {})
    kind = ("**quick mode** (short runs, fewer points: not the full study)" if s.quick
            else "full study")
    n_failed_runs = len([f for f in failures if f.startswith("run")])
    flight_line = (f"Along every reproduced MPC run ({flight['runs']} runs, {flight['steps']} "
                   f"steps, measured): {feasibility_text(flight)}; largest relative cost "
                   f"change {fmt_num(flight['max_relative_increase'])} "
                   f"({flight['increase_steps']} steps with an increase above "
                   f"{flight['decrease_tol']:g}).") if flight["runs"] else \
        "Along the reproduced runs: no MPC run completed, nothing measured."
    hover_bind = (f"In the hover run (paper mode, N = {s.final_horizon}) "
                  f"{usage_text(hover_use)}: "
                  + ("a bound binds" if hover_use["binds"] else "no bound binds")
                  + f" (threshold {BIND_FRACTION:.0%}).") \
        if math.isfinite(hover_use["fraction"]) else \
        "The hover run failed: no constraint usage measured."
    blocks: list[Any] = [
        Para("The numerical study of §V of *A Model Predictive Control Approach for Trajectory "
             "Tracking of a Quadrotor* (Chen & Inna Kedege), reproduced in closed loop on the "
             "nonlinear plant with quadmpc, side by side with the paper's numbers — then "
             "improved with reference preview. Frame: **NED, z points down** (an altitude of "
             "4 m is z = −4 m)."),
        Para(f"Run: `{prov.get('command', '')}` — "
             f"{kind}, "
             f"{sum(1 for r in recs.values())} runs {where}; simulations "
             f"{wall_runs_s:.1f} s wall time (the runs and the certificate; the whole command "
             "with figures and report: `runtime_s` in summary.json); "
             f"quadmpc {v.get('quadmpc')}, git {prov.get('git_revision') or 'n/a'}, "
             f"seed {prov.get('seed')}, {prov.get('utc')}."
             + ("" if complete else " **Incomplete: the reproduction was interrupted; "
                "missing runs are marked.**")),
        Heading("Headline results"),
        Bullets([
            _fmt_check("Preview mode beats the paper's constant-target mode on the circle",
                       chk["preview_beats_paper_circle"]),
            _fmt_check("Preview mode beats the paper's constant-target mode on the helix",
                       chk["preview_beats_paper_helix"]),
            _fmt_check("MPC (paper mode) beats PID (Table III gains) on the circle",
                       chk["mpc_paper_beats_pid_circle"]),
            _fmt_check("MPC (preview mode) beats PID (Table III gains) on the circle",
                       chk["mpc_preview_beats_pid_circle"]),
            _fmt_check("Beyond the paper — MPC (paper mode) beats the PID's `tuned` preset "
                       "on the circle", chk["mpc_paper_beats_tuned_pid_circle"]),
            _fmt_check("Beyond the paper — MPC (preview mode) beats the PID's `tuned` preset",
                       chk["mpc_preview_beats_tuned_pid_circle"]),
            *([f"*Quick mode: {dur} runs average mostly the start-up transient; the claims "
               "are about the full 20 s runs (`quadmpc reproduce` without `--quick`).*"]
              if s.quick else []),
            f"Stability certificate (§IV): {cert_sum.get('status')} — for the regulation MPC "
            "with terminal set on the linear subsystems, not the tracking MPC flown here "
            "(see its section).",
            flight_line,
            f"Runs that failed or stopped early: {n_failed_runs} of {len(recs)}.",
        ]),
        Heading("Set-up"),
        setup_block(s),
        Para("Controller: the paper's four decoupled MPCs (X, Y, Z, Yaw) with Table I's state "
             "and input boxes, DARE terminal cost; `paper` mode = the constant optimal target "
             "of eqs 28–33, `preview` mode = the reference sampled over the horizon. PID: the "
             "cascaded position/angle/motor loops with Table III's gains "
             f"(position {PAPER_TABLE_III['position']}, angle {PAPER_TABLE_III['angle']}, "
             f"motor {PAPER_TABLE_III['motor']} as K_P, K_I, K_D) — the paper's row — and, "
             "beyond the paper, its `tuned` preset. RMSE over every sample of the run, "
             "start-up transient included."),
        Heading("Table II — prediction horizon N"),
        *table_ii_blocks(htab, s),
        *fig("horizon", "RMSE (norm over x, y, z) vs N (categorical axis); the paper's values "
                        "from Table II. Identical curves are drawn with open and filled "
                        "markers, dodged sideways."),
        Bullets(horizon_findings(htab, s.horizons, s.horizon_variants(), SCENARIOS)),
        Para("Why N can have no effect: with the DARE terminal cost of eq. 22 and constraints "
             "that stay inactive, a finite-horizon MPC equals the infinite-horizon LQR for "
             "every N; N can matter only where a bound binds. " + hover_bind
             + " The 'no terminal cost' rows (full study only) show the N-dependence of an "
             "MPC without that terminal cost. Our hover x error is zero: the paper's hover "
             "'X' row is our y (erratum 1, mapped in the table)."),
        Heading("Figs 3–5 — cost weights Q and R"),
        Para("The paper tunes Q = s·I (R = I) and R = s·I (Q = I) for "
             "s ∈ {0.001, 0.01, 0.1, 1, 10} and keeps Q = R = I. We run the hover scenario "
             "(a set-point response, so settling and overshoot are defined). For a constant "
             "reference the two MPC modes coincide, as the tables show. The paper plots "
             "'x, z and ψ'; with the corrected pairing (erratum 1) the 40° roll moves y, so we "
             "plot y, z and φ. In Figs 3–5 each weight has its own line style and width "
             "(widest first), so that coinciding curves stay visible; the legend names a "
             "curve identical to another to plotting precision, a column title a column."),
        weight_block(qtab, "q", run_len, dt),
        *fig("fig03_q_study", "Fig. 3 — state trajectories for different Q (R = I)."),
        weight_block(rtab, "r", run_len, dt),
        Bullets(weight_findings(qtab, rtab)),
        *fig("fig04_r_study", "Fig. 4 — state trajectories for different R (Q = I)."),
        *fig("fig05_r_rotor", "Fig. 5 — rotor 1 speed for different R; top: the window in "
                              "which the speeds move, bottom: the whole run."),
        Heading("Figs 6–10 — hover, circle and helix"),
        scenario_block(stab, s.final_horizon),
        *fig("fig06_hover_states", "Fig. 6 — hover stability (y, z, roll)."),
        *fig("fig07_circle_states", "Fig. 7 — states for circular trajectory tracking."),
        *fig("fig08_circle_3d", "Fig. 8 — circular trajectory tracking (3-D, equal scales "
                                "on x, y and z)."),
        *inter_block("circle"),
        *fig("fig09_helix_states", "Fig. 9 — states for helical trajectory tracking."),
        *fig("fig10_helix_3d", "Fig. 10 — helical trajectory tracking (3-D, equal scales)."),
        *inter_block("helix"),
        Heading("Table IV, Figs 11–12 — MPC vs PID on the circle"),
        compare_block(ctab),
        Bullets(compare_findings(ctab, compare_recs, hover_thrust)),
        *fig("fig11_mpc_vs_pid", "Fig. 11 — comparison results (positions). Each panel's "
                                 "range is set by the controllers whose error does not grow; "
                                 "one whose error grows is noted in the panel and shown at "
                                 "full range in the bottom panel (log scale)."),
        *fig("fig12_mpc_vs_pid_path", "Fig. 12 — trajectory tracking comparison (error on a "
                                      "log scale)."),
        Heading("Why our numbers differ from the paper's"),
        Bullets([w.format(duration=dur) for w in WHY_DIFFERENT]),
        Heading("Stability certificate (§IV)"),
        *certificate_blocks(cert_sum),
        Heading("Along every reproduced run: feasibility and cost decrease", 3),
        *flight_check_blocks(flight, per_run),
        Heading("Errata applied"),
        Bullets(list(ERRATA)),
        Heading("Runs that failed"),
        (Bullets(failures) if failures else Para("None: every run completed.")),
        Heading("Provenance"),
        Table(["item", "value"],
              [["command", f"`{prov.get('command', '')}`"], ["git revision",
               str(prov.get("git_revision") or "n/a (not run from a git checkout)")],
               ["seed", str(prov.get("seed"))], ["platform", str(prov.get("platform"))],
               ["time", str(prov.get("utc"))],
               *[[k, str(val) if val else "not installed"] for k, val in v.items()]]),
        Para("Files: `tables/*.csv` (every table), `figures/*.png` (with `*.axes.json`: each "
             "figure's axis ranges and ticks), `runs/*.json` (metrics of each run), "
             "`certificate.json`, `summary.json` (every number of this report)."),
    ]
    title = "quadmpc — reproduction of the paper's §V" + (" (quick)" if s.quick else "")
    out.write_text("report.md", f"# {title}\n\n" + to_markdown(blocks))
    scripts: list[str] = []
    if inter:
        try:
            from plotly.offline import get_plotlyjs

            scripts.append(get_plotlyjs())
        except ImportError:  # pragma: no cover - inter is empty without plotly
            pass
    out.write_text("report.html", to_html(blocks, title, out.root, scripts))
    timings = {"runs_s": wall_runs_s, "figures_s": t_fig,
               "report_s": time.perf_counter() - t_fig - t_rep}
    summary = {
        "title": title, "quick": s.quick, "complete": complete,
        "settings": {"duration_s": s.duration, "horizons": list(s.horizons),
                     "weights": list(s.weights), "final_horizon": s.final_horizon,
                     "seed": s.seed, "where": where},
        "provenance": dict(prov),
        "checks": chk,
        "tables": {"horizon": htab, "q_study": qtab, "r_study": rtab, "scenarios": stab,
                   "mpc_vs_pid": ctab},
        "paper": {"table_ii": {sc: {a: list(v) for a, v in d.items()}
                               for sc, d in PAPER_TABLE_II.items()},
                  "table_iv": PAPER_TABLE_IV, "table_iii": PAPER_TABLE_III,
                  "horizons": list(PAPER_HORIZONS)},
        "certificate": {**cert_sum, "scope": CERTIFICATE_SCOPE},
        "flight_check": flight,
        "figures": figs, "interactive": sorted(inter),
        "failures": failures,
        "runs": {k: {"status": r.status_text(), "wall_s": r.wall_s} for k, r in recs.items()},
        "timings_s": timings,
    }
    return summary, failures
