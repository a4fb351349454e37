"""The stability certificate (:func:`quadmpc.analysis.stability.certify`) as a report and
figures: ``stability.md`` built with the report block model
(:mod:`quadmpc.experiments.report`), and one PNG per subsystem of X, X_N and X_f (2-D sets,
or 2-D slices of the 4-D ones), titled with N, Q, R.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadmpc.analysis.stability import SubsystemCertificate
from quadmpc.constraints import Box, Polyhedron
from quadmpc.experiments.report import Block, Bullets, Heading, Para, Table, to_markdown
from quadmpc.sets import polygon_vertices

__all__ = ["certificate_blocks", "markdown_report", "plot_certificate"]


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _verdict(passed: bool) -> str:
    return "pass" if passed else "FAIL"


def _summary_row(name: str, s: dict[str, Any]) -> list[str]:
    ts, ra, a, cl = s["terminal_set"], s["region_of_attraction"], s["assumptions"], \
        s["closed_loop"]
    if "area" in ra:
        xn = f"exact, {ra['X_N']['facets']} facets, area {ra['area']:.4g}"
    else:
        lo, hi = ra["volume_ci95"]
        xn = f"vol ≈ {ra['volume_estimate']:.3g} [{lo:.3g}, {hi:.3g}] (95%)"
    clt = ("not run" if not cl.get("ran") else
           f"{_verdict(cl['passed'])} ({cl['steps_checked']} steps)")
    return [name, f"{s['controllability']['rank']}/{s['controllability']['n']}",
            f"{s['lqr']['closed_loop_spectral_radius']:.4f}",
            f"{s['lqr']['lyapunov_identity_residual']:.1e}", str(ts["facets"]),
            str(ts["iterations"]), f"{ts['chebyshev_radius']:.4g}", xn,
            *(_verdict(a[k]["passed"]) for k in ("2.2", "2.3", "2.23a", "2.23b")), clt]


def _region_items(ra: dict[str, Any]) -> list[str]:
    bb = ra["bounding_box"]
    items = [f"Region of attraction X_N (N = {ra['horizon']}): {ra['method']}.",
             f"X_N exact bounding box: lower {np.round(bb['lower'], 4).tolist()}, "
             f"upper {np.round(bb['upper'], 4).tolist()}."]
    if "area" in ra:
        items.append(f"X_N: {ra['X_N']['facets']} facets, area {ra['area']:.4g} "
                     f"(X: {ra['area_X']:.4g}, X_f: {ra['area_Xf']:.4g}).")
        if "cross_check_max_distance" in ra:
            items.append(f"X_N recursion vs direct projection: max vertex violation "
                         f"{ra['cross_check_max_distance']:.2e}.")
        return items
    lo, hi = ra["fraction_ci95"]
    items.append(f"X_N sampled: {ra['feasible']} of {ra['samples']} samples feasible: fraction "
                 f"{ra['fraction_of_bounding_box']:.3f} of the box, 95% CI [{lo:.3f}, "
                 f"{hi:.3f}]; volume ≈ {ra['volume_estimate']:.4g} (95% CI "
                 f"[{ra['volume_ci95'][0]:.4g}, {ra['volume_ci95'][1]:.4g}]), inner bound "
                 f"(hull of feasible samples) {ra['volume_inner_bound_hull']:.4g}; "
                 f"vol X = {ra['volume_X']:.4g}, vol X_f ≈ {ra['volume_Xf_estimate']:.4g}.")
    if "exact" in ra:
        ex = ra["exact"]
        items.append(f"Exact X_N (--exact-4d): {ex['X_N']['facets']} facets, "
                     f"{ex['vertices']} vertices, volume {ex['volume']:.4g} "
                     f"(inside the sampled 95% CI: {_fmt(ex['volume_in_sample_ci95'])}); "
                     f"{ex['samples_disagreeing_with_lp']} samples disagree with the LP; "
                     f"{ex['time_s']:.1f} s.")
    for sl in ra["slices"]:
        items.append(f"Exact slice ({', '.join(sl['states'])}) with "
                     f"{', '.join(sl['fixed_zero'])} = 0: X_N {sl['X_N']['facets']} facets, "
                     f"X_f {sl['X_f']['facets']} facets.")
    return items


def _subsystem_blocks(name: str, s: dict[str, Any]) -> list[Block]:
    c, lq, ts, cl = s["controllability"], s["lqr"], s["terminal_set"], s["closed_loop"]
    items = [
        f"Controllability: rank {c['rank']} of {c['n']}, PBH min σ {c['pbh_min_sigma']:.3g}, "
        f"stabilizable: {_fmt(c['stabilizable'])}.",
        f"LQR: K = {np.round(np.asarray(lq['K']), 4).tolist()}, spectral radius of A+BK "
        f"{lq['closed_loop_spectral_radius']:.5f}; Lyapunov identity P = A_KᵀPA_K + Q + KᵀRK "
        f"holds to {lq['lyapunov_identity_residual']:.2e} (relative).",
        f"Terminal set X_f = {{x : A_f x ≤ b_f}}: {ts['facets']} facets, {ts['vertices']} "
        f"vertices, finitely determined after {ts['iterations']} iterations (converged: "
        f"{_fmt(ts['converged'])}), Chebyshev radius {ts['chebyshev_radius']:.4g} at "
        f"{np.round(ts['chebyshev_centre'], 4).tolist()}. A_f and b_f are in stability.json.",
        *_region_items(s["region_of_attraction"]),
    ]
    for key, a in s["assumptions"].items():
        nums = {k: v for k, v in a.items() if k != "passed"}
        items.append(f"Assumption {key}: **{_verdict(a['passed'])}** — "
                     + "; ".join(f"{k} = {_fmt(v)}" for k, v in nums.items()))
    if cl.get("ran"):
        items.append(f"Closed loop (linear plant, {cl['solver']}): **{_verdict(cl['passed'])}**"
                     f" — {cl['starts']} starts in X_N, {cl['steps_checked']} steps, "
                     f"{cl['infeasible_steps']} infeasible, {cl['cost_decrease_violations']} "
                     "cost-decrease violations; (V_N(x⁺) − V_N(x) + ℓ)/max(1, V_N) in "
                     f"[{_fmt(cl['min_relative_decrease_residual'])}, "
                     f"{_fmt(cl['max_relative_decrease_residual'])}].")
    else:
        items.append(f"Closed loop: not run ({cl.get('reason', '')}).")
    items.append("Timings [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in s["timings_s"].items()))
    return [Heading(f"Subsystem {name}: states {', '.join(s['states'])}; input {s['input']}"),
            Bullets(items)]


def certificate_blocks(res: dict[str, Any]) -> list[Block]:
    """A :func:`certify` result as report blocks (settings, verdict with its scope,
    controllability of the full model, one summary row and one section per subsystem)."""
    st = res["settings"]
    fm = res["full_model"]
    blocks: list[Block] = [
        Para(f"Settings: Ts = {st['dt']} s, N = {st['horizon']}, Q = {st['q_scale']}·I, "
             f"R = {st['r_scale']}·I, input constraints `{st['constraints']}`, state "
             f"constraints Table I, seed {st['seed']}{', quick mode' if st['quick'] else ''}."),
        Para(f"Cost: {st['cost']}."),
        Para(f"**Overall: {'every check passed' if res['all_passed'] else 'SOME CHECKS FAILED'}"
             f"** ({res['timings_s']['total']:.1f} s)."),
        Para("Scope: these checks are about the *regulation* MPC with the terminal set X_f on "
             "the *linear* decoupled subsystems. A tracking MPC with only the terminal cost, "
             "flown on the nonlinear plant, is not covered; `quadmpc reproduce` measures its "
             "feasibility and cost decrease along every run."),
        Heading("Controllability of the full 12-state model"),
        Bullets([f"{k}: rank [B, AB, …, A¹¹B] = {fm[k]['rank']} of {fm[k]['n']}; PBH min σ = "
                 f"{fm[k]['pbh_min_sigma']:.3g} "
                 f"({'controllable' if fm[k]['pbh_controllable'] else 'NOT'})"
                 for k in ("continuous", "discrete")]),
        Heading("Summary per subsystem"),
        Table(["subsystem", "rank", "ρ(A+BK)", "Lyapunov residual", "X_f facets", "iterations",
               "Chebyshev radius", "X_N", "2.2", "2.3", "2.23a", "2.23b", "closed loop"],
              [_summary_row(name, s) for name, s in res["subsystems"].items()]),
    ]
    for name, s in res["subsystems"].items():
        blocks += _subsystem_blocks(name, s)
    return blocks


def markdown_report(res: dict[str, Any]) -> str:
    """``stability.md``: :func:`certificate_blocks` rendered as Markdown."""
    return "# Stability certificate (paper §IV)\n\n" + to_markdown(certificate_blocks(res))


# --------------------------------------------------------------------------- figures
def _box_vertices(b: Box) -> np.ndarray:
    lo, hi = b.lower, b.upper
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def _fill(ax: Any, P: Polyhedron | np.ndarray, **kw: Any) -> None:
    V = P if isinstance(P, np.ndarray) else polygon_vertices(P)
    V = np.vstack([V, V[:1]])
    ax.fill(V[:, 0], V[:, 1], alpha=kw.pop("alpha", 0.35), **kw)


_UNITS = {"phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s",
          "r": "rad/s", "vx": "m/s", "vy": "m/s", "vz": "m/s (NED, down)", "x": "m", "y": "m",
          "z": "m (NED, down)"}


def _label(name: str) -> str:
    return f"{name} [{_UNITS.get(name, '-')}]"


def plot_certificate(cert: SubsystemCertificate, path: str | Path,
                     settings: dict[str, Any] | None = None) -> Path:
    """PNG of X, X_N and X_f (2-state) or of their 2-D slices (4-state), titled with the
    subsystem, N, Q and R; an axes summary ``NAME.axes.json`` is written next to it.

    Parameters
    ----------
    cert : SubsystemCertificate
    path : str or Path
    settings : dict, optional
        ``certify(...)["settings"]`` (for ``q_scale`` and ``r_scale`` in the title).
    """
    from quadmpc.plots.runs import new_figure, save_figure

    names = cert.summary["states"]
    N = cert.summary["region_of_attraction"]["horizon"]
    st = settings or {}
    weights = (f"Q = {st['q_scale']:g}·I, R = {st['r_scale']:g}·I" if "q_scale" in st
               else "Q, R as certified")
    if cert.xn is not None:
        fig, axes = new_figure(1, 1, (5.5, 4.8))
        ax = axes[0, 0]
        _fill(ax, _box_vertices(cert.X), color="0.85", label="X (Table I)", alpha=1.0)
        _fill(ax, cert.xn, color="tab:blue", label=f"X_{N}")
        _fill(ax, cert.terminal.polyhedron, color="tab:orange", label="X_f", alpha=0.6)
        ax.set_xlabel(_label(names[0]))
        ax.set_ylabel(_label(names[1]))
        ax.legend(loc="best", fontsize=8)
        ax.set_title(f"X_f and exact X_{N}", fontsize=10)
    else:
        k = len(cert.slices)
        fig, axes = new_figure(1, k, (4.6 * k, 4.5))
        for ax, sl in zip(axes[0], cert.slices, strict=True):
            _fill(ax, _box_vertices(sl["X"]), color="0.85", label="X", alpha=1.0)
            _fill(ax, sl["X_N"], color="tab:blue", label=f"X_{N} slice")
            _fill(ax, sl["X_f"], color="tab:orange", label="X_f slice", alpha=0.6)
            ax.set_xlabel(_label(sl["names"][0]))
            ax.set_ylabel(_label(sl["names"][1]))
            rest = [names[c] for c in range(len(names)) if c not in sl["dims"]]
            ax.set_title(f"slice at {', '.join(rest)} = 0", fontsize=9)
            ax.legend(loc="best", fontsize=7)
    fig.suptitle(f"Subsystem {cert.name}: terminal set and region of attraction — N = {N}, "
                 f"{weights} (deviation coordinates, NED)", fontsize=10)
    return save_figure(fig, path, sidecar=True)
