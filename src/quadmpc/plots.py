"""Matplotlib figures of runs. Frame: NED, so the z axis points **down**; every axis is
labelled with its unit. Figures are written with the non-interactive Agg backend."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from .sim import SimResult

__all__ = ["new_figure", "plot_run", "save_figure"]


def new_figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    """A figure and a 2-D array of axes, on the Agg backend (no display needed)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = np.asarray(fig.subplots(nrows, ncols, squeeze=False))
    return fig, axes


def save_figure(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` as PNG and return the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    return p


def plot_run(result: SimResult, path: str | Path, title: str = "",
             labels: Sequence[str] = ()) -> Path:
    """States (position, velocity, attitude, rates) and inputs of one run, NED frame.

    Parameters
    ----------
    result : SimResult
    path : str or Path
        PNG file to write.
    title : str
        Figure title.
    labels : sequence of str
        Unused placeholder for API symmetry with multi-run plots.
    """
    fig, ax = new_figure(3, 2, (11, 8.5))
    t = result.t
    x = result.x
    names = ("x", "y", "z")
    for i, n in enumerate(names):
        line = ax[0, 0].plot(t, x[:, 9 + i], label=n)[0]
        ax[0, 0].plot(t, result.ref_position[:, i], "--", color=line.get_color(), lw=1,
                      label=f"{n} ref")
    ax[0, 0].set_ylabel("position [m] (NED, z down)")
    for i, n in enumerate(("vx", "vy", "vz")):
        ax[0, 1].plot(t, x[:, 6 + i], label=n)
    ax[0, 1].set_ylabel("velocity [m/s]")
    for i, n in enumerate(("φ roll", "θ pitch", "ψ yaw")):
        ax[1, 0].plot(t, np.degrees(x[:, i]), label=n)
    ax[1, 0].set_ylabel("attitude [deg]")
    for i, n in enumerate(("p", "q", "r")):
        ax[1, 1].plot(t, x[:, 3 + i], label=n)
    ax[1, 1].set_ylabel("body rates [rad/s]")
    tu = t[: result.u_applied.shape[0]]
    ax[2, 0].step(tu, result.u_applied[:, 0], where="post", label="ft applied")
    ax[2, 0].step(tu, result.u_cmd[:, 0], where="post", ls=":", label="ft commanded")
    ax[2, 0].set_ylabel("thrust [N]")
    for i, n in enumerate(("τx", "τy", "τz")):
        ax[2, 1].step(tu, result.u_applied[:, 1 + i], where="post", label=n)
    ax[2, 1].set_ylabel("torque [N·m]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, ncols=2)
    for a in ax[-1]:
        a.set_xlabel("time [s]")
    fig.suptitle(title or f"{result.metadata.get('scenario', 'run')} — "
                 f"{result.metadata.get('controller', '')} (exit: {result.exit_reason.value})")
    return save_figure(fig, path)
