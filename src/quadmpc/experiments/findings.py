"""The report's findings, each computed from the numbers it states, with its threshold.

Every function returns sentences (or data) derived from run records and table rows; nothing
here is fixed prose about results. Thresholds are module constants so that tests and the
report quote the same values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from quadmpc.experiments.report import fmt_num

__all__ = ["BIND_FRACTION", "BOUND_UNITS", "DECAY_RATIO", "GROWTH_RATIO", "LIKE_LQR_REL",
           "NO_EFFECT_REL",
           "check_reason", "compare_findings", "constraint_usage", "error_growth",
           "error_norm", "horizon_findings", "off_scale", "settling_text", "usage_text",
           "weight_findings"]

GROWTH_RATIO = 1.25
"""Late/early error-peak ratio above which a run's error is said to *grow* (unstable)."""
DECAY_RATIO = 0.8
"""Late/early error-peak ratio below which a run's error is said to *decay*."""
BIND_FRACTION = 0.98
"""A Table I bound *binds* when a run uses at least this fraction of it."""
LIKE_LQR_REL = 0.10
"""Relative RMSE difference below which the MPC is said to act like the LQR."""
NO_EFFECT_REL = 0.05
"""Relative RMSE spread over N below which the horizon is said to have no effect."""


def error_norm(rec: Any) -> np.ndarray:
    """‖p − p_ref‖ [m] at every sample of a run, shape (n + 1,); empty if the run failed."""
    if rec is None or getattr(rec, "x", np.zeros((0, 12))).shape[0] == 0:
        return np.zeros(0)
    return np.asarray(np.linalg.norm(rec.x[:, 9:12] - rec.ref_position, axis=1))


def error_growth(rec: Any) -> dict[str, Any]:
    """Compare the error peak in the second quarter of a run with the one in the last quarter.

    Returns
    -------
    dict
        ``kind`` (``"grows"``, ``"decays"``, ``"sustained"`` or ``"no data"``),
        ``early_peak``/``late_peak`` [m], ``ratio``, ``early``/``late`` (time windows [s]).
    """
    e = error_norm(rec)
    if e.size < 8:
        return {"kind": "no data", "early_peak": math.nan, "late_peak": math.nan,
                "ratio": math.nan, "early": (math.nan, math.nan), "late": (math.nan, math.nan)}
    t = np.asarray(rec.t)
    n = e.size
    q1, q2, q3 = n // 4, n // 2, (3 * n) // 4
    early, late = float(e[q1:q2].max()), float(e[q3:].max())
    ratio = late / early if early > 0 else math.inf
    kind = ("grows" if ratio > GROWTH_RATIO else "decays" if ratio < DECAY_RATIO
            else "sustained")
    return {"kind": kind, "early_peak": early, "late_peak": late, "ratio": ratio,
            "early": (float(t[q1]), float(t[q2 - 1])), "late": (float(t[q3]), float(t[-1]))}


def _growth_sentence(name: str, g: Mapping[str, Any]) -> str:
    if g["kind"] == "no data":
        return f"{name}: no data (the run failed)."
    verdict = {"grows": f"grows (ratio {fmt_num(g['ratio'])} > {GROWTH_RATIO:g}): unstable "
                        "in this model",
               "decays": f"decays (ratio {fmt_num(g['ratio'])} < {DECAY_RATIO:g})",
               "sustained": f"neither grows nor decays (ratio {fmt_num(g['ratio'])} within "
                            f"[{DECAY_RATIO:g}, {GROWTH_RATIO:g}]): a sustained "
                            "oscillation or a steady error"}[g["kind"]]
    return (f"{name}: the error peak goes from {fmt_num(g['early_peak'])} m "
            f"(t ∈ [{g['early'][0]:.1f}, {g['early'][1]:.1f}] s) to "
            f"{fmt_num(g['late_peak'])} m (t ∈ [{g['late'][0]:.1f}, {g['late'][1]:.1f}] s) — it "
            f"{verdict}.")


BOUND_UNITS = {"phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s",
               "r": "rad/s", "vx": "m/s", "vy": "m/s", "vz": "m/s", "delta_ft": "N",
               "tau_x": "N·m", "tau_y": "N·m", "tau_z": "N·m"}
"""Unit of each Table I component :func:`constraint_usage` measures."""


def constraint_usage(rec: Any, hover_thrust: float) -> dict[str, Any]:
    """Largest fraction of a Table I bound a run used (attitude, rates, velocities, inputs),
    with the hard input bounds and the soft state bounds told apart.

    Parameters
    ----------
    rec : RunRecord
        ``t`` (n+1,) [s], ``x`` (n+1, 12), ``u_applied`` (n, 4).
    hover_thrust : float
        m·g [N]: the thrust bound of Table I is on the deviation from hover.

    Returns
    -------
    dict
        ``fraction`` (largest ``|value| / bound`` over samples and components), ``which`` (the
        component's name), ``binds`` (``fraction ≥ BIND_FRACTION``); ``inputs`` and
        ``states``: ``{"fraction", "which"}`` over the input (hard) and state (soft) bounds
        alone; ``exceeded``: one dict per state component above its soft bound (by more
        than 0.1 %) with ``name``, ``unit``, ``bound``, ``peak`` (largest ``|value|``),
        ``t_peak`` [s], ``samples`` (above the bound) and ``excess`` (``peak − bound``,
        the slack the soft constraint had to allow); ``samples`` (of the run).
    """
    from quadmpc.constraints import table_i_input_box, table_i_state_box

    none = {"fraction": math.nan, "which": ""}
    if rec is None or rec.x.shape[0] == 0:
        return {**none, "binds": False, "inputs": dict(none), "states": dict(none),
                "exceeded": [], "samples": 0}
    sb, ib = table_i_state_box(), table_i_input_box()
    st: list[tuple[float, str]] = []
    exceeded: list[dict[str, Any]] = []
    t = np.asarray(rec.t, float)
    for i in range(9):  # angles, rates, velocities (positions are a reference matter)
        bound = max(abs(float(sb.lower[i])), abs(float(sb.upper[i])))
        a = np.abs(rec.x[:, i])
        k = int(np.argmax(a))
        st.append((float(a[k]) / bound, sb.names[i]))
        if a[k] > bound * (1 + 1e-3):
            exceeded.append({"name": sb.names[i], "unit": BOUND_UNITS.get(sb.names[i], ""),
                             "bound": bound, "peak": float(a[k]),
                             "t_peak": float(t[k]) if k < t.size else math.nan,
                             "samples": int(np.sum(a > bound * (1 + 1e-3))),
                             "excess": float(a[k]) - bound})
    inp: list[tuple[float, str]] = []
    if rec.u_applied.shape[0]:
        du = rec.u_applied.copy()
        du[:, 0] -= hover_thrust
        for i in range(4):
            bound = max(abs(float(ib.lower[i])), abs(float(ib.upper[i])))
            inp.append((float(np.max(np.abs(du[:, i]))) / bound, ib.names[i]))
    f, which = max(st + inp)
    part = {n: ({"fraction": max(v)[0], "which": max(v)[1]} if v else dict(none))
            for n, v in (("inputs", inp), ("states", st))}
    exceeded.sort(key=lambda e: -e["peak"] / e["bound"])
    return {"fraction": f, "which": which, "binds": f >= BIND_FRACTION, **part,
            "exceeded": exceeded, "samples": int(rec.x.shape[0])}


def usage_text(use: Mapping[str, Any]) -> str:
    """:func:`constraint_usage` in words: the largest use of a hard input bound, and each
    soft state bound exceeded (its bound, peak, when, at how many samples, by how much);
    ``""`` when nothing was measured."""
    if not math.isfinite(use.get("fraction", math.nan)):
        return ""
    ins, sts = use["inputs"], use["states"]
    head = (f"its inputs use at most {ins['fraction']:.1%} of their hard Table I bounds "
            f"({ins['which']})" if math.isfinite(ins["fraction"]) else "no input recorded")
    if not use["exceeded"]:
        return (f"{head}, its states at most {sts['fraction']:.1%} of their soft bounds "
                f"({sts['which']})")
    parts = [f"{e['name']} (bound {fmt_num(e['bound'])} {e['unit']}) reaches "
             f"{fmt_num(e['peak'])} {e['unit']} at t = {e['t_peak']:.2f} s and is above its "
             f"bound at {e['samples']} of {use['samples']} samples, by up to "
             f"{fmt_num(e['excess'])} {e['unit']}" for e in use["exceeded"]]
    return (f"{head}; soft state bounds exceeded (the slack the soft constraints allow): "
            + "; ".join(parts))


def off_scale(recs: Mapping[str, Any]) -> list[str]:
    """Labels of runs whose error *grows* (:func:`error_growth`); figures scale to the rest."""
    return [k for k, r in recs.items() if error_growth(r)["kind"] == "grows"]


def settling_text(value: float, duration: float, dt: float) -> str:
    """A settling time [s] as text; ``"did not settle"`` when it is NaN or within one sample
    of the run's end."""
    if not math.isfinite(value) or value >= duration - dt - 1e-9:
        return "did not settle"
    return fmt_num(value)


def _tail_error(rec: Any) -> float:
    e = error_norm(rec)
    return float(np.mean(e[(3 * e.size) // 4:])) if e.size >= 4 else math.nan


def check_reason(c: Mapping[str, Any], recs: Mapping[str, Any]) -> str:
    """One line saying why a headline check holds or fails, from its numbers.

    Parameters
    ----------
    c : mapping
        The check: ``holds``, ``mode_a`` (the MPC mode of run *a*, or ``""``) and ``runs``
        = {"a": key of the run claimed better, "b": key of the run it is compared with}.
    recs : mapping
        Run key → record.
    """
    ra, rb = recs.get(c["runs"]["a"]), recs.get(c["runs"]["b"])
    a = ra.rmse("xyz") if ra is not None and ra.ok else math.nan
    b = rb.rmse("xyz") if rb is not None and rb.ok else math.nan
    if not (math.isfinite(a) and math.isfinite(b)):
        return "a run it compares failed (see 'Runs that failed')"
    ratio = a / b if b > 0 else math.inf
    text = (f"RMSE {fmt_num(a)} m vs {fmt_num(b)} m, ratio {fmt_num(ratio)} "
            f"({'< 1' if a < b else '≥ 1'})")
    ta, tb = _tail_error(ra), _tail_error(rb)
    text += (f"; mean error over the last quarter of the run {fmt_num(ta)} m vs "
             f"{fmt_num(tb)} m")
    if not c["holds"] and c.get("mode_a") == "paper" and ta > 0.5 * a:
        text += (" — the paper-mode MPC keeps a steady error (over half its RMSE at the end): "
                 "its constant target has zero velocity, so it trails the moving reference")
    g = error_growth(rb)
    if c["holds"] and g["kind"] == "grows":
        text += f" — the compared run's error grows (peak ratio {fmt_num(g['ratio'])})"
    return text


def horizon_findings(rows: Sequence[Mapping[str, Any]], horizons: Sequence[int],
                     variants: Sequence[tuple[str, str]],
                     scenarios: Sequence[str]) -> list[str]:
    """Per scenario and variant: RMSE ‖xyz‖ from the smallest to the largest N, and whether
    the horizon has an effect (spread over N vs :data:`NO_EFFECT_REL`)."""
    lo, hi = min(horizons), max(horizons)
    val = {(r["scenario"], r["mode"], r["terminal"], r["horizon"]): float(r["rmse_xyz"])
           for r in rows}
    out = []
    for sc in scenarios:
        parts = []
        for mode, term in variants:
            vs = [val.get((sc, mode, term, n), math.nan) for n in horizons]
            name = f"{mode}" + ("" if term == "cost" else ", no terminal cost")
            if not all(math.isfinite(v) for v in vs):
                parts.append(f"{name}: — (a run failed)")
                continue
            spread = (max(vs) - min(vs)) / max(min(vs), 1e-12)
            effect = (f"N has no effect (spread {spread:.1%} ≤ {NO_EFFECT_REL:.0%})"
                      if spread <= NO_EFFECT_REL else f"spread over N {spread:.0%}")
            a, b = val[(sc, mode, term, lo)], val[(sc, mode, term, hi)]
            parts.append(f"{name}: {fmt_num(a)} → {fmt_num(b)} m, {effect}")
        out.append(f"**{sc}**, RMSE ‖xyz‖ from N = {lo} to N = {hi}: " + "; ".join(parts))
    return out


def weight_findings(qrows: Sequence[Mapping[str, Any]],
                    rrows: Sequence[Mapping[str, Any]]) -> list[str]:
    """How much the hover response depends on Q and on R (z RMSE range per study), and
    whether R = s·I matches Q = I/s where both are in the grid."""
    out = []
    for rows, which in ((qrows, "Q"), (rrows, "R")):
        z = [float(r["rmse_z"]) for r in rows if r["mode"] == "paper"]
        z = [v for v in z if math.isfinite(v)]
        if z:
            out.append(f"{which} = s·I: z RMSE from {fmt_num(min(z))} to {fmt_num(max(z))} m "
                       f"over the scales (a factor {fmt_num(max(z) / max(min(z), 1e-12))}).")
    q = {float(r["scale"]): float(r["rmse_z"]) for r in qrows if r["mode"] == "paper"}
    pairs = []
    for r in rrows:
        s = float(r["scale"])
        if r["mode"] == "paper" and s != 1.0 and 1.0 / s in q:
            a, b = float(r["rmse_z"]), q[1.0 / s]
            pairs.append(f"R = {s:g}·I: {fmt_num(a)} m vs Q = {1 / s:g}·I: {fmt_num(b)} m "
                         f"(differ by {abs(a - b) / max(b, 1e-12):.1%})")
    out.append("Only Q/R matters up to the slack penalty: " + "; ".join(pairs) + "."
               if pairs else "No R = s·I, Q = I/s pair is in this grid (the full study has "
               "two).")
    return out


def compare_findings(rows: Sequence[Mapping[str, Any]], recs: Mapping[str, Any],
                     hover_thrust: float) -> list[str]:
    """Table IV's findings: the RMSE per controller, how each controller's error evolves,
    whether a constraint binds on the circle, and whether the MPC then acts like the LQR.

    Parameters
    ----------
    rows : sequence of mapping
        :func:`~.studies.compare_table` rows.
    recs : mapping
        Label → record for the compared runs (keys ``"MPC paper"``, ``"MPC preview"``,
        ``"PID Table III"``, ``"PID tuned"``, ``"LQR"``).
    hover_thrust : float
        m·g [N].
    """
    v = {(r["controller"], r["mode"]): float(r["rmse_xyz"]) for r in rows}
    mp, mv = v.get(("MPC", "paper"), math.nan), v.get(("MPC", "preview"), math.nan)
    pid, tuned = v.get(("PID", ""), math.nan), v.get(("PID", "tuned"), math.nan)
    lqr = v.get(("LQR", ""), math.nan)
    out = [f"3-D RMSE: MPC paper mode {fmt_num(mp)} m, preview mode {fmt_num(mv)} m; PID with "
           f"Table III's gains {fmt_num(pid)} m, with the `tuned` preset {fmt_num(tuned)} m; "
           f"LQR {fmt_num(lqr)} m."]
    for label in ("PID Table III", "PID tuned", "MPC paper", "MPC preview"):
        out.append(_growth_sentence(label, error_growth(recs.get(label))))
    use = {k: constraint_usage(recs.get(k), hover_thrust) for k in ("MPC paper", "MPC preview")}
    worst = max(use.items(), key=lambda kv: (kv[1]["fraction"]
                                             if math.isfinite(kv[1]["fraction"]) else -1))
    f = worst[1]["fraction"]
    if math.isfinite(f):
        binds = any(u["binds"] for u in use.values())
        out.append(f"Table I bounds on the circle, in the MPC run that uses them most "
                   f"({worst[0]}): {usage_text(worst[1])}; "
                   + ("a constraint binds" if binds else "no constraint binds")
                   + f" (threshold {BIND_FRACTION:.0%}).")
        if not binds and math.isfinite(mv) and math.isfinite(lqr):
            rel = abs(mv - lqr) / max(lqr, 1e-12)
            out.append(f"Preview-mode MPC vs LQR: {fmt_num(mv)} vs {fmt_num(lqr)} m, differing "
                       f"by {rel:.1%} — "
                       + (f"within {LIKE_LQR_REL:.0%}: with no bound active and the DARE "
                          "terminal cost, the MPC acts like the LQR here; its advantage is "
                          "keeping bounds that bind (hover recovery, Table II)."
                          if rel <= LIKE_LQR_REL else
                          f"more than {LIKE_LQR_REL:.0%}, although no bound is active."))
    return out
