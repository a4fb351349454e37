"""Typed settings of the run-time guards around a controller (keys of ``[controller]``).

* ``measurement_guard`` (default ``true``): wrap the controller in
  :class:`~quadmpc.control.faults.MeasurementGuard`, so a non-finite, complex or implausible
  measured state is replaced by the model's prediction for up to ``max_hold_steps`` steps
  instead of aborting the run; ``on_sensor_lost`` is what happens after that bound
  (``"raise"``: the run stops with a clear error; ``"stop"``: the run ends there with exit
  reason ``sensor_lost``, its samples kept, as a crash would; ``"hover"``: command hover
  thrust until a usable measurement returns).
* ``deadline_s`` (default: none): a per-step time budget [s] measured by
  :class:`~quadmpc.control.deadline.DeadlineGuard`; overruns are counted in the run's
  metrics, and with ``on_overrun = "previous"`` a late command is replaced by the previous
  one.

A plausible measurement reaches the controller unchanged, so with every measurement
plausible a guarded run flies exactly as an unguarded one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from quadmpc.config.reader import Section

__all__ = ["GUARD_KEYS", "GuardSettings"]

GUARD_KEYS = ("measurement_guard", "max_hold_steps", "on_sensor_lost", "deadline_s",
              "on_overrun")
"""The keys of ``[controller]`` read by :class:`GuardSettings`."""


@dataclass(frozen=True)
class GuardSettings:
    """Which guards wrap the controller (see the module docstring).

    Attributes
    ----------
    measurement_guard : bool
        Screen measurements (default True).
    max_hold_steps : int
        Most consecutive measurements replaced by predictions, in [0, 10000] (default 20).
    on_sensor_lost : {"raise", "stop", "hover"}
        After ``max_hold_steps`` unusable measurements.
    deadline_s : float or None
        Per-step time budget [s], in (0, 10]; ``None``: no deadline.
    on_overrun : {"flag", "previous"}
        What an overrun does besides being counted.
    """

    measurement_guard: bool = True
    max_hold_steps: int = 20
    on_sensor_lost: str = "raise"
    deadline_s: float | None = None
    on_overrun: str = "flag"

    def __post_init__(self) -> None:
        self._read(Section(self.to_dict(), "controller"))

    @staticmethod
    def _read(sec: Section) -> dict[str, Any]:
        return {"measurement_guard": sec.boolean("measurement_guard", True),
                "max_hold_steps": sec.integer("max_hold_steps", 20, min=0, max=10_000),
                "on_sensor_lost": sec.choice("on_sensor_lost", ("raise", "stop", "hover"), "raise"),
                "deadline_s": sec.number("deadline_s", None, positive=True, max=10.0,
                                         allow_none=True, unit="s"),
                "on_overrun": sec.choice("on_overrun", ("flag", "previous"), "flag")}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None,
                  path: str = "controller") -> GuardSettings:
        """Read the guard keys of a ``[controller]`` table (other keys are left for the
        caller's :meth:`Section.finish`).

        Raises
        ------
        FieldError
            A wrong type or out-of-range value, naming ``controller.<key>``.
        """
        sec = data if isinstance(data, Section) else Section(data, path)
        return cls(**cls._read(sec))

    def to_dict(self) -> dict[str, Any]:
        """The settings as ``[controller]`` keys (``deadline_s`` only when set)."""
        d: dict[str, Any] = {"measurement_guard": self.measurement_guard,
                             "max_hold_steps": self.max_hold_steps,
                             "on_sensor_lost": self.on_sensor_lost,
                             "on_overrun": self.on_overrun}
        if self.deadline_s is not None:
            d["deadline_s"] = self.deadline_s
        return d
