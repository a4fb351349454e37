"""The few fields of a controller step's record that a simulation keeps.

:func:`~quadmpc.sim.simulate` records, per step, the status, the fallback, the step time,
the slack and whether the MPC clipped its reference. A controller's ``info`` (a
:class:`~quadmpc.control.StepInfo`) holds them among much else; a controller that also
offers ``step_summary()`` hands them over without building the whole record (the MPC
controllers build theirs only when ``info`` is read).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

__all__ = ["IDLE_SUMMARY", "StepSummary", "summarize", "summary_reader"]


class StepSummary(NamedTuple):
    """The fields of a step's record that :func:`~quadmpc.sim.simulate` keeps.

    ``step_summary()`` of a controller returns the same values as :func:`summarize` of its
    ``info`` after the same step (tested for every built-in controller that offers it).
    """

    status: str
    """:attr:`~quadmpc.control.StepInfo.status`."""
    fallback: str
    """:attr:`~quadmpc.control.StepInfo.fallback`."""
    step_time_s: float
    """:attr:`~quadmpc.control.StepInfo.step_time_s` [s]."""
    slack: float
    """:attr:`~quadmpc.control.StepInfo.slack`."""
    clipped: bool
    """``info.details.clipped`` (the MPC clipped the reference into its box), False for
    records without it."""


IDLE_SUMMARY = StepSummary("ok", "none", 0.0, 0.0, False)
"""The summary before any step (that of ``StepInfo()``)."""


def summarize(info: Any) -> StepSummary:
    """The :class:`StepSummary` of a step record ``info`` (a :class:`StepInfo` or a record
    with the same fields)."""
    det = info.details
    return StepSummary(info.status, info.fallback, info.solve_time_s, info.slack,
                       bool(getattr(det, "clipped", False)) if det is not None else False)


def summary_reader(controller: Any) -> Callable[[], StepSummary]:
    """What reads ``controller``'s last step summary: its own ``step_summary`` when its class
    defines one (never one reached through a wrapper's attribute delegation, which would skip
    the wrapper's own changes), else :func:`summarize` of its ``info``."""
    if getattr(type(controller), "step_summary", None) is not None:
        own: Callable[[], StepSummary] = controller.step_summary
        return own
    return lambda: summarize(controller.info)
