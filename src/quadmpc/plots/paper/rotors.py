"""Rotor-speed figure (Fig. 5) and the time window in which the traces' rotor speeds
differ."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from quadmpc.plots.paper.axes import note_missing
from quadmpc.plots.paper.states import column_title, identical_columns, label_identical
from quadmpc.plots.paper.traces import Trace, layered_widths
from quadmpc.plots.runs import new_figure, save_figure

__all__ = ["action_window", "fig_rotor_speeds"]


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
    which the speeds move (:func:`action_window`), the bottom row shows the whole run.

    The lines of a column take distinct styles and widths (widest first), so that one drawn
    over another stays visible; a line identical to an earlier one to plotting precision
    says so in the legend, and a column that repeats another says so in its title. The
    legend sits below the panels, covering none of them.
    """
    modes = list(runs)
    zoom = action_window([tr for m in modes for tr in runs[m]], rotor)

    def speeds(r: Any) -> np.ndarray:  # one value a sample of t: the last one held
        w = np.asarray(getattr(r, "rotor_speeds", np.zeros((0, 4))))[:, rotor]
        return np.append(w, w[-1:]) if w.size else np.zeros(0)

    same = identical_columns(runs, speeds)
    fig, ax = new_figure(2, len(modes), (5.2 * len(modes), 6.8))
    for j, mode in enumerate(modes):
        traces = label_identical(runs[mode], speeds)
        widths = layered_widths(len(traces))
        for i in range(2):
            a = ax[i, j]
            any_ok = False
            for tr, lw in zip(traces, widths, strict=True):
                r = tr.run
                if r is None or getattr(r, "rotor_speeds", np.zeros((0, 4))).shape[0] == 0:
                    continue
                any_ok = True
                n = r.rotor_speeds.shape[0]
                a.step(r.t[:n], r.rotor_speeds[:, rotor], tr.style, where="post", lw=lw,
                       label=tr.label)
            if not any_ok:
                note_missing(a, "rotor speed")
            if omega_max is not None:
                a.axhline(omega_max, color="r", ls="--", lw=0.8, label="ω_max")
            if omega_hover is not None:
                a.axhline(omega_hover, color="0.5", ls=":", lw=0.8, label="hover")
            if i == 0 and math.isfinite(zoom):
                a.set_xlim(0.0, zoom)
                a.set_title(f"{column_title(mode, same)}\nfirst {zoom:.2g} s (where ω₁ "
                            "moves)", fontsize=10)
            elif i == 0:
                a.set_title(column_title(mode, same), fontsize=10)
            else:
                a.set_title("whole run", fontsize=9)
            a.set_xlabel("time [s]")
            a.grid(True, alpha=0.3)
        ax[0, j].set_ylabel(f"ω{rotor + 1} [rad/s]")
        ax[1, j].set_ylabel(f"ω{rotor + 1} [rad/s]")
    h, lab = ax[0, 0].get_legend_handles_labels()
    if h:
        fig.legend(h, lab, fontsize=8, ncols=min(len(h), 7), loc="outside lower center")
    fig.suptitle(title, fontsize=11)
    return save_figure(fig, path, sidecar=True)
