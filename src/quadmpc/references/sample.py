"""The reference protocol: :class:`ReferenceSample` and :class:`Reference`, and the two
helpers every built-in reference uses to accept a time or an array of times.

Re-exported by :mod:`quadmpc.references`, which most code imports them from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Reference", "ReferenceSample", "finish_sample", "sample_times"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ReferenceSample:
    """Reference values at one time ``(3,)``/``()`` or many times ``(n, 3)``/``(n,)``.

    Attributes
    ----------
    position : ndarray, shape (..., 3)
        [m], NED.
    velocity : ndarray, shape (..., 3)
        [m/s].
    acceleration : ndarray, shape (..., 3)
        [m/s²].
    yaw : ndarray, shape (...)
        [rad].
    yaw_rate : ndarray, shape (...)
        [rad/s].
    """

    position: Array
    velocity: Array
    acceleration: Array
    yaw: Array
    yaw_rate: Array


@runtime_checkable
class Reference(Protocol):
    """Anything with ``sample(t) -> ReferenceSample``."""

    def sample(self, t: float | ArrayLike) -> ReferenceSample:
        """Reference at time(s) ``t`` [s]."""
        ...


def sample_times(t: float | ArrayLike) -> tuple[Array, bool]:
    """``t`` as a 1-D float array of finite times, and whether it was a scalar."""
    a = np.asarray(t, dtype=float)
    if a.ndim > 1:
        raise ValueError(f"t must be a scalar or a 1-D array of times, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("reference time must be finite")
    return (a.reshape(1) if a.ndim == 0 else a), a.ndim == 0


def finish_sample(pos: Array, vel: Array, acc: Array, yaw: Array, yaw_rate: Array,
                  scalar: bool) -> ReferenceSample:
    """The :class:`ReferenceSample` of per-time arrays; with ``scalar`` the first row."""
    if scalar:
        return ReferenceSample(pos[0], vel[0], acc[0], yaw[0], yaw_rate[0])
    return ReferenceSample(pos, vel, acc, yaw, yaw_rate)


# documented, and pickled, under the module users import them from
ReferenceSample.__module__ = Reference.__module__ = "quadmpc.references"
