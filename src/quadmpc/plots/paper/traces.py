"""What the paper figures draw: labelled runs (:class:`Trace`) and plotted states
(:class:`StateSpec`, with the usual ones as constants), in the NED frame (z down)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "DEG",
    "LINE_STYLES",
    "NED_NOTE",
    "PITCH",
    "PLOT_TOL",
    "ROLL",
    "X_POS",
    "YAW",
    "Y_POS",
    "Z_POS",
    "StateSpec",
    "Trace",
    "first_usable",
    "identical_groups",
    "is_usable",
    "joint_label",
    "layered_widths",
]

NED_NOTE = "NED frame: z down"

PLOT_TOL = 2e-3
"""Two curves are *identical to plotting precision* when they differ by at most this fraction
of the plotted range (under one pixel on the report's panels)."""
LINE_STYLES = ("-", "--", "-.", ":")
"""Line styles given in turn to the lines of one panel (weight studies, rotor speeds)."""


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


def is_usable(run: Any) -> bool:
    """True if ``run`` is not ``None`` and has more than one time sample."""
    return run is not None and getattr(run, "t", np.zeros(0)).size > 1


def first_usable(traces: Sequence[Trace]) -> Any:
    """The run of the first usable trace (:func:`is_usable`), or ``None``: the one whose
    ``ref_position`` a figure draws as the reference."""
    return next((tr.run for tr in traces if is_usable(tr.run)), None)


def identical_groups(traces: Sequence[Trace], series: Callable[[Any], np.ndarray],
                     tol: float = PLOT_TOL) -> list[list[int]]:
    """Indices of ``traces`` grouped by curves identical to plotting precision.

    Parameters
    ----------
    traces : sequence of Trace
    series : callable
        ``series(run)`` gives the plotted values of a usable run, shape (n,) or (n, k) (one
        column per panel).
    tol : float
        Largest difference, as a fraction of each column's range over every trace.

    Returns
    -------
    list of list of int
        One list per distinct curve, in order of first appearance (unusable traces, and
        those whose series is empty, alone).
    """
    vals: list[np.ndarray | None] = []
    for tr in traces:
        v = np.asarray(series(tr.run), float) if is_usable(tr.run) else None
        vals.append(None if v is None or v.size == 0 else v.reshape(v.shape[0], -1))
    ok = [v for v in vals if v is not None]
    span = (np.nanmax([np.nanmax(v, axis=0) for v in ok], axis=0)
            - np.nanmin([np.nanmin(v, axis=0) for v in ok], axis=0)) if ok else np.zeros(0)
    groups: list[list[int]] = []
    for i, v in enumerate(vals):
        for g in groups:
            w = vals[g[0]]
            if (v is not None and w is not None and v.shape == w.shape
                    and bool(np.all(np.abs(v - w) <= tol * np.maximum(span, 1e-12)))):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def joint_label(labels: Sequence[str]) -> str:
    """One legend entry for identical curves: ``["MPC paper mode", "MPC preview mode"]`` →
    ``"MPC paper = preview mode (identical)"`` (the words they share said once)."""
    if len(labels) < 2:
        return labels[0] if labels else ""
    words = [lab.split(" ") for lab in labels]
    pre = 0
    while all(len(w) > pre + 1 and w[pre] == words[0][pre] for w in words):
        pre += 1
    post = 0
    while all(len(w) > pre + post + 1 and w[-1 - post] == words[0][-1 - post] for w in words):
        post += 1
    mid = " = ".join(" ".join(w[pre:len(w) - post]) for w in words)
    return " ".join([*words[0][:pre], mid, *words[0][len(words[0]) - post:]]) + " (identical)"


def layered_widths(n: int, thin: float = 1.0, step: float = 0.5) -> list[float]:
    """Line widths for ``n`` overlaid lines, widest first: a line drawn over an identical one
    leaves the earlier one showing at its sides."""
    return [thin + step * (n - 1 - i) for i in range(n)]
