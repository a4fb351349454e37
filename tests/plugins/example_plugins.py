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


def exits_at_build(params: QuadrotorParams, dt: float) -> Any:
    """A factory that exits the program (``SystemExit(0)``) instead of building."""
    raise SystemExit(0)


def interrupts_at_build(params: QuadrotorParams, dt: float) -> Any:
    """A factory that raises ``KeyboardInterrupt`` itself (no Ctrl-C)."""
    raise KeyboardInterrupt


class _FailingStep(LQRController):
    """An LQR whose ``step`` raises ``error`` (an exception instance or class)."""

    error: Any = RuntimeError("this step cannot go on")

    def step(self, t: float, x: Any, reference: Any) -> Any:
        raise self.error


class _ExitingStep(_FailingStep):
    error = SystemExit(0)


class _InterruptingStep(_FailingStep):
    error = KeyboardInterrupt()


class _SignalledStep(LQRController):
    """An LQR during whose first step the process receives a real SIGINT (a Ctrl-C)."""

    def step(self, t: float, x: Any, reference: Any) -> Any:
        import os
        import signal
        import time

        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5.0)  # the handler raises at the next bytecode
        return super().step(t, x, reference)


def step_raises(params: QuadrotorParams, dt: float) -> LQRController:
    """Builds; its step raises ``RuntimeError``."""
    return _FailingStep(params, dt)


def step_exits(params: QuadrotorParams, dt: float) -> LQRController:
    """Builds; its step raises ``SystemExit(0)``."""
    return _ExitingStep(params, dt)


def step_interrupts(params: QuadrotorParams, dt: float) -> LQRController:
    """Builds; its step raises ``KeyboardInterrupt`` itself (no Ctrl-C)."""
    return _InterruptingStep(params, dt)


def step_signalled(params: QuadrotorParams, dt: float) -> LQRController:
    """Builds; a real SIGINT arrives during its first step."""
    return _SignalledStep(params, dt)
