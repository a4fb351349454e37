"""Defaults and bounds of the run settings, each written once.

The controllers' constructors (:class:`~quadmpc.control.mpc.DecoupledMPC`,
:class:`~quadmpc.control.mpc.CoupledMPC`, :class:`~quadmpc.control.mpc.LinearMPC`,
:class:`~quadmpc.control.lqr.LQRController`, :class:`~quadmpc.control.pid.CascadedPID`),
:func:`~quadmpc.sim.simulate`, the scenario and campaign settings of :mod:`quadmpc.config`
and the command line all take their defaults from here and check their arguments with the
functions below, so the Python API refuses exactly what a scenario file or a flag refuses,
with the same message.

Each check returns the value as a plain ``int`` or ``float`` and raises

* :class:`TypeError` for a value of the wrong kind (a string, a boolean, ``None``, a complex
  number): no string is ever read as a number;
* :class:`ValueError` for a value out of range, NaN or infinite;

the message names the argument and the accepted range, e.g. ``horizon must be an integer in
[1, 200], got 10000``. The configuration layer re-raises these as
:class:`~quadmpc.config.reader.FieldError` with the dotted field name in place of the
argument's name.
"""

from __future__ import annotations

import math

from quadmpc.argcheck import bounded_float, bounded_int
from quadmpc.vehicles.params import QuadrotorParams

__all__ = [
    "DT",
    "DURATION",
    "HORIZON",
    "MAX_DT",
    "MAX_DURATION",
    "MAX_HORIZON",
    "MAX_RUNS",
    "MAX_STEPS",
    "MAX_SUBSTEPS",
    "MIN_DT",
    "POSITION_BOUND",
    "SUBSTEPS",
    "TILT_LIMIT",
    "check_dt",
    "check_duration",
    "check_horizon",
    "check_params",
    "check_runs",
    "check_steps",
    "check_substeps",
]

# ------------------------------------------------------------------ defaults
HORIZON = 20
"""Default MPC prediction horizon N [samples] (1 s at Ts = 0.05 s, the paper's design)."""

DT = 0.05
"""Default controller sample time Ts [s] (the paper's)."""

DURATION = 20.0
"""Default length of a scenario run [s]."""

SUBSTEPS = 5
"""Default number of RK4 integration steps per controller sample."""

TILT_LIMIT = math.radians(85.0)
"""A run stops when ``|φ|`` or ``|θ|`` exceeds this [rad] (85°)."""

POSITION_BOUND = 1e3
"""A run stops when a position coordinate leaves ``±POSITION_BOUND`` [m]."""

# ------------------------------------------------------------------ bounds
MAX_HORIZON = 200
"""Longest MPC horizon accepted [samples] (10 s at Ts = 0.05 s; the paper's studies use at
most 20; a condensed QP grows as N² in memory and N³ in set-up time)."""

MIN_DT, MAX_DT = 1e-4, 1.0
"""Range of the controller sample time accepted [s] (10 kHz to 1 Hz)."""

MAX_DURATION = 3600.0
"""Longest run accepted [s] (one hour of flight)."""

MAX_SUBSTEPS = 1000
"""Most RK4 steps per controller sample."""

MAX_STEPS = 10_000_000
"""Most integration steps of one run (``duration / dt × substeps``)."""

MAX_RUNS = 1_000_000
"""Most draws in one Monte-Carlo campaign (a million 12 s runs of five controllers is weeks
of CPU)."""


# ------------------------------------------------------------------ checks
def check_horizon(value: object, name: str = "horizon") -> int:
    """``value`` as an MPC horizon [samples], an integer in ``[1, MAX_HORIZON]``.

    Parameters
    ----------
    value : object
        An integer (``20.0`` is accepted; ``"20"``, ``True`` and ``20.5`` are not).
    name : str
        The argument's name in messages.

    Raises
    ------
    TypeError
        ``value`` is not a real number.
    ValueError
        It is not integral or lies outside ``[1, MAX_HORIZON]``.
    """
    return bounded_int(name, value, 1, MAX_HORIZON)


def check_params(value: object, name: str = "params") -> QuadrotorParams:
    """``value`` as vehicle parameters: a :class:`~quadmpc.vehicles.params.QuadrotorParams`,
    or ``None`` for the paper's vehicle (``QuadrotorParams()``).

    Raises
    ------
    TypeError
        ``value`` is anything else (a dict of parameters included: build it with
        ``QuadrotorParams(**d)`` or ``QuadrotorParams.from_dict(d)``).
    """
    if value is None:
        return QuadrotorParams()
    if not isinstance(value, QuadrotorParams):
        raise TypeError(f"{name} must be a QuadrotorParams or None, got "
                        f"{type(value).__name__}")
    return value


def check_dt(value: object, name: str = "dt") -> float:
    """``value`` as a sample time [s], a finite number in ``[MIN_DT, MAX_DT]``.

    Raises
    ------
    TypeError
        ``value`` is not a real number (a string such as ``"0.05"`` included).
    ValueError
        It is NaN, infinite or out of range.
    """
    return bounded_float(name, value, MIN_DT, MAX_DT)


def check_duration(value: object, name: str = "duration") -> float:
    """``value`` as a run length [s], a finite number in ``(0, MAX_DURATION]``.

    Raises
    ------
    TypeError
        ``value`` is not a real number.
    ValueError
        It is NaN, infinite, not positive or longer than :data:`MAX_DURATION`.
    """
    return bounded_float(name, value, 0.0, MAX_DURATION, lo_open=True)


def check_substeps(value: object, name: str = "substeps") -> int:
    """``value`` as a number of RK4 steps per sample, an integer in ``[1, MAX_SUBSTEPS]``.

    Raises
    ------
    TypeError
        ``value`` is not a real number.
    ValueError
        It is not integral or out of range.
    """
    return bounded_int(name, value, 1, MAX_SUBSTEPS)


def check_runs(value: object, name: str = "runs") -> int:
    """``value`` as a number of Monte-Carlo draws, an integer in ``[1, MAX_RUNS]``.

    Raises
    ------
    TypeError
        ``value`` is not a real number.
    ValueError
        It is not integral or out of range.
    """
    return bounded_int(name, value, 1, MAX_RUNS)


def check_steps(duration: float, dt: float, substeps: int, name: str = "duration",
                dt_name: str = "dt") -> int:
    """The number of controller samples of a run, checked against the run's size limits.

    Parameters
    ----------
    duration, dt : float
        Run length and sample time [s], already checked (:func:`check_duration`,
        :func:`check_dt`).
    substeps : int
        RK4 steps per sample, already checked (:func:`check_substeps`).
    name, dt_name : str
        The duration's and the sample time's names in messages.

    Returns
    -------
    int
        ``round(duration / dt)``, at least 1.

    Raises
    ------
    ValueError
        ``dt`` exceeds ``duration``, or ``duration / dt × substeps`` exceeds
        :data:`MAX_STEPS`.
    """
    if dt > duration:
        raise ValueError(f"{dt_name} ({dt:g} s) must not exceed {name} ({duration:g} s)")
    steps = duration / dt * substeps
    if steps > MAX_STEPS:
        raise ValueError(f"{name} / {dt_name} * substeps = {steps:.3g} integration steps; at "
                         f"most {MAX_STEPS:.0e} are allowed (lengthen {dt_name}, shorten {name} "
                         "or lower substeps)")
    return max(1, round(duration / dt))
