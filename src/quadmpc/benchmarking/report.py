"""Readable tables from a ``bench.json`` dictionary, built with the report block model
(:mod:`quadmpc.experiments.report`) and rendered as Markdown (``bench.md``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from quadmpc.experiments.report import Block, Heading, Para, Table, to_markdown

__all__ = ["blocks", "markdown"]

_LABELS = {
    "quadmpc": "quadmpc step (ours)",
    "daqp_bare": "bare daqp calls (warm)",
    "daqp_cold": "bare daqp.solve (cold)",
    "lqr_law": "LQR law u = K e (floor)",
    "cvxpy_osqp": "CVXPY + OSQP",
    "cvxpy_clarabel": "CVXPY + CLARABEL",
    "casadi_ipopt": "CasADi Opti + IPOPT",
    "casadi_qpoases": "CasADi Opti + qpOASES",
    "dompc_ipopt": "do-mpc + IPOPT (the run's first steps)",
}


def _num(v: Any, digits: int = 3) -> str:
    """Compact number for timing tables: thousands separated, ``–`` for missing/non-finite."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    v = float(v)
    if v == 0:
        return "0"
    if abs(v) >= 1000:
        return f"{v:,.0f}"
    return f"{v:.{digits}g}"


def _timing_table(ctl: dict[str, Any], keys: list[str], names: list[str], field: str,
                  columns: list[str]) -> Table:
    rows = []
    for n in names:
        cells = [_LABELS.get(n, n)]
        for k in keys:
            e = ctl[k]["contenders"].get(n)
            cells.append("skipped" if e is None else
                         f"{_num(e[field]['median'])} / {_num(e[field]['p99'])}")
        rows.append(cells)
    return Table(columns, rows)


def _agreement_table(ctl: dict[str, Any], keys: list[str], names: list[str],
                     columns: list[str]) -> Table:
    rows = []
    for n in names:
        if n in ("quadmpc", "lqr_law"):
            continue
        cells = [_LABELS.get(n, n)]
        for k in keys:
            e = ctl[k]["contenders"].get(n)
            if e is None:
                cells.append("skipped")
                continue
            a = e["agreement"]
            cells.append(f"{_num(a['max_abs_diff'], 2)}" + ("" if a["ok"] else
                         f" **FAIL** ({a['steps_over_tol']} steps)"))
        rows.append(cells)
    return Table(columns, rows)


def _ratio_table(ctl: dict[str, Any], keys: list[str], columns: list[str]) -> Table:
    rows: list[tuple[str, Callable[[dict[str, Any]], Any]]] = [
        ("speedup vs CVXPY + OSQP", lambda c: c["speedup_vs_cvxpy"].get("osqp")),
        ("speedup vs CVXPY + CLARABEL", lambda c: c["speedup_vs_cvxpy"].get("clarabel")),
        ("speedup vs CasADi + IPOPT", lambda c: c["speedup_vs_casadi"].get("ipopt")),
        ("speedup vs CasADi + qpOASES", lambda c: c["speedup_vs_casadi"].get("qpoases")),
        ("speedup vs do-mpc + IPOPT", lambda c: c.get("speedup_vs_dompc", {}).get("ipopt")),
        ("ratio to the bare solver", lambda c: c["ratio_to_bare_solver"]),
        ("ratio to the LQR law", lambda c: c["ratio_to_lqr_law"])]
    return Table(columns, [[label, *(_num(fn(ctl[k])) for k in keys)] for label, fn in rows])


def _throughput_blocks(tp: dict[str, Any]) -> list[Block]:
    out: list[Block] = [Heading("Closed loop (simulator + controller)"), Table(
        ["controller", "wall of one run [s]", "run length [s]", "µs per step", "exit"],
        [[label.replace("_", " "), _num(r["wall_s"]), _num(r["duration_s"]),
          _num(r["us_per_step"]), r["exit_reason"]]
         for label, r in tp.get("closed_loop", {}).items()])]
    mc = tp.get("monte_carlo")
    if mc:
        out.append(Para(f"Monte-Carlo: {mc['runs']} runs of {_num(mc['duration_s'])} s "
                        f"(`{mc['scenario']}`, seeded random initial offsets), results identical "
                        f"across pool sizes: {mc['identical_results']}."))
        out.append(Table(
            ["workers", "wall [s]", "runs/s", "speed-up", "fixed cost [s]",
             f"1000 runs of {_num(mc['duration_s'])} s [s] (fixed once + per-run time)"],
            [[str(w), _num(v["wall_s"]), _num(v["runs_per_s"]), _num(v["speedup"]),
              _num(v.get("fixed_s")), _num(mc["projected_1000_runs_s"][w])]
             for w, v in mc["by_workers"].items()]))
    camp = tp.get("campaign")
    if camp:
        fl, cw, st = camp["flights"], camp["campaign"], camp["startup"]
        out.append(Heading(f"Campaign (`quadmpc montecarlo`): CPU of one perturbed "
                           f"{_num(fl['duration_s'])} s flight [ms], best of "
                           f"{fl['batches']} batches of {fl['draws']} draws"))
        out.append(Table(["controller", "CPU per flight [ms]"],
                         [[n, _num(v["cpu_s"] * 1e3)]
                          for n, v in fl["by_controller"].items()]))
        out.append(Para(
            f"Whole campaigns ({len(cw['controllers'])} controllers, {cw['workers']} "
            f"workers): {cw['runs'][0]} draws in {_num(cw['wall_s'][0])} s, {cw['runs'][1]} "
            f"in {_num(cw['wall_s'][1])} s; {_num(cw['per_draw_s'] * 1e3)} ms per draw, "
            f"{_num(cw['fixed_s'])} s fixed: {cw['projected_runs']} draws projected at "
            f"{_num(cw['projected_wall_s'])} s. Start-up: `import quadmpc` "
            f"{_num(None if st['import_s'] is None else st['import_s'] * 1e3)} ms, "
            f"`quadmpc --help` {_num(st['help_wall_s'])} s."))
    prof = tp.get("profile")
    if prof:
        parts = ("controller", "integrator", "reference", "metrics", "bookkeeping")
        out.append(Para("Where one closed-loop run spends its time (cProfile, share of "
                        "`simulate`):"))
        out.append(Table(["controller", *parts],
                         [[label.replace("_", " "),
                           *(f"{100 * p['fraction'][c]:.0f} %" for c in parts)]
                          for label, p in prof.items()]))
    return out


def blocks(res: dict[str, Any]) -> list[Block]:
    """The benchmark as report blocks: per-step times, agreement, ratios, throughput, targets.

    Parameters
    ----------
    res : dict
        A ``bench.json`` dictionary (:func:`quadmpc.benchmarking.suite.run_benchmark`).
    """
    ctl = res["controllers"]
    keys = list(ctl)
    cfg = res["config"]
    m = res["machine"]
    title = "quadmpc benchmark" + (" (quick: smoke test, numbers not meaningful)"
                                   if res.get("quick") else "")
    out: list[Block] = [Heading(title, 1)]
    any_c = next(iter(ctl.values()), None)
    intro = ""
    if any_c is not None:
        rr = any_c["recorded_run"]
        intro = (f"Workload: `{rr['scenario']}` scenario on the nonlinear plant, "
                 f"N = {cfg['horizon']}, Ts = {any_c['dt']} s; each configuration's own "
                 f"closed-loop run of {rr['steps']} steps replayed by every contender, "
                 f"{cfg['repeats']} times (peers {cfg['peer_repeats']}), contenders "
                 "interleaved.\n")
    load = m.get("load_average")
    out.append(Para(intro + f"Machine: {m['cpus']} CPUs, Python {m['python']}, load average "
                    f"{_num(load[0]) if load else '–'} at start, "
                    f"{_num(m['load_average_end'][0]) if m.get('load_average_end') else '–'}"
                    " at end."))
    columns = ["contender", *(k.replace("_", " ") for k in keys)]
    names: list[str] = []
    for c in ctl.values():
        for n in c["contenders"]:
            if n not in names:
                names.append(n)
    out += [Heading("Time per control step [µs], median / p99"),
            _timing_table(ctl, keys, names, "step_us", columns),
            Para("CPU time of the stepping thread (``thread_time``: what the step costs when "
                 "the core is not lent to another process) [µs], median / p99:"),
            _timing_table(ctl, keys, names, "step_cpu_us", columns),
            Heading("First move agreement with ours, max |Δu| over the run "
                    f"(tolerance {cfg['agreement_tol']:g})"),
            _agreement_table(ctl, keys, names, columns),
            Heading("Ratios (medians)"),
            _ratio_table(ctl, keys, columns)]
    if res.get("skipped"):
        out.append(Para("Skipped: " + "; ".join(res["skipped"])))
    tp = res.get("throughput", {})
    if tp:
        out += _throughput_blocks(tp)
    tg = res.get("targets")
    if tg:
        rows = []
        for t in tg:
            met = "–" if t["met"] is None else ("yes" if t["met"] else
                                               f"**no** (off by {_num(t['by'])}×)")
            rows.append([t["target"], f"{_num(t['value'])} {t['unit']}",
                         f"{t['direction']} {_num(t['limit'])} {t['unit']}", met])
        out += [Heading("Targets"), Table(["target", "measured", "limit", "met"], rows)]
    return out


def markdown(res: dict[str, Any]) -> str:
    """The benchmark as Markdown (``bench.md``): :func:`blocks` rendered."""
    return to_markdown(blocks(res))
