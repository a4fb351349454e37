"""Offset-free MPC (a disturbance estimator in front of the linear MPC); the implementation
lives in :mod:`quadmpc.control.mpc.offset_free`."""

from __future__ import annotations

from quadmpc.control.mpc.offset_free import DisturbanceObserver, OffsetFreeMPC

__all__ = ["DisturbanceObserver", "OffsetFreeMPC"]
