"""The controller protocol shared by every controller (LQR, MPC, PID, user-written).

A controller runs at a fixed sample time ``dt`` [s]. The simulator calls ``reset()`` once
and then ``step(t, x, reference)`` every ``dt``; the returned input is held (zero-order
hold) until the next call. After each step, ``info`` describes what happened; a controller
may also offer ``step_summary()``, the few fields of it that a simulation records
(:class:`~quadmpc.control.summary.StepSummary`), without building the whole record.

Inputs returned by ``step`` are **absolute**: ``u = [ft, τx, τy, τz]`` [N, N·m] with
``ft`` the total thrust (hover is ``m g``), in the paper's NED frame.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from quadmpc.argcheck import truncate
from quadmpc.references.shapes import Reference

__all__ = ["FALLBACK_LQR", "FALLBACK_NONE", "FALLBACK_SHIFTED", "Controller", "StepInfo",
           "check_step_args", "with_extra"]

FALLBACK_NONE = "none"
FALLBACK_SHIFTED = "shifted_plan"
FALLBACK_LQR = "saturated_lqr"


@dataclass
class StepInfo:
    """What happened during one controller step.

    Attributes
    ----------
    status : str
        ``"ok"`` (solved, or a law with no solver), ``"fallback"`` if a fallback produced
        the command, or a solver-specific failure string.
    step_time_s : float
        Wall time of the whole ``step`` call (argument checks, reference sampling, targets,
        solves, assembly) [s].
    fallback : str
        ``"none"``, ``"shifted_plan"`` or ``"saturated_lqr"``.
    slack : float
        Largest state-constraint slack used (soft constraints) [constraint units].
    iterations : int
        Solver iterations (0 for explicit laws).
    saturated : bool
        True if the command was clipped to its bounds (PID, LQR).
    target_unreachable : bool
        True if the target selector could not reach the reference and minimized the
        output error instead (paper eq. 33).
    extra : dict
        Untyped details of controllers without a typed record (the PID's saturation
        counts); empty for the MPC controllers.
    qp_time_s : float
        Wall time spent solving the QP(s): from the unconstrained-optimum check to the
        accepted solution or the fallback decision (0 for explicit laws) [s].
    details : object or None
        Typed per-controller details, e.g.
        :class:`~quadmpc.control.mpc.MPCStepDetails` for the MPC controllers.
    """

    status: str = "ok"
    step_time_s: float = 0.0
    fallback: str = FALLBACK_NONE
    slack: float = 0.0
    iterations: int = 0
    saturated: bool = False
    target_unreachable: bool = False
    extra: dict[str, Any] = field(default_factory=dict)
    qp_time_s: float = 0.0
    details: Any = None

    @property
    def solve_time_s(self) -> float:
        """Read-only alias of :attr:`step_time_s` (the name older code records)."""
        return self.step_time_s


@runtime_checkable
class Controller(Protocol):
    """The controller protocol (structural: no subclassing needed)."""

    dt: float

    def reset(self) -> None:
        """Clear internal state (integrators, warm starts, previous plans)."""
        ...

    def step(self, t: float, x: NDArray[np.float64], reference: Reference) -> NDArray[np.float64]:
        """Return the absolute input ``u`` (4,) for state ``x`` (12,) at time ``t`` [s]."""
        ...

    @property
    def info(self) -> StepInfo:
        """Info record of the last step."""
        ...


def with_extra(info: Any, key: str, value: Any, fallback: str | None = None) -> Any:
    """A copy of the step record ``info`` with ``extra[key] = value`` added (and its
    ``fallback`` replaced when given): what a wrapper around a controller reports.

    The same as ``dataclasses.replace(info, extra={**info.extra, key: value})``, which it is
    for records other than a plain :class:`StepInfo`; a plain one is copied field by field
    directly (a wrapper calls this every step). ``extra`` is a new dict; the other fields are
    shared with ``info``.
    """
    extra = {**info.extra, key: value}
    if type(info) is not StepInfo:
        changes: dict[str, Any] = {"extra": extra}
        if fallback is not None:
            changes["fallback"] = fallback
        return dataclasses.replace(info, **changes)
    new = object.__new__(StepInfo)
    new.__dict__.update(info.__dict__)
    new.extra = extra
    if fallback is not None:
        new.fallback = fallback
    return new


def check_step_args(t: float, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Validate the arguments of ``step``: finite time, a finite state of shape (12,).

    Raises
    ------
    ValueError
        With a message naming what was wrong.
    TypeError
        A complex state (its imaginary part would be dropped silently), a state that is not
        an array of real numbers (strings are not read as numbers), or a time ``t`` that is
        not a real number.
    """
    if type(x) is np.ndarray and x.dtype == np.float64:  # the usual case, checked on floats
        xa = x
        if xa.shape == (12,) and type(t) is float and math.isfinite(t) \
                and all(map(math.isfinite, xa.tolist())):
            return xa
    elif np.iscomplexobj(x):
        raise TypeError("state x must be real, got complex values")
    if isinstance(t, bool) or not isinstance(t, numbers.Real):
        raise TypeError(f"time t must be a real number [s], got {truncate(t)}")
    arr = np.asarray(x)
    if arr.dtype.kind not in "iuf":  # no string read as a number
        raise TypeError(f"state x must be an array of 12 real numbers, got {truncate(x)}")
    xa = np.asarray(arr, dtype=float)
    if xa.shape != (12,):
        raise ValueError(f"state x has shape {xa.shape} but should be (12,)")
    if not math.isfinite(t):
        raise ValueError(f"time t must be finite, got {t!r}")
    if not np.all(np.isfinite(xa)):
        bad = np.flatnonzero(~np.isfinite(xa)).tolist()
        raise ValueError(f"state x has non-finite entries at indices {bad}; refusing to command")
    return xa
