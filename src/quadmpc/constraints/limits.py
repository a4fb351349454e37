"""Per-coordinate bounds by name (``{name: b or [lo, hi]}``, ``_deg`` keys for angles) and
boxes with such bounds replacing their own: how Python, TOML and ``--set`` change a box."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from quadmpc.constraints.polytopes import Box

__all__ = ["ANGLE_NAMES", "limited_box", "parse_limits"]


ANGLE_NAMES = frozenset({"phi", "theta", "psi", "p", "q", "r"})
"""States that also take a ``<name>_deg`` key in limits (degrees, degrees per second)."""


def parse_limits(limits: Mapping[str, Any], names: tuple[str, ...], what: str
                 ) -> dict[str, tuple[float, float]]:
    """Per-coordinate bounds in SI units from ``{name: b or [lo, hi]}``.

    Parameters
    ----------
    limits : mapping
        Keys: names from ``names`` (SI units: rad, rad/s, m/s, m, N, N·m; deviation inputs)
        or, for the angles and body rates, ``<name>_deg`` (degrees, degrees per second).
        Values: a number ``b > 0`` (bounds ``±b``; ``inf`` for none) or ``[lo, hi]`` with
        ``lo ≤ 0 ≤ hi`` (the box must contain hover).
    names : tuple of str
        The box's coordinate names.
    what : str
        Name of the argument in messages (``"state_box"``).

    Returns
    -------
    dict
        ``name → (lo, hi)`` in SI units.

    Raises
    ------
    ValueError
        An unknown name, a name given twice (with and without ``_deg``), or a bad value.
    """
    if not isinstance(limits, Mapping):
        raise ValueError(f"{what} must be a Box or a mapping name -> bound, got "
                         f"{type(limits).__name__}")
    out: dict[str, tuple[float, float]] = {}
    for key, value in limits.items():
        deg = isinstance(key, str) and key.endswith("_deg") and key[:-4] in ANGLE_NAMES
        name = key[:-4] if deg else key
        if name not in names or (not deg and isinstance(key, str) and key.endswith("_deg")):
            allowed = [*names, *(f"{n}_deg" for n in names if n in ANGLE_NAMES)]
            raise ValueError(f"{what}: unknown key {key!r}; expected one of {allowed}")
        if name in out:
            raise ValueError(f"{what}: {name} given twice (as {name} and {name}_deg)")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            pair = (-float(value), float(value))
            if not value > 0:
                raise ValueError(f"{what}.{key} must be a bound > 0 (or [lo, hi]), got "
                                 f"{value!r}")
        elif (isinstance(value, (list, tuple)) and len(value) == 2
              and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            pair = (float(value[0]), float(value[1]))
        else:
            raise ValueError(f"{what}.{key} must be a number b > 0 or [lo, hi], got {value!r}")
        if math.isnan(pair[0] + pair[1]) or not pair[0] <= 0.0 <= pair[1]:
            raise ValueError(f"{what}.{key} must satisfy lo <= 0 <= hi (the box contains "
                             f"hover), got {list(pair)}")
        scale = math.pi / 180.0 if deg else 1.0
        out[name] = (pair[0] * scale, pair[1] * scale)
    return out


def limited_box(box: Box, limits: Mapping[str, Any], what: str = "box") -> Box:
    """``box`` with the bounds of :func:`parse_limits` ``(limits)`` replacing its own."""
    parsed = parse_limits(limits, box.names, what)
    lo, hi = box.lower.copy(), box.upper.copy()
    for name, (a, b) in parsed.items():
        i = box.names.index(name)
        lo[i], hi[i] = a, b
    return Box(lo, hi, box.names)
