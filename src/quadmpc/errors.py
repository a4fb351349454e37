"""Exception types of quadmpc."""

from __future__ import annotations

__all__ = ["ConfigError", "QuadmpcError", "SensorLostError"]


class QuadmpcError(Exception):
    """Base class of quadmpc's own errors."""


class ConfigError(QuadmpcError, ValueError):
    """An invalid configuration value; the message names the field and the expected form."""


class SensorLostError(QuadmpcError, RuntimeError):
    """No usable measurement of the state: a closed-loop run cannot go on (raised by a
    controller's step; :class:`~quadmpc.sim.Stop` says whether the run ends with the exit
    reason ``"sensor_lost"`` or the error reaches the caller)."""
