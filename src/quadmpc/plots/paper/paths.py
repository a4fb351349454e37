"""Trajectory figures: the 3-D path with the reference (Figs 8, 10), the horizontal path
with the position error (Fig. 12), and the interactive 3-D view of the HTML report
(:func:`plotly_3d`, when plotly is installed)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from quadmpc.plots.paper.axes import note_missing, note_off_scale, readable_log_ticks, value_span
from quadmpc.plots.paper.traces import NED_NOTE, Trace, first_usable, is_usable
from quadmpc.plots.runs import new_figure, save_figure

__all__ = ["fig_3d", "fig_xy_compare", "plotly_3d"]


def fig_3d(traces: Sequence[Trace], path: str | Path, title: str) -> Path:
    """Figs 8/10: 3-D trajectory with the reference (NED; the z axis is inverted so up is up)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 6.5), layout="constrained")
    a = fig.add_subplot(projection="3d")
    ref = first_usable(traces)
    if ref is not None:
        a.plot(ref.ref_position[:, 0], ref.ref_position[:, 1], ref.ref_position[:, 2], "k:",
               lw=1.3, label="reference")
    for tr in traces:
        if is_usable(tr.run):
            p = tr.run.x[:, 9:12]
            a.plot(p[:, 0], p[:, 1], p[:, 2], tr.style, lw=1.5, label=tr.label)
            a.scatter(*p[0], marker="o", s=12)
    if ref is None:
        a.text2D(0.3, 0.5, "no data (runs failed)", transform=a.transAxes)
    pts = [tr.run.x[:, 9:12] for tr in traces if is_usable(tr.run)]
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
    a.set_xlabel("x [m] (north)", labelpad=8)
    a.set_ylabel("y [m] (east)", labelpad=8)
    a.set_zlabel("z [m] (down)", labelpad=14)  # clear of the tick labels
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
    ref = first_usable(traces)
    if ref is not None:
        a.plot(ref.ref_position[:, 1], ref.ref_position[:, 0], "k:", lw=1.3, label="reference")
    for tr in traces:
        if is_usable(tr.run):
            r = tr.run
            a.plot(r.x[:, 10], r.x[:, 9], tr.style, lw=1.4, label=tr.label)
            err = np.linalg.norm(r.x[:, 9:12] - r.ref_position, axis=1)
            b.plot(r.t, np.where(err > 0, err, np.nan), tr.style, lw=1.4, label=tr.label)
    if ref is None:
        note_missing(a, "path")
        note_missing(b, "error")
    a.set_xlabel("y [m] (east)")
    a.set_ylabel("x [m] (north)")
    if scale_by is not None and ref is not None:
        keep = [tr.run for tr in traces if tr.label in scale_by and is_usable(tr.run)]
        ys = value_span([r.x[:, 10] for r in keep] + [ref.ref_position[:, 1]])
        xs = value_span([r.x[:, 9] for r in keep] + [ref.ref_position[:, 0]])
        if ys is not None and xs is not None:
            half = max(ys[1] - ys[0], xs[1] - xs[0]) / 2
            cy, cx = sum(ys) / 2, sum(xs) / 2
            a.set_xlim(cy - half, cy + half)
            a.set_ylim(cx - half, cx + half)
        note_off_scale(a, traces, scale_by, lambda r: np.linalg.norm(r.x[:, 9:11], axis=1),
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


def plotly_3d(traces: Sequence[Trace], title: str) -> str | None:
    """An interactive 3-D trajectory view as an HTML ``<div>`` (plotly's JS not included),
    or ``None`` when plotly is not installed."""
    try:
        import plotly.graph_objects as go
    except ImportError:
        return None
    fig = go.Figure()
    ref = first_usable(traces)
    if ref is not None:
        rp = ref.ref_position
        fig.add_trace(go.Scatter3d(x=rp[:, 0], y=rp[:, 1], z=rp[:, 2], mode="lines",
                                   name="reference", line={"dash": "dot", "color": "black"}))
    for tr in traces:
        if is_usable(tr.run):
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
