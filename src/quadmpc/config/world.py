"""Reading the ``[initial]`` state and the ``[reference]`` of a scenario.

A reference is one of the built-in kinds (``hover``, ``step``, ``circle``, ``helix``,
``figure_eight``) or a plug-in ``kind = "module:attribute"``: a callable that takes the
table's other keys as keyword arguments and returns an object with
``sample(t) -> ReferenceSample`` (see :class:`~quadmpc.references.Reference`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.config.plugins import is_plugin, load_plugin
from quadmpc.config.reader import FieldError, Section
from quadmpc.references.sample import Reference, ReferenceSample
from quadmpc.references.shapes import Circle, FigureEight, Helix, Hover

__all__ = ["REFERENCE_KINDS", "initial_state_from_dict", "reference_from_dict"]

REFERENCE_KINDS = ("hover", "step", "circle", "helix", "figure_eight")
"""Built-in reference kinds of a ``[reference]`` table."""


def _sec(data: Mapping[str, Any] | Section | None, path: str) -> Section:
    return data if isinstance(data, Section) else Section(data, path)


def initial_state_from_dict(data: Mapping[str, Any] | Section | None,
                            path: str = "initial") -> NDArray[np.float64]:
    """The initial state (12,) from an ``[initial]`` table.

    Keys: ``position`` [m] and ``velocity`` [m/s] (NED), ``attitude_deg`` (roll, pitch, yaw
    [deg]; roll and pitch in (−90, 90)), ``rates`` [rad/s]; each 3 numbers, default zero.

    Raises
    ------
    FieldError
        Naming the dotted key.
    """
    sec = _sec(data, path)
    x0 = np.zeros(12)
    x0[9:12] = sec.vector("position", 3, [0.0, 0.0, 0.0], min=-1e3, max=1e3, unit="m")
    x0[6:9] = sec.vector("velocity", 3, [0.0, 0.0, 0.0], min=-100.0, max=100.0, unit="m/s")
    att = sec.vector("attitude_deg", 3, [0.0, 0.0, 0.0], min=-360.0, max=360.0, unit="deg")
    if abs(att[0]) >= 90 or abs(att[1]) >= 90:
        name = sec.field_name("attitude_deg")
        raise FieldError(f"{name}: roll and pitch must lie in (-90, 90) deg "
                         f"(the Euler-angle model is singular at ±90), got {att}", name)
    x0[0:3] = np.radians(att)
    x0[3:6] = sec.vector("rates", 3, [0.0, 0.0, 0.0], min=-100.0, max=100.0, unit="rad/s")
    sec.finish()
    return x0


def reference_from_dict(data: Mapping[str, Any] | Section | None,
                        path: str = "reference") -> Reference:
    """The reference described by a ``[reference]`` table.

    Raises
    ------
    FieldError
        Naming the dotted key; for a plug-in, also when it cannot be imported, raises, or
        does not return a reference whose ``sample(0.0)`` is a
        :class:`~quadmpc.references.ReferenceSample`.
    """
    sec = _sec(data, path)
    if is_plugin(sec.data.get("kind")):
        return _plugin_reference(sec)
    kind = sec.choice("kind", REFERENCE_KINDS, "hover")
    yaw = math.radians(sec.number("yaw_deg", 0.0, min=-360.0, max=360.0, unit="deg"))
    ref: Reference
    if kind in ("hover", "step"):
        pos = sec.vector("position", 3, [0.0, 0.0, 0.0], min=-1e3, max=1e3, unit="m")
        if kind == "step":
            initial = sec.vector("initial", 3, [0.0, 0.0, 0.0], min=-1e3, max=1e3, unit="m")
            st = sec.number("step_time", 0.0, min=0.0, max=3600.0, unit="s")
            ref = Hover(tuple(pos), yaw, tuple(initial), st)  # type: ignore[arg-type]
        else:
            ref = Hover(tuple(pos), yaw)  # type: ignore[arg-type]
    elif kind in ("circle", "helix"):
        radius = sec.number("radius", 1.0, positive=True, max=1e3, unit="m")
        omega = sec.number("omega", 0.5, min=-100.0, max=100.0, unit="rad/s")
        centre = sec.vector("centre", 2, [0.0, 0.0], min=-1e3, max=1e3, unit="m")
        altitude = sec.number("altitude", 0.0, min=-1e3, max=1e3, unit="m")
        phase = sec.number("phase", 0.0, min=-100.0, max=100.0, unit="rad")
        climb = sec.number("climb_rate", 0.0 if kind == "circle" else -0.1, min=-100.0,
                           max=100.0, unit="m/s")
        cls = Circle if kind == "circle" else Helix
        ref = cls(radius, omega, (centre[0], centre[1]), altitude, phase, yaw, climb)
    else:
        amp = sec.number("amplitude", 1.0, positive=True, max=1e3, unit="m")
        omega = sec.number("omega", 0.5, min=-100.0, max=100.0, unit="rad/s")
        centre = sec.vector("centre", 2, [0.0, 0.0], min=-1e3, max=1e3, unit="m")
        altitude = sec.number("altitude", 0.0, min=-1e3, max=1e3, unit="m")
        ref = FigureEight(amp, omega, (centre[0], centre[1]), altitude, yaw)
    sec.finish()
    return ref


def _plugin_reference(sec: Section) -> Reference:
    name = sec.field_name("kind")
    target = sec.string("kind")
    factory = load_plugin(target, name)
    options = {k: v for k, v in sec.data.items() if k != "kind"}
    try:
        ref = factory(**options)
        sample = ref.sample(0.0)
    except Exception as exc:
        raise FieldError(f"{name}: reference plug-in {target} failed "
                         f"({type(exc).__name__}: {exc})", name) from exc
    if not isinstance(sample, ReferenceSample):
        raise FieldError(f"{name}: {target} must return a reference whose sample(t) returns a "
                         f"ReferenceSample, got {type(sample).__name__}", name)
    return ref
