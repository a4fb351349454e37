"""The top-level keys of a scenario file: name, description, duration, sample time, substeps.

:class:`RunSettings` reads them with the checks of :mod:`quadmpc.defaults` (the same bounds
and messages as :func:`~quadmpc.sim.simulate` and the controllers' constructors).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from quadmpc.config.reader import FieldError, Section
from quadmpc.defaults import (
    DT,
    DURATION,
    SUBSTEPS,
    check_dt,
    check_duration,
    check_steps,
    check_substeps,
)

__all__ = ["RUN_KEYS", "RunSettings"]

RUN_KEYS = ("name", "description", "duration", "dt", "substeps")
"""The top-level keys :class:`RunSettings` reads."""


@dataclass(frozen=True)
class RunSettings:
    """The top-level keys of a scenario.

    Attributes
    ----------
    name, description : str
        Free text (defaults ``"custom"`` and ``""``).
    duration : float
        Run length [s], in ``(0, MAX_DURATION]`` (default :data:`~quadmpc.defaults.DURATION`).
    dt : float
        Controller sample time [s], in ``[MIN_DT, MAX_DT]`` and at most ``duration``
        (default :data:`~quadmpc.defaults.DT`).
    substeps : int
        RK4 steps per sample, in ``[1, MAX_SUBSTEPS]``; ``duration / dt × substeps`` is at
        most :data:`~quadmpc.defaults.MAX_STEPS`.
    """

    name: str = "custom"
    description: str = ""
    duration: float = DURATION
    dt: float = DT
    substeps: int = SUBSTEPS

    def __post_init__(self) -> None:
        self.read(Section(self.to_dict(), ""))

    @staticmethod
    def read(sec: Section) -> dict[str, Any]:
        """Validated values of the keys :data:`RUN_KEYS` of ``sec`` (other keys are left for
        the caller, who calls :meth:`Section.finish`).

        Raises
        ------
        FieldError
            Naming the key.
        """
        out: dict[str, Any] = {
            "name": sec.string("name", "custom"),
            "description": sec.string("description", ""),
            "duration": sec.checked("duration", check_duration, DURATION),
            "dt": sec.checked("dt", check_dt, DT),
            "substeps": sec.checked("substeps", check_substeps, SUBSTEPS),
        }
        try:
            check_steps(out["duration"], out["dt"], out["substeps"],
                        sec.field_name("duration"), sec.field_name("dt"))
        except ValueError as exc:
            field = sec.field_name("dt" if out["dt"] > out["duration"] else "duration")
            raise FieldError(str(exc), field) from exc
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None, path: str = ""
                  ) -> RunSettings:
        """Validate a table holding only the keys :data:`RUN_KEYS` (missing ones take the
        defaults).

        Raises
        ------
        FieldError
            An unknown key, a wrong type or an out-of-range value, naming the key.
        """
        sec = data if isinstance(data, Section) else Section(data, path)
        out = cls(**cls.read(sec))
        sec.finish()
        return out

    def to_dict(self) -> dict[str, Any]:
        """The settings as a table (``from_dict(s.to_dict()) == s``)."""
        return {"name": self.name, "description": self.description,
                "duration": self.duration, "dt": self.dt, "substeps": self.substeps}
