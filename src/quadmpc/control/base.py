"""The controller protocol shared by every controller (LQR, MPC, PID, user-written), and its
step record :class:`StepInfo`.

A controller runs at a fixed sample time ``dt`` [s]. The simulator calls ``reset()`` once
and then ``step(t, x, reference)`` every ``dt``; the returned input is held (zero-order
hold) until the next call. After each step, ``info`` is the step's :class:`StepInfo`.

Inputs returned by ``step`` are **absolute**: ``u = [ft, τx, τy, τz]`` [N, N·m] with
``ft`` the total thrust (hover is ``m g``), in the paper's NED frame.
"""

from __future__ import annotations

import copy
import math
import numbers
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from quadmpc.argcheck import truncate
from quadmpc.control.removed_names import (
    REMOVED_FIELDS,
    StepExtra,
)
from quadmpc.references.sample import Reference

__all__ = ["FALLBACK_LQR", "FALLBACK_NONE", "FALLBACK_SHIFTED", "MAX_REFERENCE", "Controller",
           "StepInfo", "check_reference_range", "check_step_args", "with_extra"]

MAX_REFERENCE = 1e6
"""Largest reference position [m], velocity [m/s] or acceleration [m/s²] a controller
accepts (:func:`check_reference_range`): larger finite values (1e308) would overflow its
arithmetic into NaN."""

FALLBACK_NONE = "none"
FALLBACK_SHIFTED = "shifted_plan"
FALLBACK_LQR = "saturated_lqr"

NAN = math.nan

# the fields built only when first read (MPC controllers), in their order
_LAZY = ("u_plan", "x_plan", "cost", "qps", "disturbance", "disturbance_scale")


@dataclass(init=False, eq=False, repr=False)
class StepInfo:
    """What one controller step returned, for every controller (LQR, PID, the MPC
    controllers, the offset-free MPC, the measurement and deadline guards) and for each QP
    of an MPC step (:attr:`qps`, :meth:`~quadmpc.control.mpc.LinearMPC.solve`).

    Attributes
    ----------
    status : str
        A controller step: ``"ok"`` (solved, or a law with no solver), ``"fallback"`` if a
        fallback produced the command, or a solver-specific failure string. One QP
        (an entry of :attr:`qps`, or ``LinearMPC.solve``): the solver's status
        (``"solved"``, ``"unconstrained"`` when the unconstrained optimum was feasible and
        no solver was called, ``"iteration_limit"``, ``"not_finite"``, …).
    step_time_s : float
        Wall time of the whole ``step`` call (argument checks, reference sampling, observer,
        targets, solves, assembly) [s]; for one QP, that of its solve.
    fallback : str
        ``"none"``, ``"shifted_plan"`` or ``"saturated_lqr"`` (the guards add their own).
    slack : float
        Largest state-constraint slack used (soft constraints) [constraint units].
    iterations : int
        Solver iterations (0 for explicit laws and unconstrained optima).
    saturated : bool
        True if the command was clipped to its bounds (PID, LQR).
    target_unreachable : bool
        True if the target selector could not reach the reference and minimized the
        output error instead (paper eq. 33), or the reference was clipped to the boxes.
    extra : dict
        Untyped details of the controllers without a field for them (the PID's saturation
        counts, the guards' ``"measurement"`` and ``"deadline"`` flags).
    qp_time_s : float
        Wall time the step spent in its QP(s): from the check of the unconstrained optimum
        through the solver calls and the checks of their answers (and the fallback's plan
        when no answer is usable) [s]; always ``≤ step_time_s``. NaN when no QP solver was
        called: explicit laws (LQR, PID, the hover fallback) and MPC steps whose
        unconstrained optimum was feasible for every QP.
    command : ndarray or None
        The input the step returned: absolute ``[ft, τx, τy, τz]`` (4,) [N, N·m] for a
        controller; the first move (m,) (deviation input) for one QP. None before a step.
    u_plan : ndarray, shape (N, m), or None
        One QP's input plan (deviation inputs; None for a controller's own record and for
        laws without a plan).
    x_plan : ndarray, shape (N + 1, n), or None
        One QP's predicted states under ``u_plan`` and the model (``x_plan[0] = x0``).
    cost : float
        One QP's MPC objective (incl. the slack penalty) of the plan; NaN without a plan.
    qps : dict of str to StepInfo, or None
        MPC controllers: each QP's record (``"x"``, ``"y"``, ``"z"``, ``"yaw"`` decoupled,
        ``"full"`` coupled) with its solver status, fallback, slack, iterations,
        ``target_unreachable``, QP time and plan; None for other controllers.
    stacked : bool
        The decoupled MPC solved its four hard QPs as one stacked QP.
    unconstrained : bool
        The unconstrained optimum was feasible for every QP: no QP solver call was made.
    clipped : bool
        This step's reference was clipped to the boxes (preview targets, paper-mode yaw) or
        the paper-mode selector could not reach it (MPC).
    clipped_steps : int
        Clipped steps of the run so far, this one included (since the last ``reset``).
    disturbance : dict of str to list of float, or None
        The offset-free MPC's estimate ``d̂`` handed to the MPC, per subsystem.
    disturbance_scale : dict of str to float, or None
        The fraction of ``d̂`` handed to the MPC per subsystem (offset-free MPC).

    Notes
    -----
    The MPC controllers build :attr:`qps`, the plans and their costs only when first read:
    the keyword ``lazy`` (or :meth:`defer`) takes a callable ``lazy(record)`` that sets them
    (``u_plan``, ``x_plan``, ``cost``, ``qps``, ``disturbance``, ``disturbance_scale``) the
    first time one of them is read. The first nine fields may be given by position, the rest
    by keyword.
    Names of older versions fail loudly and name their replacement: ``solve_time_s`` (use
    ``step_time_s`` or ``qp_time_s``), ``details`` (its fields are on the record), and the
    MPC result's ``u0``, ``u``, ``x``, ``solved`` (``command``, ``u_plan``, ``x_plan``,
    ``fallback == "none"``).
    """

    __slots__ = (
        "_cost",
        "_disturbance",
        "_disturbance_scale",
        "_fill",
        "_qps",
        "_u_plan",
        "_x_plan",
        "clipped",
        "clipped_steps",
        "command",
        "extra",
        "fallback",
        "iterations",
        "qp_time_s",
        "saturated",
        "slack",
        "stacked",
        "status",
        "step_time_s",
        "target_unreachable",
        "unconstrained",
    )

    # the fields, in order (``dataclasses.fields``, ``replace`` and ``asdict`` see these; the
    # lazily built ones are properties below)
    status: str
    step_time_s: float
    fallback: str
    slack: float
    iterations: int
    saturated: bool
    target_unreachable: bool
    extra: dict[str, Any]
    qp_time_s: float
    command: NDArray[np.float64] | None
    if not TYPE_CHECKING:  # (type checkers see the properties)
        u_plan: NDArray[np.float64] | None
        x_plan: NDArray[np.float64] | None
        cost: float
        qps: dict[str, StepInfo] | None
    stacked: bool
    unconstrained: bool
    clipped: bool
    clipped_steps: int
    if not TYPE_CHECKING:
        disturbance: dict[str, list[float]] | None
        disturbance_scale: dict[str, float] | None

    def __init__(self, status: str = "ok", step_time_s: float = 0.0,
                 fallback: str = FALLBACK_NONE, slack: float = 0.0, iterations: int = 0,
                 saturated: bool = False, target_unreachable: bool = False,
                 extra: dict[str, Any] | None = None, qp_time_s: float = NAN,
                 *removed_positional: Any,
                 command: NDArray[np.float64] | None = None,
                 u_plan: NDArray[np.float64] | None = None,
                 x_plan: NDArray[np.float64] | None = None, cost: float = NAN,
                 qps: dict[str, StepInfo] | None = None, stacked: bool = False,
                 unconstrained: bool = False, clipped: bool = False, clipped_steps: int = 0,
                 disturbance: dict[str, list[float]] | None = None,
                 disturbance_scale: dict[str, float] | None = None,
                 lazy: Callable[[StepInfo], None] | None = None, **removed: Any) -> None:
        if removed_positional:  # the tenth was ``details``
            raise TypeError("StepInfo takes at most 9 positional arguments; the tenth "
                            "(details) was removed: " + REMOVED_FIELDS["details"])
        if removed:
            name = next(iter(removed))
            raise TypeError(f"StepInfo({name}=...): " + REMOVED_FIELDS.get(
                name, f"unexpected keyword argument {name!r}"))
        self.status = status
        self.step_time_s = step_time_s
        self.fallback = fallback
        self.slack = slack
        self.iterations = iterations
        self.saturated = saturated
        self.target_unreachable = target_unreachable
        self.extra = StepExtra() if extra is None else extra
        self.qp_time_s = qp_time_s
        self.stacked = stacked
        self.unconstrained = unconstrained
        self.clipped = clipped
        self.clipped_steps = clipped_steps
        self._disturbance = disturbance
        self._disturbance_scale = disturbance_scale
        self.command = command
        self._u_plan = u_plan
        self._x_plan = x_plan
        self._cost = cost
        self._qps = qps
        self._fill = lazy

    def _filled(self) -> StepInfo:
        """The record with its lazily built fields (``lazy(record)`` sets them) in place."""
        fill = self._fill
        if fill is not None:
            self._fill = None
            fill(self)
        return self

    @property
    def u_plan(self) -> NDArray[np.float64] | None:
        """See the class notes."""
        return self._filled()._u_plan

    @u_plan.setter
    def u_plan(self, value: NDArray[np.float64] | None) -> None:
        self._u_plan = value

    @property
    def x_plan(self) -> NDArray[np.float64] | None:
        """See the class notes."""
        return self._filled()._x_plan

    @x_plan.setter
    def x_plan(self, value: NDArray[np.float64] | None) -> None:
        self._x_plan = value

    @property
    def cost(self) -> float:
        """See the class notes."""
        return self._filled()._cost

    @cost.setter
    def cost(self, value: float) -> None:
        self._cost = value

    @property
    def qps(self) -> dict[str, StepInfo] | None:
        """See the class notes."""
        return self._filled()._qps

    @qps.setter
    def qps(self, value: dict[str, StepInfo] | None) -> None:
        self._qps = value

    def __copy__(self) -> StepInfo:
        """A shallow copy (the lazily built fields are built for each copy on its own), of
        the record's own type."""
        if type(self) is not StepInfo:  # a subclass: its slots and its instance dict
            cls = type(self)
            new = cls.__new__(cls)
            for name in StepInfo.__slots__:
                setattr(new, name, getattr(self, name))
            new.__dict__.update(getattr(self, "__dict__", {}))
            return new
        return StepInfo(self.status, self.step_time_s, self.fallback, self.slack,
                        self.iterations, self.saturated, self.target_unreachable, self.extra,
                        self.qp_time_s, command=self.command, u_plan=self._u_plan,
                        x_plan=self._x_plan, cost=self._cost, qps=self._qps,
                        stacked=self.stacked, unconstrained=self.unconstrained,
                        clipped=self.clipped, clipped_steps=self.clipped_steps,
                        disturbance=self._disturbance,
                        disturbance_scale=self._disturbance_scale, lazy=self._fill)

    def defer(self, fill: Callable[[StepInfo], None]) -> None:
        """Have ``fill(record)`` set some of the lazily built fields (``u_plan``, ``x_plan``,
        ``cost``, ``qps``, ``disturbance``, ``disturbance_scale``) when one of them is first
        read, after what was deferred before."""
        before = self._fill
        if before is None:
            self._fill = fill
            return

        def both(rec: StepInfo) -> None:
            before(rec)
            fill(rec)

        self._fill = both

    @property
    def disturbance(self) -> dict[str, list[float]] | None:
        """See the class notes."""
        return self._filled()._disturbance

    @disturbance.setter
    def disturbance(self, value: dict[str, list[float]] | None) -> None:
        self._disturbance = value

    @property
    def disturbance_scale(self) -> dict[str, float] | None:
        """See the class notes."""
        return self._filled()._disturbance_scale

    @disturbance_scale.setter
    def disturbance_scale(self, value: dict[str, float] | None) -> None:
        self._disturbance_scale = value

    def replace(self, **changes: Any) -> StepInfo:
        """A copy with ``changes`` (field names as keywords) applied; the fields not changed
        are shared with this record (``extra`` included: give a new dict to change it)."""
        new = self.__copy__()
        for name, value in changes.items():
            if name not in _FIELDS:
                raise TypeError(f"StepInfo.replace({name}=...): " + REMOVED_FIELDS.get(
                    name, f"no field {name!r}"))
            setattr(new, name, value)
        return new

    def __getattr__(self, name: str) -> Any:
        # only reached for names that are not fields: the removed ones say what replaced them
        msg = REMOVED_FIELDS.get(name)
        if msg is not None:
            raise AttributeError(msg)
        raise AttributeError(f"'StepInfo' object has no attribute {name!r}")

    def __eq__(self, other: object) -> bool:
        """Records are equal when every field is (arrays entry by entry, NaN equal to NaN;
        the lazily built fields are built to compare them)."""
        if not isinstance(other, StepInfo):
            return NotImplemented
        return all(_same(getattr(self, n), getattr(other, n)) for n in _FIELDS)

    __hash__ = None  # type: ignore[assignment]  # mutable

    def __repr__(self) -> str:
        body = ", ".join(f"{n}={getattr(self, n)!r}" for n in _FIELDS
                         if n not in _LAZY or getattr(self, n) is not None)
        return f"StepInfo({body})"


def _same(a: Any, b: Any) -> bool:
    """Field equality for :meth:`StepInfo.__eq__`."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray)
                and bool(np.array_equal(a, b, equal_nan=True)))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


_FIELDS = ("status", "step_time_s", "fallback", "slack", "iterations", "saturated",
           "target_unreachable", "extra", "qp_time_s", "command", "u_plan", "x_plan", "cost",
           "qps", "stacked", "unconstrained", "clipped", "clipped_steps", "disturbance",
           "disturbance_scale")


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


def with_extra(info: StepInfo, key: str, value: Any, fallback: str | None = None) -> StepInfo:
    """A copy of the step record ``info`` with ``extra[key] = value`` added (and its
    ``fallback`` replaced when given): what a wrapper around a controller reports.

    ``extra`` is a new dict; the other fields are shared with ``info``.
    """
    new = info.__copy__() if isinstance(info, StepInfo) else copy.copy(info)
    new.extra = StepExtra(info.extra)
    new.extra[key] = value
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


def check_reference_range(t: float, values: Iterable[float]) -> None:
    """The one check of a reference's values at time ``t`` [s] that every built-in controller
    makes: each finite and of magnitude at most :data:`MAX_REFERENCE`.

    Parameters
    ----------
    t : float
        The time they were sampled at [s] (for the message).
    values : iterable of float
        Positions [m], velocities [m/s], accelerations [m/s²] and yaw [rad] of the reference,
        or the state it makes.

    Raises
    ------
    ValueError
        ``"reference at t=… is not finite"`` or ``"reference at t=… has an entry of magnitude
        …; at most 1e+06 (m, m/s, m/s²) is accepted"``.
    """
    vals = [float(v) for v in values]
    if not all(map(math.isfinite, vals)):
        raise ValueError(f"reference at t={t} is not finite")
    big = max(map(abs, vals), default=0.0)
    if big > MAX_REFERENCE:
        raise ValueError(f"reference at t={t} has an entry of magnitude {big:.3g}; "
                         f"at most {MAX_REFERENCE:g} (m, m/s, m/s²) is accepted")
