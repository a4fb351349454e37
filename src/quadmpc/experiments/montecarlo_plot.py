"""The Monte-Carlo campaign's figure: error distributions per controller."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["plot_errors"]


def plot_errors(result: Any, path: Any) -> Any:
    """Error distributions: empirical CDF of the post-settling RMSE per controller (log axis),
    the threshold marked; early exits plotted at the right edge.

    Parameters
    ----------
    result : CampaignResult
        From :func:`quadmpc.experiments.montecarlo.run_campaign`.
    path : str or Path
        The PNG file.
    """
    from quadmpc.plots.runs import new_figure, save_figure

    cfg = result.config
    fig, axes = new_figure(1, 2, (11.0, 4.2))
    ax, bx = axes[0, 0], axes[0, 1]
    vals_all = [r["rmse_after_settle"] for r in result.rows if r["rmse_after_settle"]]
    hi = max([cfg.threshold * 10, *vals_all]) if vals_all else cfg.threshold * 10
    lo = max(1e-4, min([cfg.threshold / 100, *vals_all])) if vals_all else cfg.threshold / 100
    bins = np.geomspace(lo, hi * 1.01, 40)
    for name in cfg.controllers:
        rs = [r for r in result.rows if r["controller"] == name]
        if not rs:
            continue
        v = np.array([r["rmse_after_settle"] if r["rmse_after_settle"] is not None else np.inf
                      for r in rs], float)
        xs = np.sort(np.where(np.isfinite(v), v, hi))
        ys = np.arange(1, xs.size + 1) / xs.size
        frac = result.summary[name]["fraction_tracked"]
        ax.step(xs, ys, where="post", label=f"{name} (tracked {100 * frac:.1f} %)")
        bx.hist(np.where(np.isfinite(v), v, hi), bins=bins, histtype="step", label=name)
    for a in (ax, bx):
        a.set_xscale("log")
        a.axvline(cfg.threshold, color="k", ls="--", lw=1)
        a.set_xlabel(f"3-D position RMSE after t = {cfg.settle_time:g} s [m]")
        a.grid(True, which="both", alpha=0.3)
    ax.set_ylabel("fraction of runs with RMSE ≤ x")
    from matplotlib.ticker import MaxNLocator

    bx.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts are whole runs
    bx.set_ylabel(f"runs per controller (of {cfg.runs} draws)")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(f"Monte-Carlo, {cfg.runs} draws ({cfg.reference}); dashed: threshold "
                 f"{cfg.threshold:g} m", fontsize=9)
    bx.set_title("histogram (early exits at the right edge)", fontsize=9)
    return save_figure(fig, path)
