"""Readable tables (Markdown) from a ``bench.json`` dictionary."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["markdown"]

_LABELS = {
    "quadmpc": "quadmpc step (ours)",
    "daqp_bare": "bare daqp calls (warm)",
    "daqp_cold": "bare daqp.solve (cold)",
    "lqr_law": "LQR law u = K e (floor)",
    "cvxpy_osqp": "CVXPY + OSQP",
    "cvxpy_clarabel": "CVXPY + CLARABEL",
    "casadi_ipopt": "CasADi Opti + IPOPT",
    "casadi_qpoases": "CasADi Opti + qpOASES",
}


def _num(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    v = float(v)
    if v == 0:
        return "0"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    return f"{v:.{digits}g}"


def markdown(res: dict[str, Any]) -> str:
    """The benchmark as Markdown: per-step times, agreement, ratios, throughput, targets."""
    ctl = res["controllers"]
    keys = list(ctl)
    cfg = res["config"]
    m = res["machine"]
    lines = ["# quadmpc benchmark" + (" (quick: smoke test, numbers not meaningful)"
                                      if res.get("quick") else ""), ""]
    any_c = next(iter(ctl.values()), None)
    if any_c is not None:
        rr = any_c["recorded_run"]
        lines.append(f"Workload: `{rr['scenario']}` scenario on the nonlinear plant, "
                     f"N = {cfg['horizon']}, Ts = {any_c['dt']} s; each configuration's own "
                     f"closed-loop run of {rr['steps']} steps replayed by every contender, "
                     f"{cfg['repeats']} times (peers {cfg['peer_repeats']}), contenders "
                     "interleaved.")
    load = m.get("load_average")
    lines.append(f"Machine: {m['cpus']} CPUs, Python {m['python']}, load average "
                 f"{_num(load[0]) if load else '–'} at start, "
                 f"{_num(m['load_average_end'][0]) if m.get('load_average_end') else '–'}"
                 " at end.")
    lines += ["", "## Time per control step [µs], median / p99", ""]
    head = "| contender | " + " | ".join(k.replace("_", " ") for k in keys) + " |"
    lines += [head, "|---" * (len(keys) + 1) + "|"]
    names: list[str] = []
    for c in ctl.values():
        for n in c["contenders"]:
            if n not in names:
                names.append(n)
    def timing_rows(field: str) -> list[str]:
        rows = []
        for n in names:
            cells = []
            for k in keys:
                e = ctl[k]["contenders"].get(n)
                cells.append("skipped" if e is None else
                             f"{_num(e[field]['median'])} / {_num(e[field]['p99'])}")
            rows.append(f"| {_LABELS.get(n, n)} | " + " | ".join(cells) + " |")
        return rows

    lines += timing_rows("step_us")
    lines += ["", "CPU time of the stepping thread (``thread_time``: what the step costs when the "
              "core is not lent to another process) [µs], median / p99:", "", head,
              "|---" * (len(keys) + 1) + "|"]
    lines += timing_rows("step_cpu_us")
    lines += ["", "## First move agreement with ours, max |Δu| over the run "
              f"(tolerance {cfg['agreement_tol']:g})", ""]
    lines += [head, "|---" * (len(keys) + 1) + "|"]
    for n in names:
        if n in ("quadmpc", "lqr_law"):
            continue
        cells = []
        for k in keys:
            e = ctl[k]["contenders"].get(n)
            if e is None:
                cells.append("skipped")
                continue
            a = e["agreement"]
            cells.append(f"{_num(a['max_abs_diff'], 2)}" + ("" if a["ok"] else
                         f" **FAIL** ({a['steps_over_tol']} steps)"))
        lines.append(f"| {_LABELS.get(n, n)} | " + " | ".join(cells) + " |")
    lines += ["", "## Ratios (medians)", "", head, "|---" * (len(keys) + 1) + "|"]
    rows = [("speedup vs CVXPY + OSQP", lambda c: c["speedup_vs_cvxpy"].get("osqp")),
            ("speedup vs CVXPY + CLARABEL", lambda c: c["speedup_vs_cvxpy"].get("clarabel")),
            ("speedup vs CasADi + IPOPT", lambda c: c["speedup_vs_casadi"].get("ipopt")),
            ("speedup vs CasADi + qpOASES", lambda c: c["speedup_vs_casadi"].get("qpoases")),
            ("ratio to the bare solver", lambda c: c["ratio_to_bare_solver"]),
            ("ratio to the LQR law", lambda c: c["ratio_to_lqr_law"])]
    for label, fn in rows:
        lines.append(f"| {label} | " + " | ".join(_num(fn(ctl[k])) for k in keys) + " |")
    if res.get("skipped"):
        lines += ["", "Skipped: " + "; ".join(res["skipped"])]
    tp = res.get("throughput", {})
    if tp:
        lines += ["", "## Closed loop (simulator + controller)", "",
                  "| controller | wall of one run [s] | run length [s] | µs per step | exit |",
                  "|---|---|---|---|---|"]
        for label, r in tp.get("closed_loop", {}).items():
            lines.append(f"| {label.replace('_', ' ')} | {_num(r['wall_s'])} | "
                         f"{_num(r['duration_s'])} | {_num(r['us_per_step'])} | "
                         f"{r['exit_reason']} |")
        mc = tp.get("monte_carlo")
        if mc:
            lines += ["", f"Monte-Carlo: {mc['runs']} runs of {_num(mc['duration_s'])} s "
                      f"(`{mc['scenario']}`, seeded random initial offsets), results identical "
                      f"across pool sizes: {mc['identical_results']}.", "",
                      f"| workers | wall [s] | runs/s | speed-up | fixed cost [s] | 1000 runs of "
                      f"{_num(mc['duration_s'])} s [s] (fixed once + per-run time) |",
                      "|---|---|---|---|---|---|"]
            for w, v in mc["by_workers"].items():
                lines.append(f"| {w} | {_num(v['wall_s'])} | {_num(v['runs_per_s'])} | "
                             f"{_num(v['speedup'])} | {_num(v.get('fixed_s'))} | "
                             f"{_num(mc['projected_1000_runs_s'][w])} |")
        prof = tp.get("profile")
        if prof:
            lines += ["", "Where one closed-loop run spends its time (cProfile, share of "
                      "`simulate`):", "",
                      "| controller | controller | integrator | reference | metrics | "
                      "bookkeeping |", "|---|---|---|---|---|---|"]
            for label, p in prof.items():
                fr = p["fraction"]
                lines.append(f"| {label.replace('_', ' ')} | " + " | ".join(
                    f"{100 * fr[c]:.0f} %" for c in ("controller", "integrator", "reference",
                                                      "metrics", "bookkeeping")) + " |")
    tg = res.get("targets")
    if tg:
        lines += ["", "## Targets", "", "| target | measured | limit | met |", "|---|---|---|---|"]
        for t in tg:
            met = "–" if t["met"] is None else ("yes" if t["met"] else
                                               f"**no** (off by {_num(t['by'])}×)")
            lines.append(f"| {t['target']} | {_num(t['value'])} {t['unit']} | "
                         f"{t['direction']} {_num(t['limit'])} {t['unit']} | {met} |")
    lines.append("")
    return "\n".join(lines)
