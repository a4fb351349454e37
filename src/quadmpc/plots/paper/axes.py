"""Axis helpers shared by the paper figures: ranges that leave diverging traces off scale
(with a note saying so), readable log-axis ticks, and the note of a panel without data."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from quadmpc.plots.paper.traces import Trace, is_usable

__all__ = ["note_missing", "note_off_scale", "readable_log_ticks", "value_span"]


def value_span(values: Sequence[np.ndarray], margin: float = 0.08) -> tuple[float, float] | None:
    """``(lo, hi)`` of the finite values with a margin of ``margin`` times their range (at
    least 1e-3) on each side, or ``None`` when there is no finite value."""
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


def note_off_scale(ax: Any, traces: Sequence[Trace], scale_by: Sequence[str],
                   series: Callable[..., Any], what: str = "") -> None:
    """Note (in the axes) the traces drawn off the axis range, with their full range.

    Parameters
    ----------
    ax : matplotlib Axes
    traces : sequence of Trace
    scale_by : sequence of str
        Labels of the traces that set the range; every other usable trace is noted.
    series : callable
        ``series(run)`` gives the plotted values of a run (their min and max are noted).
    what : str
        Text put before the range (e.g. ``"distance from the origin "``).
    """
    off = [tr for tr in traces if tr.label not in scale_by and is_usable(tr.run)]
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


def note_missing(ax: Any, what: str) -> None:
    """Write "``what``: no data (run failed)" in the middle of an axes."""
    ax.text(0.5, 0.5, f"{what}: no data (run failed)", ha="center", va="center",
            transform=ax.transAxes, color="0.4")
