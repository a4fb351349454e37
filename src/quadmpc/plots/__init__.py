"""Matplotlib figures of runs and of the paper's reproduction."""

from quadmpc.plots.runs import (
    axes_summary,
    new_figure,
    plot_run,
    save_figure,
    vehicle_label,
)

__all__ = [
    "axes_summary",
    "new_figure",
    "plot_run",
    "save_figure",
    "vehicle_label",
]
