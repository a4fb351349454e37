"""What the paper figures draw: labelled runs (:class:`Trace`) and plotted states
(:class:`StateSpec`, with the usual ones as constants), in the NED frame (z down)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "DEG",
    "NED_NOTE",
    "PITCH",
    "ROLL",
    "X_POS",
    "YAW",
    "Y_POS",
    "Z_POS",
    "StateSpec",
    "Trace",
    "first_usable",
    "is_usable",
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


def is_usable(run: Any) -> bool:
    """True if ``run`` is not ``None`` and has more than one time sample."""
    return run is not None and getattr(run, "t", np.zeros(0)).size > 1


def first_usable(traces: Sequence[Trace]) -> Any:
    """The run of the first usable trace (:func:`is_usable`), or ``None``: the one whose
    ``ref_position`` a figure draws as the reference."""
    return next((tr.run for tr in traces if is_usable(tr.run)), None)
