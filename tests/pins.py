"""How the pinned results are compared: at stated tolerances, never bit for bit.

The pinned runs and sets (``tests/data``) were computed once; a rerun on another CPU, another
BLAS kernel or after a change that only reorders floating-point operations rounds
differently, and closed-loop flights amplify those differences a little. Each pinned test
therefore compares floats to a tolerance it states (the defaults below) and everything else
(counts, flags, exit reasons, strings) exactly.
"""

from __future__ import annotations

import math
from typing import Any

RUN_ATOL = 1e-6
"""Closed-loop runs: states and RMSEs agree to this, absolute [SI units: m, m/s, rad]."""

RUN_RTOL = 1e-6
"""Closed-loop runs: and to this, relative to the pinned value."""

MOVE_RTOL = 1e-9
"""First moves of a controller (one step from a pinned state): relative tolerance."""


def close(got: Any, want: Any, rtol: float = RUN_RTOL, atol: float = RUN_ATOL) -> bool:
    """``got`` equals ``want`` (nested dicts and lists) with floats within
    ``atol + rtol |want|`` and everything else (ints, strings, flags) exactly."""
    if isinstance(want, dict):
        return (isinstance(got, dict) and set(got) == set(want)
                and all(close(got[k], want[k], rtol, atol) for k in want))
    if isinstance(want, list):
        return (isinstance(got, list) and len(got) == len(want)
                and all(close(g, w, rtol, atol) for g, w in zip(got, want, strict=True)))
    if isinstance(want, float) and isinstance(got, float):
        return math.isfinite(got) and abs(got - want) <= atol + rtol * abs(want)
    return bool(got == want)


def mismatches(got: Any, want: Any, rtol: float = RUN_RTOL, atol: float = RUN_ATOL,
               path: str = "") -> list[str]:
    """The paths at which :func:`close` fails, with both values (for assertion messages)."""
    if isinstance(want, dict) and isinstance(got, dict) and set(got) == set(want):
        return [m for k in sorted(want) for m in mismatches(got[k], want[k], rtol, atol,
                                                             f"{path}.{k}")]
    if (isinstance(want, list) and isinstance(got, list) and len(got) == len(want)):
        return [m for i, (g, w) in enumerate(zip(got, want, strict=True))
                for m in mismatches(g, w, rtol, atol, f"{path}[{i}]")]
    return [] if close(got, want, rtol, atol) else [f"{path or '.'}: got {got!r}, want {want!r}"]
