"""What a :class:`~quadmpc.control.faults.MeasurementGuard` did with each measurement: the
flags it records, the reasons and actions they name, and the error it raises when the
sensor is lost for too long (``on_exhausted="raise"``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from quadmpc.errors import SensorLostError

__all__ = ["ACTIONS", "FALLBACK_HOVER", "REASONS", "MeasurementFlag", "MeasurementLostError"]

FALLBACK_HOVER = "hover"
"""``StepInfo.fallback`` when the guard commands hover after the sensor was lost."""

REASONS = ("complex", "non_finite", "out_of_range", "jump")
"""Why a measurement was judged implausible (see the module's plausibility rule)."""

ACTIONS = ("measured", "predicted", "resync", "hover")
"""What the guard did: passed the measurement on, replaced it by the prediction, accepted a
measurement after the hold bound (or after hover), or commanded hover."""


class MeasurementLostError(SensorLostError):
    """No usable measurement for longer than ``max_hold_steps`` (``on_exhausted="raise"``)."""


@dataclass(frozen=True)
class MeasurementFlag:
    """What the guard did with one measurement.

    Attributes
    ----------
    accepted : bool
        The controller saw the measurement itself.
    action : str
        One of :data:`ACTIONS`.
    reason : str or None
        One of :data:`REASONS` when the measurement was implausible, else ``None``.
    held_steps : int
        Consecutive steps replaced so far, this one included (0 when accepted).
    component : int or None
        Index of the state component that failed the range or jump test.
    """

    accepted: bool = True
    action: str = "measured"
    reason: str | None = None
    held_steps: int = 0
    component: int | None = None

    def as_dict(self) -> dict[str, Any]:
        """The flag as a JSON-serializable dict."""
        return {"accepted": self.accepted, "action": self.action, "reason": self.reason,
                "held_steps": self.held_steps, "component": self.component}
