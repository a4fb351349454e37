"""Example plug-ins for the tests: a controller factory, a failing one, a reference."""

from __future__ import annotations

from typing import Any

import numpy as np

from quadmpc.control.lqr import LQRController
from quadmpc.references import Circle
from quadmpc.vehicles.params import QuadrotorParams


def make_lqr(params: QuadrotorParams, dt: float, q_scale: float = 1.0) -> LQRController:
    """An LQR built through the plug-in interface (same as the built-in with these weights)."""
    return LQRController(params, dt, Q=q_scale, R=1.0)


def broken(params: QuadrotorParams, dt: float, **options: Any) -> Any:
    """A factory that fails at build time."""
    raise ValueError("this controller cannot be built")


def not_a_controller(params: QuadrotorParams, dt: float) -> Any:
    """Returns something that is not a controller."""
    return np.zeros(3)


def small_circle(radius: float = 0.5) -> Circle:
    """A reference plug-in: a circle of the given radius [m]."""
    return Circle(radius, 0.5)
