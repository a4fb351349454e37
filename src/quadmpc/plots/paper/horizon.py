"""Table II as a figure: position RMSE against the prediction horizon, ours and the
paper's."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from quadmpc.plots.paper.axes import readable_log_ticks
from quadmpc.plots.runs import new_figure, save_figure

__all__ = ["fig_horizon"]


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
