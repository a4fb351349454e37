"""Matplotlib figures of runs. Frame: NED, so the z axis points **down**; every axis is
labelled with its unit. Figures are written with the non-interactive Agg backend."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from quadmpc.sim.result import SimResult

__all__ = ["axes_summary", "new_figure", "plot_run", "save_figure", "vehicle_label"]


def new_figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    """A figure and a 2-D array of axes, on the Agg backend (no display needed)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = np.asarray(fig.subplots(nrows, ncols, squeeze=False))
    return fig, axes


def axes_summary(fig: Figure) -> dict[str, Any]:
    """What each axes of a drawn figure shows: limits, scales, ticks and their labels,
    inverted axes, labels, titles and legend entries (for checks without looking at pixels).

    Returns
    -------
    dict
        ``suptitle`` and ``axes``: one dict per visible axes with ``title``, ``xlabel``,
        ``ylabel``, ``xlim``, ``ylim``, ``xscale``, ``yscale``, ``xticks``/``yticks``
        (positions inside the limits), ``xticklabels``/``yticklabels`` (their text),
        ``x_inverted``, ``y_inverted``, ``lines`` (labels of labelled lines), ``legend``
        (the entries of the axes' own legend, empty without one), ``texts`` (annotations)
        and, for 3-D axes, ``zlabel``, ``zlim`` and ``z_inverted``; ``legends``: the entries
        of each figure-level legend.
    """

    def ticks(axis: Any, lim: tuple[float, float]) -> tuple[list[float], list[str]]:
        lo, hi = min(lim), max(lim)
        pos, lab = [], []
        for tk, tl in zip(axis.get_ticklocs(), axis.get_ticklabels(), strict=False):
            if lo - 1e-12 * max(1.0, abs(lo)) <= tk <= hi + 1e-12 * max(1.0, abs(hi)):
                pos.append(float(tk))
                lab.append(tl.get_text())
        return pos, lab

    out: list[dict[str, Any]] = []
    for ax in fig.get_axes():
        if not ax.get_visible():
            continue
        d: dict[str, Any] = {"title": ax.get_title(), "xlabel": ax.get_xlabel(),
                             "ylabel": ax.get_ylabel(), "xlim": [float(v) for v in ax.get_xlim()],
                             "ylim": [float(v) for v in ax.get_ylim()],
                             "xscale": ax.get_xscale(), "yscale": ax.get_yscale(),
                             "x_inverted": bool(ax.xaxis_inverted()),
                             "y_inverted": bool(ax.yaxis_inverted()),
                             "lines": [str(ln.get_label()) for ln in ax.get_lines()
                                       if not str(ln.get_label()).startswith("_")],
                             "legend": _entries(ax.get_legend()),
                             "texts": [t.get_text() for t in ax.texts]}
        d["xticks"], d["xticklabels"] = ticks(ax.xaxis, ax.get_xlim())
        d["yticks"], d["yticklabels"] = ticks(ax.yaxis, ax.get_ylim())
        if hasattr(ax, "get_zlim"):
            ax3: Any = ax
            d["zlabel"] = ax3.get_zlabel()
            d["zlim"] = [float(v) for v in ax3.get_zlim()]
            d["z_inverted"] = bool(ax3.zaxis_inverted())
        out.append(d)
    return {"suptitle": fig.get_suptitle(), "axes": out,
            "legends": [_entries(lg) for lg in fig.legends]}


def _entries(legend: Any) -> list[str]:
    """The entry texts of a matplotlib legend (``[]`` for ``None``)."""
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def save_figure(fig: Figure, path: str | Path, dpi: int = 110, sidecar: bool = False) -> Path:
    """Write ``fig`` as PNG and return the path.

    With ``sidecar``, also write :func:`axes_summary` next to it as ``NAME.axes.json``.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    if sidecar:
        from quadmpc.runtime.io import write_json

        write_json(p.with_suffix(".axes.json"), axes_summary(fig), indent=1)
    return p


def vehicle_label(params: Any, preset: str | None = None) -> str:
    """The vehicle in words: ``"bresciani (1 kg, + frame)"``.

    Parameters
    ----------
    params : QuadrotorParams or mapping
        The vehicle's parameters (a mapping such as ``SimResult.metadata["params"]``).
    preset : str, optional
        The preset the parameters came from; without it, the preset whose parameters they
        equal, else ``"custom vehicle"``.
    """
    from quadmpc import vehicles

    d = dict(params) if isinstance(params, Mapping) else dataclasses.asdict(params)

    def same(a: Any, b: Any) -> bool:
        if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
        if isinstance(a, (int, float)) and isinstance(b, (int, float)):
            return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
        return bool(a == b)

    if preset is None:
        preset = next((n for n in vehicles.names()
                       if all(same(d.get(k), v) for k, v in
                              dataclasses.asdict(vehicles.get(n)).items())), None)
    m, frame = d.get("m"), d.get("frame")
    facts = ", ".join([*([f"{m:g} kg"] if isinstance(m, (int, float)) else []),
                       *([f"{frame} frame"] if frame else [])])
    name = preset or "custom vehicle"
    return f"{name} ({facts})" if facts else name


def plot_run(result: SimResult, path: str | Path, title: str = "",
             labels: Sequence[str] = (), sidecar: bool = False,
             vehicle: str | None = None) -> Path:
    """States (position, velocity, attitude, rates) and inputs of one run, NED frame.

    Every panel's legend sits above it, covering no curve; the title names the scenario,
    the controller, the vehicle and how the run ended.

    Parameters
    ----------
    result : SimResult
    path : str or Path
        PNG file to write.
    title : str
        Figure title.
    labels : sequence of str
        Unused placeholder for API symmetry with multi-run plots.
    sidecar : bool
        Also write the axes summary ``NAME.axes.json`` (:func:`save_figure`).
    vehicle : str, optional
        The vehicle as named in the title (default: :func:`vehicle_label` of
        ``result.metadata["params"]``, left out when the run did not record it).
    """
    fig, ax = new_figure(4, 2, (11, 11))
    t = result.t
    x = result.x
    for i, n in enumerate(("x (north)", "y (east)")):
        line = ax[0, 0].plot(t, x[:, 9 + i], label=n)[0]
        ax[0, 0].plot(t, result.ref_position[:, i], "--", color=line.get_color(), lw=1,
                      label=f"{n.split()[0]} ref")
    ax[0, 0].set_ylabel("horizontal position [m]")
    line = ax[0, 1].plot(t, x[:, 11], label="z")[0]
    ax[0, 1].plot(t, result.ref_position[:, 2], "--", color=line.get_color(), lw=1,
                  label="z ref")
    ax[0, 1].set_ylabel("z [m] (down; axis inverted)")
    ax[0, 1].invert_yaxis()
    for i, n in enumerate(("vx", "vy", "vz (down)")):
        ax[1, 0].plot(t, x[:, 6 + i], label=n)
    ax[1, 0].set_ylabel("velocity [m/s]")
    for i, n in enumerate(("φ roll", "θ pitch", "ψ yaw")):
        ax[1, 1].plot(t, np.degrees(x[:, i]), label=n)
    ax[1, 1].set_ylabel("attitude [deg]")
    for i, n in enumerate(("p", "q", "r")):
        ax[2, 0].plot(t, x[:, 3 + i], label=n)
    ax[2, 0].set_ylabel("body rates [rad/s]")
    tu = t[: result.u_applied.shape[0]]
    ax[2, 1].step(tu, result.u_applied[:, 0], where="post", label="ft applied")
    ax[2, 1].step(tu, result.u_cmd[:, 0], where="post", ls=":", label="ft commanded")
    ax[2, 1].set_ylabel("thrust [N]")
    for i, n in enumerate(("τx", "τy", "τz")):
        ax[3, 0].step(tu, result.u_applied[:, 1 + i], where="post", label=n)
    ax[3, 0].set_ylabel("torque [N·m]")
    ax[3, 1].plot(t, np.linalg.norm(x[:, 9:12] - result.ref_position, axis=1),
                  label="‖p − p_ref‖")
    ax[3, 1].set_ylabel("position error [m]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, ncols=4, loc="lower left", bbox_to_anchor=(0.0, 1.0),
                 frameon=False, borderaxespad=0.1, handlelength=1.8)  # above the panel
    for a in ax[-1]:
        a.set_xlabel("time [s]")
    if vehicle is None and result.metadata.get("params") is not None:
        vehicle = vehicle_label(result.metadata["params"])
    who = " on ".join(str(w) for w in (result.metadata.get("controller"), vehicle) if w)
    name = title or (" — ".join(w for w in (str(result.metadata.get("scenario", "run")), who)
                                if w) + f"; exit: {result.exit_reason.value}")
    fig.suptitle(f"{name}\n(NED frame: z down; the z axis is drawn inverted so up is up)")
    return save_figure(fig, path, sidecar=sidecar)
