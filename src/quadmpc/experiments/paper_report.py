"""Turn the reproduction's runs into tables, figures, ``report.md``, ``report.html`` and the
summary — side by side with the paper's published numbers (:mod:`.paper_data`)."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .paper_data import PAPER_HORIZONS, PAPER_TABLE_II, PAPER_TABLE_III, PAPER_TABLE_IV
from .report import Bullets, Figure, Heading, Para, RawHTML, Table, fmt_num, to_html, to_markdown
from .studies import (
    MODES,
    SCENARIOS,
    RunRecord,
    StudySettings,
    compare_table,
    final_key,
    horizon_table,
    scenario_table,
    weight_key,
    weight_table,
)

__all__ = ["ERRATA", "build_outputs", "certificate_summary", "checks"]

ERRATA: tuple[str, ...] = (
    "**System-X and System-Y are swapped in the paper.** The linearization gives "
    "v̇x = −g·θ and v̇y = +g·φ, so X is (θ, q, vx, x) driven by τy and Y is (φ, p, vy, y) "
    "driven by τx. We use the corrected pairing; a roll disturbance therefore moves *y*.",
    "**Frame.** Eq. 5 (v̇z = g − ft/m·cφcθ) is z-down (NED). Every figure says so; an altitude "
    "of 4 m is z = −4 m.",
    "**ft ∈ [−10, 10] N is a deviation from hover thrust** (δft = ft − mg), else hover would "
    "be infeasible; the plant also saturates rotor speeds (0 ≤ ω ≤ ω_max) through the mixing.",
    "**Table I has typos** (repeated rows, 'τz max' twice); the box used lists every state and "
    "input once.",
    "**No physical parameters are given.** We use Bresciani (2008), the source of the PID "
    "gains: m = 1 kg, Ix = Iy = 8.1e-3, Iz = 14.2e-3 kg·m², b = 54.2e-6 N·s², "
    "d = 1.1e-6 N·m·s², L = 0.24 m, and ω_max = 400 rad/s.",
    "**No sample time, horizon time, trajectory or duration is given.** Ts = 0.05 s, 20 s runs, "
    "a 1 m circle at 0.5 rad/s, the helix = that circle climbing 0.1 m/s, hover = 40° initial "
    "roll and z_ref = 4 m up.",
    "**The constant-target selector (eqs 28–33) lags moving references**: each subsystem is a "
    "chain of integrators, so its steady states have zero velocity. We reproduce it as "
    "`mode = \"paper\"` and add `mode = \"preview\"` (a time-varying target per stage).",
    "**The paper replays saved MPC inputs on the nonlinear model** (§V). We run true closed "
    "loop on the nonlinear plant (a linear-plant mode exists for comparison).",
)
"""The paper's errors and omissions and what we do (design note §2), one line each."""

WHY_DIFFERENT: tuple[str, ...] = (
    "**Parameters the paper omits** (mass, inertia, rotor constants, rotor speed limit): ours "
    "are Bresciani's (erratum 5). Any other choice changes every number.",
    "**Our Ts, durations and trajectories** (erratum 6): RMSE scales with the radius and "
    "angular speed of the circle and with the run length over which the start-up transient "
    "is averaged; the paper states none of them. Ours: Ts = 0.05 s, circle r = 1 m at "
    "0.5 rad/s starting at rest on it, helix climbing 0.1 m/s, runs of {duration}.",
    "**Corrected subsystem pairing** (erratum 1): the paper's X/Y are swapped. In the hover "
    "test the 40° roll accelerates the vehicle sideways along *y* (v̇y = g·φ), so our y error "
    "is not small. The paper's tiny hover X/Y errors cannot come from a closed-loop "
    "nonlinear run with a 40° roll (the roll tilts the thrust sideways); the paper does not "
    "say how they were obtained.",
    "**Closed loop rather than replay** (erratum 8): the paper applies inputs computed on the "
    "linear model to the nonlinear model; we close the loop on the nonlinear plant every Ts, "
    "with rotor saturation.",
    "**Table I's velocity box (|v| ≤ 1 m/s) binds** in the 4 m climb and limits how fast z can "
    "converge; the hover z RMSE is dominated by that ramp, whatever N.",
    "**Paper mode lags by construction**: a constant target per solve has zero velocity, so "
    "the vehicle trails the moving reference; the preview mode removes most of that lag. "
    "The paper's ≈0.25 m per axis on the circle is consistent with such a lag.",
)


# --------------------------------------------------------------------------- checks
def _xyz(recs: Mapping[str, RunRecord], key: str) -> float:
    r = recs.get(key)
    return r.rmse("xyz") if r is not None and r.ok else math.nan


def checks(recs: Mapping[str, RunRecord], s: StudySettings) -> dict[str, Any]:
    """The claims the report checks: preview beats paper mode on the moving references,
    and MPC beats PID on the circle (3-D position RMSE of the final design)."""
    out: dict[str, Any] = {}
    for sc in ("circle", "helix"):
        p, v = _xyz(recs, final_key(sc, "paper", s)), _xyz(recs, final_key(sc, "preview", s))
        out[f"preview_beats_paper_{sc}"] = {"paper_mode_rmse_xyz": p, "preview_rmse_xyz": v,
                                            "holds": bool(v < p)}
    pid = _xyz(recs, "pid/circle")
    tuned = _xyz(recs, "pid-tuned/circle")
    for mode in MODES:
        m = _xyz(recs, final_key("circle", mode, s))
        out[f"mpc_{mode}_beats_pid_circle"] = {"mpc_rmse_xyz": m, "pid_rmse_xyz": pid,
                                               "holds": bool(m < pid)}
        out[f"mpc_{mode}_beats_tuned_pid_circle"] = {"mpc_rmse_xyz": m,
                                                     "tuned_pid_rmse_xyz": tuned,
                                                     "holds": bool(m < tuned)}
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


# --------------------------------------------------------------------------- figures
def _figures(root: Path, s: StudySettings, recs: Mapping[str, RunRecord],
             htable: Sequence[Mapping[str, Any]], say: Callable[[str], None],
             failures: list[str]) -> dict[str, str]:
    """Draw every figure; returns name → relative path for those that were written."""
    from .. import plots_paper as pp
    from ..params import QuadrotorParams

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
               pp.Trace("PID (tuned)", recs["pid-tuned/circle"], "-."),
               pp.Trace("LQR", recs["lqr/circle"], ":")]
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
            "Fig. 11 — MPC vs PID on the circle: positions")),
        ("fig12_mpc_vs_pid_path", lambda p: pp.fig_xy_compare(
            compare, p, "Fig. 12 — MPC vs PID on the circle: path and error")),
    ]
    for name, draw in specs:
        rel = f"figures/{name}.png"
        try:
            draw(root / rel)
            made[name] = rel
        except Exception as exc:
            failures.append(f"figure {name}: {type(exc).__name__}: {exc}")
            say(f"  figure {name} failed: {exc}")
    return made


def _interactive(s: StudySettings, recs: Mapping[str, RunRecord]) -> dict[str, str]:
    from .. import plots_paper as pp

    out: dict[str, str] = {}
    for sc in ("circle", "helix"):
        traces = [pp.Trace(f"MPC {m} mode", recs[final_key(sc, m, s)]) for m in MODES]
        if sc == "circle":
            traces.append(pp.Trace("PID", recs["pid/circle"]))
        try:
            div = pp.plotly_3d(traces, f"{sc} — interactive 3-D view")
        except Exception:  # an optional extra must never break the report
            div = None
        if div is not None:
            out[sc] = div
    return out


# --------------------------------------------------------------------------- tables as blocks
def _table_ii_blocks(rows: Sequence[Mapping[str, Any]], s: StudySettings) -> list[Any]:
    cols = ["scenario", "axis", "source", *[f"N={n}" for n in s.horizons]]
    body = []
    for sc in SCENARIOS:
        for a in ("x", "y", "z"):
            paper = [fmt_num(PAPER_TABLE_II[sc][a][PAPER_HORIZONS.index(n)])
                     if n in PAPER_HORIZONS else "—" for n in s.horizons]
            body.append([sc, a, "paper (Table II)", *paper])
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
    return [Table(cols, body, "Table II — RMS position error [m], paper vs ours (both MPC "
                              "modes). † = the run did not complete (see 'Runs that failed'). "
                              "The paper's axes are printed as published (its X/Y are swapped, "
                              "erratum 1).")]


def _weight_blocks(rows: Sequence[Mapping[str, Any]], which: str) -> Table:
    cols = [f"{which.upper()} scale", "mode", "RMSE y [m]", "RMSE z [m]", "z settling [s]",
            "z overshoot [%]", "max |y| [m]", "effort ∫‖u−ū‖²dt", "ω1 range [rad/s]", "status"]
    body = [[fmt_num(r["scale"]), r["mode"], fmt_num(r["rmse_y"]), fmt_num(r["rmse_z"]),
             fmt_num(r["settling_z_s"]), fmt_num(r["overshoot_z_pct"]), fmt_num(r["max_abs_y_m"]),
             fmt_num(r["effort"]), f"{fmt_num(r['omega1_min'])} – {fmt_num(r['omega1_max'])}",
             r["status"]] for r in rows]
    fixed = "R = I" if which == "q" else "Q = I"
    return Table(cols, body, f"{which.upper()} study on hover ({fixed}); settling to 2 % of "
                             "the 4 m step; '—' = did not settle within the run")


def _compare_block(rows: Sequence[Mapping[str, Any]]) -> Table:
    cols = ["controller", "source", "RMSE x [m]", "RMSE y [m]", "RMSE z [m]", "RMSE xyz [m]",
            "median solve [µs]", "status"]
    body: list[list[str]] = []
    for name in ("PID", "MPC"):
        p = PAPER_TABLE_IV[name]
        body.append([name, "paper (Table IV)", fmt_num(p["x"]), fmt_num(p["y"]), fmt_num(p["z"]),
                     fmt_num(math.sqrt(p["x"] ** 2 + p["y"] ** 2 + p["z"] ** 2)), "—", ""])
    for r in rows:
        label = r["controller"] + (f", {r['mode']} mode" if r["controller"] == "MPC" else
                                   ", tuned preset" if r["mode"] == "tuned" else
                                   ", Table III gains" if r["controller"] == "PID" else "")
        body.append([label, "ours", fmt_num(r["rmse_x"]), fmt_num(r["rmse_y"]),
                     fmt_num(r["rmse_z"]), fmt_num(r["rmse_xyz"]), fmt_num(r["solve_median_us"]),
                     r["status"]])
    return Table(cols, body, "Table IV — MPC vs PID on the circle (solve time is wall clock, "
                             "this machine)")


def _scenario_block(rows: Sequence[Mapping[str, Any]]) -> Table:
    cols = ["scenario", "mode", "RMSE x", "RMSE y", "RMSE z", "RMSE xyz", "max err x",
            "max err y", "max err z", "median solve [µs]", "status"]
    body = [[r["scenario"], r["mode"], *(fmt_num(r[f"rmse_{a}"]) for a in ("x", "y", "z", "xyz")),
             *(fmt_num(r[f"max_error_{a}"]) for a in ("x", "y", "z")),
             fmt_num(r["solve_median_us"]), r["status"]] for r in rows]
    return Table(cols, body, "Final design (N = 20, Q = R = I) on the three scenarios [m]")


def _setup_block(s: StudySettings) -> Table:
    from .scenario import load_scenario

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


def _certificate_blocks(summary: Mapping[str, Any]) -> list[Any]:
    st = summary.get("status")
    if st in ("unavailable", "failed"):
        return [Para(f"Certificate {st}: {summary.get('reason', '')}")]
    blocks: list[Any] = [Para(
        f"Decoupled MPC, N = {summary.get('settings', {}).get('horizon', '?')}, Q = R = I, "
        f"DARE terminal cost, terminal set invariant under the LQR law; computed by "
        f"`quadmpc.analysis.stability.certify` in {fmt_num(summary.get('wall_s'))} s. "
        f"**Overall: {st}.** The full certificate is in `certificate.json`; "
        "`quadmpc stability` shows it in detail.")]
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


def _horizon_comments(rows: Sequence[Mapping[str, Any]], s: StudySettings) -> list[str]:
    """One line per scenario and variant: how the 3-D RMSE changes from the smallest to the
    largest N (measured, not asserted)."""
    lo, hi = min(s.horizons), max(s.horizons)
    val = {(r["scenario"], r["mode"], r["terminal"], r["horizon"]): float(r["rmse_xyz"])
           for r in rows}
    out = []
    for sc in SCENARIOS:
        parts = []
        for mode, term in s.horizon_variants():
            a, b = val[(sc, mode, term, lo)], val[(sc, mode, term, hi)]
            name = f"{mode}" + ("" if term == "cost" else ", no terminal cost")
            if math.isfinite(a) and math.isfinite(b):
                change = ("unchanged" if abs(a - b) <= 1e-3 * max(abs(a), 1e-12)
                          else f"{(b - a) / a:+.0%}")
                parts.append(f"{name}: {fmt_num(a)} → {fmt_num(b)} m ({change})")
            else:
                parts.append(f"{name}: — (a run failed)")
        out.append(f"**{sc}**, RMSE ‖xyz‖ from N = {lo} to N = {hi}: " + "; ".join(parts))
    return out


def _compare_comment(rows: Sequence[Mapping[str, Any]]) -> str:
    """What Table IV shows, with the measured numbers."""
    v = {(r["controller"], r["mode"]): float(r["rmse_xyz"]) for r in rows}
    mp, mv = v.get(("MPC", "paper"), math.nan), v.get(("MPC", "preview"), math.nan)
    pid, tuned = v.get(("PID", ""), math.nan), v.get(("PID", "tuned"), math.nan)
    lqr = v.get(("LQR", ""), math.nan)
    return (
        f"3-D RMSE: MPC paper mode {fmt_num(mp)} m, preview mode {fmt_num(mv)} m; PID with "
        f"Table III's gains {fmt_num(pid)} m, with the softer `tuned` position gains "
        f"{fmt_num(tuned)} m; LQR {fmt_num(lqr)} m. Table III's position gains are too stiff "
        "for the cascade at Ts = 0.05 s: the PID oscillates (the paper also reports a "
        "sustained oscillation; see docs/pid.md). The paper-mode MPC's error is the steady "
        "lag of its constant target, not a tuning issue; preview removes it. On this gentle "
        "circle no constraint binds, so the MPC with its DARE terminal cost acts like the LQR "
        "(which here tracks a feed-forward target too): the MPC's advantage is that it "
        "*keeps* the constraints when they bind (hover recovery, Table II).")


# --------------------------------------------------------------------------- the whole report
def _fmt_check(name: str, c: Mapping[str, Any]) -> str:
    vals = [f"{k} = {fmt_num(v)}" for k, v in c.items() if k != "holds"]
    return f"{name}: **{'yes' if c['holds'] else 'NO'}** ({', '.join(vals)})"


def build_outputs(root: Path, s: StudySettings, recs: Mapping[str, RunRecord],
                  cert: Mapping[str, Any], prov: Mapping[str, Any], *, complete: bool,
                  wall_runs_s: float, where: str, say: Callable[[str], None]) -> Any:
    """Write tables, figures, certificate.json, report.md and report.html; return the
    :class:`~quadmpc.experiments.reproduce.ReproduceOutcome` (summary not yet written)."""
    from .reproduce import ReproduceOutcome, write_csv

    t_rep = time.perf_counter()
    failures = [f"run {r.key}: {r.status_text()}" for r in recs.values() if not r.ok]
    htab = horizon_table(recs, s)
    qtab, rtab = weight_table(recs, s, "q"), weight_table(recs, s, "r")
    stab, ctab = scenario_table(recs, s), compare_table(recs, s)
    for name, rows in (("horizon", htab), ("q_study", qtab), ("r_study", rtab),
                       ("scenarios", stab), ("mpc_vs_pid", ctab)):
        write_csv(root / "tables" / f"{name}.csv", rows)
    t_fig = time.perf_counter()
    figs = _figures(root, s, recs, htab, say, failures)
    inter = _interactive(s, recs)
    t_fig = time.perf_counter() - t_fig
    cert_sum = certificate_summary(cert)
    (root / "certificate.json").write_text(json.dumps(cert, indent=1, allow_nan=False,
                                                      default=str) + "\n")
    chk = checks(recs, s)
    dur = f"{s.duration:g} s" if s.duration is not None else "20 s (the scenario files)"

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
    blocks: list[Any] = [
        Para("The numerical study of §V of *A Model Predictive Control Approach for Trajectory "
             "Tracking of a Quadrotor* (Chen & Inna Kedege), reproduced in closed loop on the "
             "nonlinear plant with quadmpc, side by side with the paper's numbers — then "
             "improved with reference preview. Frame: **NED, z points down** (an altitude of "
             "4 m is z = −4 m)."),
        Para(f"Run: `{prov.get('command', '')}` — "
             f"{kind}, "
             f"{sum(1 for r in recs.values())} runs on {where}, {wall_runs_s:.1f} s; "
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
            _fmt_check("MPC (paper mode) beats PID on the circle",
                       chk["mpc_paper_beats_pid_circle"]),
            _fmt_check("MPC (preview mode) beats PID on the circle",
                       chk["mpc_preview_beats_pid_circle"]),
            _fmt_check("Beyond the paper — MPC (paper mode) beats a better-tuned PID (softer "
                       "position gains) on the circle",
                       chk["mpc_paper_beats_tuned_pid_circle"]),
            _fmt_check("Beyond the paper — MPC (preview mode) beats the better-tuned PID",
                       chk["mpc_preview_beats_tuned_pid_circle"]),
            *(["*Quick mode: 8 s runs average mostly the start-up transient; the claims are "
               "about the full 20 s runs (`quadmpc reproduce` without `--quick`).*"]
              if s.quick else []),
            f"Stability certificate (§IV): {cert_sum.get('status')}.",
            f"Runs that failed or stopped early: {n_failed_runs} of {len(recs)}.",
        ]),
        Heading("Set-up"),
        _setup_block(s),
        Para("Controller: the paper's four decoupled MPCs (X, Y, Z, Yaw) with Table I's state "
             "and input boxes, DARE terminal cost; `paper` mode = the constant optimal target "
             "of eqs 28–33, `preview` mode = the reference sampled over the horizon. PID: the "
             "cascaded position/angle/motor loops with Table III's gains "
             f"(position {PAPER_TABLE_III['position']}, angle {PAPER_TABLE_III['angle']}, "
             f"motor {PAPER_TABLE_III['motor']} as K_P, K_I, K_D). RMSE over every sample of "
             "the run, start-up transient included."),
        Heading("Table II — prediction horizon N"),
        *_table_ii_blocks(htab, s),
        *fig("horizon", "RMSE (norm over x, y, z) vs N; the paper's values from Table II."),
        Bullets(_horizon_comments(htab, s)),
        Para("Reading: the paper finds N = 3 and 5 clearly worse and N = 10 ≈ 20. With the "
             "DARE terminal cost of eq. 22 and constraints that stay inactive, a finite-horizon "
             "MPC *equals* the infinite-horizon LQR for every N, so on the circle and helix our "
             "N has (almost) no effect; N matters only where constraints bind — the hover "
             "recovery from 40° roll against |φ| ≤ 45° and the 4 m climb against |vz| ≤ 1 m/s. "
             "The paper's N-dependence on the circle is what an MPC without that terminal cost "
             "shows (the 'no terminal cost' rows, full run only). Our hover 'x' is zero: the "
             "paper's hover X/Y rows correspond to our y (erratum 1)."),
        Heading("Figs 3–5 — cost weights Q and R"),
        Para("The paper tunes Q = s·I (R = I) and R = s·I (Q = I) for "
             "s ∈ {0.001, 0.01, 0.1, 1, 10} and keeps Q = R = I. We run the hover scenario "
             "(a set-point response, so settling and overshoot are defined). For a constant "
             "reference the two MPC modes coincide, as the tables show. The paper plots "
             "'x, z and ψ'; with the corrected pairing (erratum 1) the 40° roll moves y, so we "
             "plot y, z and φ."),
        _weight_blocks(qtab, "q"),
        *fig("fig03_q_study", "Fig. 3 — state trajectories for different Q (R = I)."),
        _weight_blocks(rtab, "r"),
        Para("Scaling Q and R together leaves the MPC's optimal input unchanged (only Q/R "
             "matters, up to the slack penalty of the softened state constraints), so "
             "R = s·I with Q = I behaves like Q = I/s with R = I — compare the rows of the two "
             "tables. The paper's observation that R 'only has a small influence' is therefore "
             "not a property of the controller; in our runs R matters as much as Q does."),
        *fig("fig04_r_study", "Fig. 4 — state trajectories for different R (Q = I)."),
        *fig("fig05_r_rotor", "Fig. 5 — rotor 1 speed for different R."),
        Heading("Figs 6–10 — hover, circle and helix"),
        _scenario_block(stab),
        *fig("fig06_hover_states", "Fig. 6 — hover stability (y, z, roll)."),
        *fig("fig07_circle_states", "Fig. 7 — states for circular trajectory tracking."),
        *fig("fig08_circle_3d", "Fig. 8 — circular trajectory tracking (3-D)."),
        *inter_block("circle"),
        *fig("fig09_helix_states", "Fig. 9 — states for helical trajectory tracking."),
        *fig("fig10_helix_3d", "Fig. 10 — helical trajectory tracking (3-D)."),
        *inter_block("helix"),
        Heading("Table IV, Figs 11–12 — MPC vs PID on the circle"),
        _compare_block(ctab),
        Para(_compare_comment(ctab)),
        *fig("fig11_mpc_vs_pid", "Fig. 11 — comparison results (positions)."),
        *fig("fig12_mpc_vs_pid_path", "Fig. 12 — trajectory tracking comparison."),
        Heading("Why our numbers differ from the paper's"),
        Bullets([w.format(duration=dur) for w in WHY_DIFFERENT]),
        Heading("Stability certificate (§IV)"),
        *_certificate_blocks(cert_sum),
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
        Para("Files: `tables/*.csv` (every table), `figures/*.png`, `runs/*.json` (metrics of "
             "each run), `certificate.json`, `summary.json` (every number of this report)."),
    ]
    title = "quadmpc — reproduction of the paper's §V" + (" (quick)" if s.quick else "")
    (root / "report.md").write_text(f"# {title}\n\n" + to_markdown(blocks))
    scripts: list[str] = []
    if inter:
        try:
            from plotly.offline import get_plotlyjs

            scripts.append(get_plotlyjs())
        except ImportError:  # pragma: no cover - inter is empty without plotly
            pass
    (root / "report.html").write_text(to_html(blocks, title, root, scripts))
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
        "certificate": cert_sum,
        "figures": figs, "interactive": sorted(inter),
        "failures": failures,
        "runs": {k: {"status": r.status_text(), "wall_s": r.wall_s} for k, r in recs.items()},
        "timings_s": timings,
    }
    return ReproduceOutcome(root, summary, failures, complete)
