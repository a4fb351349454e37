"""Exception types of quadmpc."""

from __future__ import annotations

__all__ = ["ConfigError", "PluginError", "QuadmpcError", "SensorLostError"]


class QuadmpcError(Exception):
    """Base class of quadmpc's own errors."""


class ConfigError(QuadmpcError, ValueError):
    """An invalid configuration value; the message names the field and the expected form."""


class SensorLostError(QuadmpcError, RuntimeError):
    """No usable measurement of the state: a closed-loop run cannot go on (raised by a
    controller's step; :class:`~quadmpc.sim.Stop` says whether the run ends with the exit
    reason ``"sensor_lost"`` or the error reaches the caller)."""


class PluginError(QuadmpcError, RuntimeError):
    """A user plug-in (``"module:attribute"``) failed: it raised while being built or run,
    ``SystemExit`` and a ``KeyboardInterrupt`` it raised itself included. The message names
    the plug-in and what it was doing; the plug-in's own exception is the ``__cause__``.

    Parameters
    ----------
    message : str
    target : str
        The plug-in's ``"module:attribute"``.
    """

    def __init__(self, message: str, target: str = "") -> None:
        super().__init__(message)
        self.target = target
