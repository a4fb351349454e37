"""A per-step time budget around any controller: overruns measured, flagged, counted, and
optionally answered with the previous input.

:class:`DeadlineGuard` times each call of the wrapped controller's ``step`` with a monotonic
clock. A step that took longer than ``budget_s`` is an **overrun**: it is flagged in
``info.extra["deadline"]``, counted in :attr:`DeadlineGuard.overruns` (the step indices in
:attr:`DeadlineGuard.overrun_steps`), and with ``on_overrun="previous"`` the command returned
is the previous step's (``info.fallback = "previous_input"``): a late command would be applied
late on a real vehicle, and holding the last on-time command is the usual real-time answer.

The wrapped step is not interrupted: Python cannot pre-empt it, so the guard reports the
overrun when the step returns. A hard real-time loop needs the solver in its own thread or
process; the guard is what tells you whether you need that. With ``on_overrun="previous"``
the wrapped controller's internal state (warm starts, observers) still believes its own late
command was applied.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import Controller, StepInfo, with_extra
from quadmpc.references.sample import Reference

__all__ = ["FALLBACK_PREVIOUS", "DeadlineGuard"]

Array = NDArray[np.float64]

FALLBACK_PREVIOUS = "previous_input"
"""``StepInfo.fallback`` when an overrun made the guard return the previous command."""


class DeadlineGuard:
    """Wrap ``controller`` with a per-step time budget.

    Parameters
    ----------
    controller : Controller
        Any object with the controller protocol; its ``dt`` is the guard's.
    budget_s : float
        Time allowed for one ``step`` call [s] (e.g. a fraction of ``dt``).
    on_overrun : {"flag", "previous"}
        ``"flag"``: return the late command and flag it. ``"previous"``: return the previous
        step's command instead (on the very first step there is none: the late command is
        returned and flagged).
    clock : callable, optional
        Monotonic clock in seconds (default :func:`time.perf_counter`); injectable for
        tests and for a vehicle's own time base.

    Attributes
    ----------
    overruns : int
        Overrun steps since :meth:`reset`.
    overrun_steps : list of int
        Their indices (0 = first step after reset).
    step_times_s : list of float
        Measured time of every step [s].
    """

    def __init__(self, controller: Controller, budget_s: float, *,
                 on_overrun: Literal["flag", "previous"] = "flag",
                 clock: Callable[[], float] | None = None) -> None:
        if not (hasattr(controller, "step") and hasattr(controller, "dt")):
            raise TypeError("controller must have the controller protocol (dt, reset, step, "
                            f"info), got {type(controller).__name__}")
        if isinstance(budget_s, bool) or not isinstance(budget_s, (int, float)) \
                or not math.isfinite(budget_s) or budget_s <= 0:
            raise ValueError(f"budget_s must be a positive time in seconds, got {budget_s!r}")
        if on_overrun not in ("flag", "previous"):
            raise ValueError(f"on_overrun must be 'flag' or 'previous', got {on_overrun!r}")
        self.controller = controller
        self.budget_s = float(budget_s)
        self.on_overrun = on_overrun
        self.clock = clock if clock is not None else time.perf_counter
        self._reset_state()

    def _reset_state(self) -> None:
        self.overruns = 0
        self.overrun_steps: list[int] = []
        self.step_times_s: list[float] = []
        self._u_prev: Array | None = None
        self._info = StepInfo()

    @property
    def dt(self) -> float:
        """Sample time of the wrapped controller [s]."""
        return float(self.controller.dt)

    def reset(self) -> None:
        """Reset the wrapped controller and the counters."""
        self.controller.reset()
        self._reset_state()

    @property
    def info(self) -> StepInfo:
        """The wrapped controller's info with ``extra["deadline"]`` = ``{"budget_s",
        "elapsed_s", "overrun", "fallback_applied"}`` (and ``fallback`` and ``command`` set
        when applied); ``step_time_s`` is the guard's whole step [s]."""
        return self._info

    def step(self, t: float, x: Array, reference: Reference) -> Array:
        """The wrapped controller's input (4,), or the previous one after an overrun.

        ``x`` (12,) is passed on untouched (a :class:`~quadmpc.control.faults.MeasurementGuard`
        inside must see it as measured)."""
        k = len(self.step_times_s)
        w0 = time.perf_counter()
        t0 = self.clock()
        u = np.asarray(self.controller.step(t, x, reference), dtype=np.float64)
        elapsed = self.clock() - t0
        self.step_times_s.append(elapsed)
        overrun = elapsed > self.budget_s
        inner = self.controller.info
        applied = False
        if overrun:
            self.overruns += 1
            self.overrun_steps.append(k)
            if self.on_overrun == "previous" and self._u_prev is not None:
                u, applied = self._u_prev.copy(), True
        flag: dict[str, Any] = {"budget_s": self.budget_s, "elapsed_s": elapsed,
                                "overrun": overrun, "fallback_applied": applied}
        self._info = info = with_extra(inner, "deadline", flag,
                                       FALLBACK_PREVIOUS if applied else None)
        self._u_prev = u.copy()
        if applied:
            info.command = self._u_prev.copy()
        info.step_time_s = time.perf_counter() - w0
        return u

    def summary(self) -> dict[str, Any]:
        """Counts for a result record: steps, overruns, budget, worst and median step time."""
        times = np.asarray(self.step_times_s)
        return {"budget_s": self.budget_s, "steps": int(times.size), "overruns": self.overruns,
                "max_step_s": float(times.max()) if times.size else 0.0,
                "median_step_s": float(np.median(times)) if times.size else 0.0}

    def __getattr__(self, name: str) -> Any:
        # only called for attributes not found normally: delegate to the wrapped controller
        inner = self.__dict__.get("controller")
        if inner is None or name.startswith("__"):
            raise AttributeError(name)
        return getattr(inner, name)
