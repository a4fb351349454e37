"""Classical fixed-step RK4: the one integrator of the vehicle.

:func:`rk4` integrates a right-hand side of the vehicle's 12 state components on Python
floats, together with further states whose rate depends on themselves alone (the rotor
speeds of the motor-lag model), which the right-hand side sees at every stage. The plant
(:class:`~quadmpc.vehicles.plant.Plant`: nominal, linear, with motor lag, drag and the
world's forces) and the measurement guard's prediction all step through it; their
right-hand sides are built on :func:`~quadmpc.vehicles.dynamics.equations_of_motion`. A
right-hand side may return numpy scalars or an array (the plant's array path): the
arithmetic is the same.

Each step evaluates ``f`` at ``(t, x)``, ``(t + h/2, x + h/2 k1)``, ``(t + h/2, x + h/2 k2)``
and ``(t + h, x + h k3)`` and moves to ``x + h/6 (k1 + 2 k2 + 2 k3 + k4)``; the times are
formed as ``t + h/2``, ``t + h`` and ``t += h`` (the floats of
:func:`quadmpc.world.stage_times`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from quadmpc.vehicles.dynamics import Rhs

ExtraRate = Callable[[float, list[float]], Sequence[float]]
"""``rate(t, y) -> ẏ``: the rate of further states integrated with the vehicle's."""

__all__ = ["ExtraRate", "rk4"]

_REMOVED = {
    "ScalarRK4": "quadmpc.vehicles.rk4.rk4 with a right-hand side from "
                 "quadmpc.vehicles.dynamics.vehicle_rhs",
    "rk4_array": "quadmpc.vehicles.rk4.rk4 (a right-hand side may return an array)",
    "rk4_array_motor": "quadmpc.vehicles.rk4.rk4 on the joint state (x, ω), see "
                       "quadmpc.vehicles.plant.Plant.advance",
    "rigid_body_rates": "quadmpc.vehicles.dynamics.equations_of_motion",
    "drag_acceleration": "quadmpc.vehicles.dynamics.body_drag_force",
}


def __getattr__(name: str) -> Any:
    new = _REMOVED.get(name)
    if new is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    raise AttributeError(f"{__name__}.{name} was removed; use {new}")


def rk4(f: Rhs, t: float, x: Sequence[float], h: float, steps: int,
        rate: ExtraRate | None = None, y: Sequence[float] | None = None,
        ) -> tuple[list[Any], list[float] | None]:
    """``steps`` RK4 steps of ``h`` seconds of ``ẋ = f(t, x, y)`` from ``x`` at time ``t``.

    Parameters
    ----------
    f : callable
        ``f(t, x0, ..., x11, y) -> 12 derivatives`` (see
        :data:`~quadmpc.vehicles.dynamics.Rhs`): the vehicle's state components one by one,
        then the stage value of ``y`` (``None`` without one).
    t : float
        Start time [s].
    x : 12 floats
        Initial state (NED, SI).
    h : float
        Step [s].
    steps : int
        Number of steps.
    rate : callable, optional
        ``rate(t, y) -> ẏ`` of further states ``y`` whose rate depends on ``t`` and ``y``
        alone (the rotor speeds of the motor-lag model); integrated by the same stages.
    y : sequence of floats, optional
        Their initial value (with ``rate``).

    Returns
    -------
    x : list of 12
        The state after ``steps`` steps.
    y : list or None
        The further states after them (``None`` without ``rate``).

    Raises
    ------
    ValueError
        ``rate`` without ``y`` or ``y`` without ``rate``.
    ValueError, OverflowError, ZeroDivisionError
        From ``f`` on floats when the state blew up (``math.cos(inf)`` and the like).
    """
    if (rate is None) != (y is None):
        raise ValueError("rk4 needs both rate and y for further states, or neither")
    h2, h6 = h / 2, h / 6
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = x
    ya = yb = yc = ye = None
    ys = None if y is None else list(y)
    for _ in range(steps):
        if rate is not None and ys is not None:  # the further states' stages first
            ya = ys
            ka = rate(t, ya)
            yb = [v + h2 * k for v, k in zip(ys, ka, strict=True)]
            kb = rate(t + h2, yb)
            yc = [v + h2 * k for v, k in zip(ys, kb, strict=True)]
            kc = rate(t + h2, yc)
            ye = [v + h * k for v, k in zip(ys, kc, strict=True)]
            ke = rate(t + h, ye)
            ys = [v + h6 * (k1 + 2 * k2 + 2 * k3 + k4)
                  for v, k1, k2, k3, k4 in zip(ys, ka, kb, kc, ke, strict=True)]
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11 = f(
            t, x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, ya)
        b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11 = f(
            t + h2, x0 + h2 * a0, x1 + h2 * a1, x2 + h2 * a2, x3 + h2 * a3, x4 + h2 * a4,
            x5 + h2 * a5, x6 + h2 * a6, x7 + h2 * a7, x8 + h2 * a8, x9 + h2 * a9,
            x10 + h2 * a10, x11 + h2 * a11, yb)
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11 = f(
            t + h2, x0 + h2 * b0, x1 + h2 * b1, x2 + h2 * b2, x3 + h2 * b3, x4 + h2 * b4,
            x5 + h2 * b5, x6 + h2 * b6, x7 + h2 * b7, x8 + h2 * b8, x9 + h2 * b9,
            x10 + h2 * b10, x11 + h2 * b11, yc)
        e0, e1, e2, e3, e4, e5, e6, e7, e8, e9, e10, e11 = f(
            t + h, x0 + h * c0, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4,
            x5 + h * c5, x6 + h * c6, x7 + h * c7, x8 + h * c8, x9 + h * c9, x10 + h * c10,
            x11 + h * c11, ye)
        x0 = x0 + h6 * (a0 + 2 * b0 + 2 * c0 + e0)
        x1 = x1 + h6 * (a1 + 2 * b1 + 2 * c1 + e1)
        x2 = x2 + h6 * (a2 + 2 * b2 + 2 * c2 + e2)
        x3 = x3 + h6 * (a3 + 2 * b3 + 2 * c3 + e3)
        x4 = x4 + h6 * (a4 + 2 * b4 + 2 * c4 + e4)
        x5 = x5 + h6 * (a5 + 2 * b5 + 2 * c5 + e5)
        x6 = x6 + h6 * (a6 + 2 * b6 + 2 * c6 + e6)
        x7 = x7 + h6 * (a7 + 2 * b7 + 2 * c7 + e7)
        x8 = x8 + h6 * (a8 + 2 * b8 + 2 * c8 + e8)
        x9 = x9 + h6 * (a9 + 2 * b9 + 2 * c9 + e9)
        x10 = x10 + h6 * (a10 + 2 * b10 + 2 * c10 + e10)
        x11 = x11 + h6 * (a11 + 2 * b11 + 2 * c11 + e11)
        t += h
    return [x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11], ys
