"""Reference samples as Python floats for a controller stepping on a time grid (the
cascaded PID's), the numbers of ``reference.sample(t)`` exactly.

A built-in reference (:data:`TIME_FUNCTIONS`, frozen: a function of the time alone) is
sampled :data:`AHEAD` grid steps at once through its ``sample_into`` (elementwise numpy
arithmetic, the same per time); another reference with a matching ``sample_into``
(:func:`~quadmpc.references.horizon_sampler`) one time at a time through it; any other
through ``sample``. ``sample_into`` keeps work buffers on the reference: one reference
object must not be sampled from two threads at once.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quadmpc.argcheck import check_reference
from quadmpc.references.sample import Reference
from quadmpc.references.shapes import Circle, Helix, Hover, horizon_sampler

__all__ = ["AHEAD", "TIME_FUNCTIONS", "ReferenceRows"]

AHEAD = 64
"""Samples of a built-in reference taken at once, on the controller's time grid."""

TIME_FUNCTIONS = (Hover, Circle, Helix)
"""Reference types whose samples depend on the time alone (frozen dataclasses), so that
samples taken ahead are the ones a later call would take."""


class ReferenceRows:
    """``[position (3), velocity (3), acceleration (3), yaw, yaw_rate]`` of a reference
    at a time [m, m/s, m/s², rad, rad/s], as a list of 11 floats (see the module notes)."""

    def __init__(self) -> None:
        self._ts = np.zeros(1)   # the time of a one-time sample, and its (1, 11) row
        self._row = np.zeros((1, 11))
        self.clear()

    def clear(self) -> None:
        """Forget the reference and the samples taken ahead."""
        self._ref: object = None
        self._fill: Callable[..., bool] | None = None
        self._ahead = False   # sampled ahead on the time grid: times, rows, next index
        self._times: list[float] = []
        self._rows: list[list[float]] = []
        self._next = 0

    @property
    def ahead(self) -> int:
        """How many samples are held ahead (0 when the last call sampled one time)."""
        return len(self._times)

    def __call__(self, t: float, reference: Reference, dt: float) -> list[float]:
        """``[position (3), velocity (3), acceleration (3), yaw, yaw_rate]`` at ``t``.

        A built-in reference is sampled :data:`AHEAD` steps of ``dt`` [s] at once when ``t``
        is on the grid ``k dt`` (as in the simulator); each sample is the one ``sample(t)``
        gives (elementwise arithmetic, tested)."""
        if reference is not self._ref:
            self._ref, self._fill = reference, horizon_sampler(reference)
            self._ahead = self._fill is not None and type(reference) in TIME_FUNCTIONS
            self._times, self._next = [], 0
        fill = self._fill
        if self._ahead:
            j = self._next
            if j < len(self._times) and self._times[j] == t:
                self._next = j + 1
                return self._rows[j]
            k = round(t / dt)
            if k * dt == t:
                ts = np.arange(k, k + AHEAD) * dt
                rows = np.empty((AHEAD, 11))
                fill(ts, rows)  # type: ignore[misc]  # not None where _ahead
                self._times, self._rows, self._next = ts.tolist(), rows.tolist(), 1
                return self._rows[0]
        if fill is not None:
            self._ts[0] = t
            fill(self._ts, self._row)
            return self._row[0].tolist()
        try:
            smp = reference.sample(t)
        except AttributeError:
            check_reference(reference)
            raise
        return (np.asarray(smp.position, float).reshape(3).tolist()
                + np.asarray(smp.velocity, float).reshape(3).tolist()
                + np.asarray(smp.acceleration, float).reshape(3).tolist()
                + [float(np.asarray(smp.yaw)), float(np.asarray(smp.yaw_rate))])
