"""Removed: a simulation reads each step's :class:`~quadmpc.control.StepInfo` (``info``).

The step summary (``StepSummary``, ``summarize``, ``summary_reader``, ``IDLE_SUMMARY``) is
gone: its fields (``status``, ``fallback``, ``step_time_s``, ``slack``, ``clipped``) are
fields of the step record itself. Importing any of these names raises an ImportError that
says so.
"""

from __future__ import annotations

__all__: list[str] = []

_MESSAGE = ("quadmpc.control.summary.{name} was removed: read the step record "
            "controller.info (a quadmpc.control.StepInfo; its status, fallback, step_time_s, "
            "slack and clipped are the summary's fields)")


def __getattr__(name: str) -> object:
    if name.startswith("__"):
        raise AttributeError(name)
    raise ImportError(_MESSAGE.format(name=name))
