"""Figures in the layout of the paper's §V (Figs 3–12), for the reproduction report.

Every figure states its frame: NED, so **z points down** (an altitude of 4 m is z = −4 m);
3-D views invert the z axis so that up is up on the page. Axes carry units; angles are shown
in degrees. Functions take *traces*: any objects with ``t`` (n+1,), ``x`` (n+1, 12),
``ref_position`` (n+1, 3) and, for rotor plots, ``rotor_speeds`` (n, 4) — a
:class:`~quadmpc.sim.SimResult` or a :class:`~quadmpc.experiments.studies.RunRecord`.
All figures use the non-interactive Agg backend.

:func:`plotly_3d` builds the interactive 3-D view of the HTML report when plotly is installed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .plots import new_figure, save_figure

__all__ = [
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

NED_NOTE = "NED frame: z down"


@dataclass(frozen=True)
class StateSpec:
    """One plotted state: column of the 12-vector, axis label with unit, and a scale.

    ``ref_axis`` (0, 1, 2) also draws that reference position component.
    """

    index: int
    label: str
    scale: float = 1.0
    ref_axis: int | None = None


DEG = 180.0 / math.pi
X_POS = StateSpec(9, "x [m]", ref_axis=0)
Y_POS = StateSpec(10, "y [m]", ref_axis=1)
Z_POS = StateSpec(11, "z [m] (down)", ref_axis=2)
ROLL = StateSpec(0, "roll φ [deg]", DEG)
PITCH = StateSpec(1, "pitch θ [deg]", DEG)
YAW = StateSpec(2, "yaw ψ [deg]", DEG)


@dataclass(frozen=True)
class Trace:
    """A labelled run for a figure (``run`` has ``t``, ``x``, ``ref_position``...)."""

    label: str
    run: Any
    style: str = "-"


def _usable(run: Any) -> bool:
    return run is not None and getattr(run, "t", np.zeros(0)).size > 1


def _span(values: Sequence[np.ndarray], margin: float = 0.08) -> tuple[float, float] | None:
    """(lo, hi) of the finite values with a relative margin, or None."""
    v = [np.asarray(a, float).ravel() for a in values if np.asarray(a).size]
    if not v:
        return None
    allv = np.concatenate(v)
    allv = allv[np.isfinite(allv)]
    if allv.size == 0:
        return None
    lo, hi = float(allv.min()), float(allv.max())
    pad = margin * max(hi - lo, 1e-3)
    return lo - pad, hi + pad


def _clip_note(ax: Any, traces: Sequence[Trace], scale_by: Sequence[str],
               series: Any, what: str = "") -> None:
    """Note (in the axes) the traces drawn off the axis range, with their full range."""
    off = [tr for tr in traces if tr.label not in scale_by and _usable(tr.run)]
    notes = []
    for tr in off:
        v = np.asarray(series(tr.run), float)
        notes.append(f"{tr.label}: off scale, {what}{v.min():.2f} … {v.max():.2f}")
    if notes:
        ax.text(0.01, 0.02, "; ".join(notes), transform=ax.transAxes, fontsize=7,
                color="0.25", va="bottom", ha="left",
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})


def readable_log_ticks(ax: Any) -> None:
    """Major ticks at 1–2–5 × 10^k inside the y range of a log axis, labelled as plain
    numbers (no ``6×10⁰`` minor labels)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    lo, hi = sorted(ax.get_ylim())
    lo = max(lo, 1e-300)
    ticks: list[float] = []
    for k in range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1):
        ticks.extend(m * 10.0 ** k for m in (1, 2, 5))
    inside = [t for t in ticks if lo <= t <= hi]
    decades = math.log10(hi / lo)
    if decades > 3:  # many decades: powers of ten only
        inside = [t for t in inside if abs(math.log10(t) - round(math.log10(t))) < 1e-9]
    if len(inside) < 2:  # less than one 1-2-5 step: three ticks, two significant digits
        inside = sorted({float(f"{v:.2g}") for v in np.geomspace(lo, hi, 3)})
        inside = [t for t in inside if lo <= t <= hi] or [float(f"{math.sqrt(lo * hi):.2g}")]
    ax.yaxis.set_major_locator(FixedLocator(inside))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _p: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_ylim(lo, hi)


def _missing(ax: Any, what: str) -> None:
    ax.text(0.5, 0.5, f"{what}: no data (run failed)", ha="center", va="center",
            transform=ax.transAxes, color="0.4")


def fig_states(traces: Sequence[Trace], states: Sequence[StateSpec], path: str | Path,
               title: str, reference_label: str = "reference",
               scale_by: Sequence[str] | None = None) -> Path:
    """States over time, one row per state, every trace overlaid, with the reference.

    Parameters
    ----------
    traces : sequence of Trace
    states : sequence of StateSpec
    path : str or Path
        PNG to write (and its ``.axes.json`` summary).
    title : str
    reference_label : str
    scale_by : sequence of str, optional
        Labels of the traces that set each panel's range (the others are drawn clipped, noted
        in the panel, and shown at full scale in an extra bottom panel of the position error
        on a log axis). ``None``: every trace.
    """
    clipped = scale_by is not None and any(tr.label not in scale_by for tr in traces)
    rows = len(states) + (1 if clipped else 0)
    fig, ax = new_figure(rows, 1, (8.5, 1.9 * rows + 1.0))
    ref_drawn = False
    for i, spec in enumerate(states):
        a = ax[i, 0]
        for tr in traces:
            if not _usable(tr.run):
                continue
            a.plot(tr.run.t, tr.run.x[:, spec.index] * spec.scale, tr.style, lw=1.4,
                   label=tr.label)
        ref = next((tr.run for tr in traces if _usable(tr.run)), None)
        if spec.ref_axis is not None and ref is not None:
            a.plot(ref.t, ref.ref_position[:, spec.ref_axis], "k:", lw=1.2,
                   label=reference_label)
            ref_drawn = True
        if not any(_usable(tr.run) for tr in traces):
            _missing(a, spec.label)
        if clipped and scale_by is not None:
            keep = [tr.run.x[:, spec.index] * spec.scale for tr in traces
                    if tr.label in scale_by and _usable(tr.run)]
            if spec.ref_axis is not None and ref is not None:
                keep.append(ref.ref_position[:, spec.ref_axis])
            lim = _span(keep)
            if lim is not None:
                a.set_ylim(*lim)
            _clip_note(a, traces, scale_by,
                       lambda r, j=spec.index, k=spec.scale: r.x[:, j] * k)
        a.set_ylabel(spec.label)
        a.grid(True, alpha=0.3)
        if spec.index == 11:
            a.invert_yaxis()
    if clipped:
        b = ax[-1, 0]
        for tr in traces:
            if _usable(tr.run):
                e = np.linalg.norm(tr.run.x[:, 9:12] - tr.run.ref_position, axis=1)
                b.plot(tr.run.t, np.where(e > 0, e, np.nan), tr.style, lw=1.2)
        b.set_yscale("log")
        readable_log_ticks(b)
        b.set_ylabel("‖p − p_ref‖ [m], all")
        b.set_title("position error of every controller, full range (log scale)", fontsize=9)
        b.grid(True, which="both", alpha=0.3)
    ax[-1, 0].set_xlabel("time [s]")
    handles, labels = ax[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, fontsize=8, ncols=min(len(handles), 5),
                   loc="outside lower center")
    note = f"{NED_NOTE}; z axis drawn inverted (up is up)" if ref_drawn else NED_NOTE
    fig.suptitle(f"{title}\n({note})", fontsize=11)
    return save_figure(fig, path, sidecar=True)


def fig_weight_study(runs: Mapping[str, Sequence[Trace]], states: Sequence[StateSpec],
                     path: str | Path, title: str) -> Path:
    """Figs 3/4: one column per MPC mode, one row per state, one line per weight.

    Parameters
    ----------
    runs : mapping
        Mode name → traces (one per weight value).
    """
    modes = list(runs)
    fig, ax = new_figure(len(states), len(modes), (5.2 * len(modes), 1.9 * len(states) + 1.2))
    for j, mode in enumerate(modes):
        for i, spec in enumerate(states):
            a = ax[i, j]
            any_ok = False
            for tr in runs[mode]:
                if _usable(tr.run):
                    any_ok = True
                    a.plot(tr.run.t, tr.run.x[:, spec.index] * spec.scale, tr.style, lw=1.3,
                           label=tr.label)
            ok_runs = [tr.run for tr in runs[mode] if _usable(tr.run)]
            if spec.ref_axis is not None and ok_runs:
                a.plot(ok_runs[0].t, ok_runs[0].ref_position[:, spec.ref_axis], "k:", lw=1.0,
                       label="reference")
            if not any_ok:
                _missing(a, spec.label)
            if spec.index == 11:
                a.invert_yaxis()
            a.grid(True, alpha=0.3)
            if j == 0:
                a.set_ylabel(spec.label)
            if i == 0:
                a.set_title(f"MPC, {mode} mode", fontsize=10)
        ax[-1, j].set_xlabel("time [s]")
    h, lab = ax[0, 0].get_legend_handles_labels()
    if h:
        fig.legend(h, lab, fontsize=8, ncols=min(len(h), 6), loc="outside lower center")
    fig.suptitle(f"{title}\n({NED_NOTE}; z axis drawn inverted)", fontsize=11)
    return save_figure(fig, path, sidecar=True)


def action_window(runs: Sequence[Trace], rotor: int = 0, frac: float = 0.2) -> float:
    """End [s] of the window in which the traces differ: 1.5 × the last time the spread of
    the rotor speed across traces (max − min at one time) exceeds ``frac`` of its largest
    value (at least ten samples; NaN without two usable traces)."""
    ws = [(tr.run.t, tr.run.rotor_speeds[:, rotor]) for tr in runs
          if tr.run is not None and getattr(tr.run, "rotor_speeds", np.zeros((0, 4))).shape[0]
          > 2]
    if len(ws) < 2:
        return math.nan
    n = min(w.size for _, w in ws)
    W = np.vstack([w[:n] for _, w in ws])
    spread = W.max(axis=0) - W.min(axis=0)
    big = np.nonzero(spread > frac * max(float(spread.max()), 1e-12))[0]
    t = ws[0][0]
    k = int(big[-1]) + 1 if big.size else 1
    return max(1.5 * float(t[min(k, n - 1)]), float(t[min(10, n - 1)]))


def fig_rotor_speeds(runs: Mapping[str, Sequence[Trace]], path: str | Path, title: str,
                     rotor: int = 0, omega_max: float | None = None,
                     omega_hover: float | None = None) -> Path:
    """Fig. 5: speed of one rotor [rad/s] over time (from the inverse mixing of the applied
    input), one line per weight, one column per MPC mode; the top row zooms on the window in
    which the speeds move (:func:`action_window`), the bottom row shows the whole run."""
    modes = list(runs)
    zoom = action_window([tr for m in modes for tr in runs[m]], rotor)
    fig, ax = new_figure(2, len(modes), (5.2 * len(modes), 6.4))
    for j, mode in enumerate(modes):
        for i in range(2):
            a = ax[i, j]
            any_ok = False
            for tr in runs[mode]:
                r = tr.run
                if r is None or getattr(r, "rotor_speeds", np.zeros((0, 4))).shape[0] == 0:
                    continue
                any_ok = True
                n = r.rotor_speeds.shape[0]
                a.step(r.t[:n], r.rotor_speeds[:, rotor], tr.style, where="post", lw=1.2,
                       label=tr.label)
            if not any_ok:
                _missing(a, "rotor speed")
            if omega_max is not None:
                a.axhline(omega_max, color="r", ls="--", lw=0.8, label="ω_max")
            if omega_hover is not None:
                a.axhline(omega_hover, color="0.5", ls=":", lw=0.8, label="hover")
            if i == 0 and math.isfinite(zoom):
                a.set_xlim(0.0, zoom)
                a.set_title(f"MPC, {mode} mode — first {zoom:.2g} s (where ω₁ moves)",
                            fontsize=10)
            elif i == 0:
                a.set_title(f"MPC, {mode} mode", fontsize=10)
            else:
                a.set_title("whole run", fontsize=9)
            a.set_xlabel("time [s]")
            a.grid(True, alpha=0.3)
        ax[0, j].set_ylabel(f"ω{rotor + 1} [rad/s]")
        ax[1, j].set_ylabel(f"ω{rotor + 1} [rad/s]")
    h, _ = ax[0, -1].get_legend_handles_labels()
    if h:
        ax[0, -1].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=11)
    return save_figure(fig, path, sidecar=True)


def fig_3d(traces: Sequence[Trace], path: str | Path, title: str) -> Path:
    """Figs 8/10: 3-D trajectory with the reference (NED; the z axis is inverted so up is up)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    a = fig.add_subplot(projection="3d")
    ref = next((tr.run for tr in traces if _usable(tr.run)), None)
    if ref is not None:
        a.plot(ref.ref_position[:, 0], ref.ref_position[:, 1], ref.ref_position[:, 2], "k:",
               lw=1.3, label="reference")
    for tr in traces:
        if _usable(tr.run):
            p = tr.run.x[:, 9:12]
            a.plot(p[:, 0], p[:, 1], p[:, 2], tr.style, lw=1.5, label=tr.label)
            a.scatter(*p[0], marker="o", s=12)
    if ref is None:
        a.text2D(0.3, 0.5, "no data (runs failed)", transform=a.transAxes)
    pts = [tr.run.x[:, 9:12] for tr in traces if _usable(tr.run)]
    if ref is not None:
        pts.append(ref.ref_position)
    if pts:  # equal ranges on all three axes: a 1 cm sag must look like 1 cm
        allp = np.vstack(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        mid, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * 1.05, 0.05)
        a.set_xlim(mid[0] - half, mid[0] + half)
        a.set_ylim(mid[1] - half, mid[1] + half)
        a.set_zlim(mid[2] - half, mid[2] + half)
        a.set_box_aspect((1.0, 1.0, 1.0))
    a.set_xlabel("x [m] (north)")
    a.set_ylabel("y [m] (east)")
    a.set_zlabel("z [m] (down)")
    a.invert_zaxis()
    if a.get_legend_handles_labels()[0]:
        a.legend(fontsize=8, loc="upper left")
    a.set_title(f"{title}\n({NED_NOTE}; z axis inverted so up is up; equal scales)",
                fontsize=10)
    return save_figure(fig, path, sidecar=True)


def fig_xy_compare(traces: Sequence[Trace], path: str | Path, title: str,
                   scale_by: Sequence[str] | None = None) -> Path:
    """Fig. 12: horizontal path (x–y, seen from above) and the position error norm over time
    (log scale, so that every controller is visible).

    ``scale_by``: labels of the traces that set the path panel's range (others are clipped
    and noted); ``None``: every trace.
    """
    fig, ax = new_figure(1, 2, (11.5, 4.8))
    a, b = ax[0, 0], ax[0, 1]
    ref = next((tr.run for tr in traces if _usable(tr.run)), None)
    if ref is not None:
        a.plot(ref.ref_position[:, 1], ref.ref_position[:, 0], "k:", lw=1.3, label="reference")
    for tr in traces:
        if _usable(tr.run):
            r = tr.run
            a.plot(r.x[:, 10], r.x[:, 9], tr.style, lw=1.4, label=tr.label)
            err = np.linalg.norm(r.x[:, 9:12] - r.ref_position, axis=1)
            b.plot(r.t, np.where(err > 0, err, np.nan), tr.style, lw=1.4, label=tr.label)
    if ref is None:
        _missing(a, "path")
        _missing(b, "error")
    a.set_xlabel("y [m] (east)")
    a.set_ylabel("x [m] (north)")
    if scale_by is not None and ref is not None:
        keep = [tr.run for tr in traces if tr.label in scale_by and _usable(tr.run)]
        ys = _span([r.x[:, 10] for r in keep] + [ref.ref_position[:, 1]])
        xs = _span([r.x[:, 9] for r in keep] + [ref.ref_position[:, 0]])
        if ys is not None and xs is not None:
            half = max(ys[1] - ys[0], xs[1] - xs[0]) / 2
            cy, cx = sum(ys) / 2, sum(xs) / 2
            a.set_xlim(cy - half, cy + half)
            a.set_ylim(cx - half, cx + half)
        _clip_note(a, traces, scale_by, lambda r: np.linalg.norm(r.x[:, 9:11], axis=1),
                   "distance from the origin ")
        a.set_aspect("equal", adjustable="box")
    else:
        a.set_aspect("equal", adjustable="datalim")
    a.set_title("path seen from above (north up, east right)", fontsize=10)
    b.set_yscale("log")
    if ref is not None:
        readable_log_ticks(b)
    b.set_xlabel("time [s]")
    b.set_ylabel("position error ‖p − p_ref‖ [m] (log)")
    b.set_title("tracking error", fontsize=10)
    for c in (a, b):
        c.grid(True, alpha=0.3)
        if c.get_legend_handles_labels()[0]:
            c.legend(fontsize=8)
    fig.suptitle(f"{title} ({NED_NOTE})", fontsize=11)
    return save_figure(fig, path, sidecar=True)


def fig_horizon(rows: Sequence[Mapping[str, Any]], path: str | Path, title: str) -> Path:
    """Table II as a figure: 3-D position RMSE (norm over x, y, z) vs N per scenario, ours
    for every (mode, terminal) variant in ``rows`` and the paper's, on a log scale.

    N is categorical (evenly spaced, ticked with its values); the variants are dodged
    sideways and drawn with distinct open/filled markers, so identical curves stay visible.
    """
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    horizons = sorted({int(r["horizon"]) for r in rows})
    pos = {n: float(i) for i, n in enumerate(horizons)}
    variants = list(dict.fromkeys((r["mode"], r.get("terminal", "cost")) for r in rows))
    marks = (("o", "none", 9), ("s", None, 5), ("d", None, 6), ("v", None, 6))
    k = len(variants) + 1
    dodge = {v: (i - (k - 1) / 2) * 0.08 for i, v in enumerate([*variants, ("paper-data", "")])}
    fig, ax = new_figure(1, len(scenarios), (4.4 * len(scenarios), 3.8))
    for j, sc in enumerate(scenarios):
        a = ax[0, j]
        for (mode, term), (mk, face, ms) in zip(variants, marks, strict=False):
            sub = [r for r in rows if r["scenario"] == sc and r["mode"] == mode
                   and r.get("terminal", "cost") == term]
            xs = [pos[int(r["horizon"])] + dodge[(mode, term)] for r in sub]
            kw: dict[str, Any] = {"marker": mk, "ms": ms, "ls": "-" if term == "cost" else "-.",
                                  "label": f"ours, {mode} mode"
                                  + ("" if term == "cost" else ", no terminal cost")}
            if face is not None:
                kw["mfc"] = face
            a.plot(xs, [max(float(r["rmse_xyz"]), 1e-12) for r in sub], **kw)
        sub = [r for r in rows if r["scenario"] == sc and r["mode"] == "paper"
               and r.get("terminal", "cost") == "cost"]
        pp = [(pos[int(r["horizon"])] + dodge[("paper-data", "")],
               math.sqrt(r["paper_x"] ** 2 + r["paper_y"] ** 2 + r["paper_z"] ** 2))
              for r in sub if math.isfinite(r["paper_x"])]
        if pp:
            a.plot(*zip(*pp, strict=True), "k^--", label="paper (Table II)")
        a.set_yscale("log")
        readable_log_ticks(a)
        a.set_xticks([pos[n] for n in horizons], [str(n) for n in horizons])
        a.set_xlim(-0.5, len(horizons) - 0.5)
        a.set_xlabel("prediction horizon N (categorical)")
        a.set_title(sc, fontsize=10)
        a.grid(True, which="major", alpha=0.3)
    ax[0, 0].set_ylabel("position RMSE, ‖(x, y, z)‖ [m]")
    ax[0, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=11)
    return save_figure(fig, path, sidecar=True)


def plotly_3d(traces: Sequence[Trace], title: str) -> str | None:
    """An interactive 3-D trajectory view as an HTML ``<div>`` (plotly's JS not included),
    or ``None`` when plotly is not installed."""
    try:
        import plotly.graph_objects as go
    except ImportError:
        return None
    fig = go.Figure()
    ref = next((tr.run for tr in traces if _usable(tr.run)), None)
    if ref is not None:
        rp = ref.ref_position
        fig.add_trace(go.Scatter3d(x=rp[:, 0], y=rp[:, 1], z=rp[:, 2], mode="lines",
                                   name="reference", line={"dash": "dot", "color": "black"}))
    for tr in traces:
        if _usable(tr.run):
            p = tr.run.x[:, 9:12]
            fig.add_trace(go.Scatter3d(x=p[:, 0], y=p[:, 1], z=p[:, 2], mode="lines",
                                       name=tr.label))
    fig.update_layout(
        title=f"{title} — drag to rotate ({NED_NOTE}, z axis reversed so up is up)",
        height=520, margin={"l": 0, "r": 0, "t": 40, "b": 0},
        scene={"xaxis_title": "x [m] (north)", "yaxis_title": "y [m] (east)",
               "zaxis": {"title": {"text": "z [m] (down)"}, "autorange": "reversed"}})
    html: str = fig.to_html(full_html=False, include_plotlyjs=False)
    return html
