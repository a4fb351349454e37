"""Names of the step records of older versions, and the errors that name their replacements.

Reading a removed field of :class:`~quadmpc.control.StepInfo`, importing a removed record
type, reading a moved ``info.extra`` key or calling a controller's removed ``step_summary``
raises an error that says what to use instead.
"""

from __future__ import annotations

from typing import Any

__all__ = ["REMOVED_FIELDS", "REMOVED_RECORDS", "StepExtra", "removed_record",
           "removed_step_summary"]

REMOVED_FIELDS: dict[str, str] = {
    "solve_time_s": "StepInfo.solve_time_s was removed: use step_time_s (the whole "
                    "controller step) or qp_time_s (the QP solver; NaN when no QP ran)",
    "details": "StepInfo.details was removed: its fields are on the record itself "
               "(info.qps, info.stacked, info.unconstrained, info.clipped, info.clipped_steps, "
               "info.disturbance, info.disturbance_scale)",
    "u0": "the MPC result's u0 is StepInfo.command",
    "u": "the MPC result's u (the input plan) is StepInfo.u_plan",
    "x": "the MPC result's x (the predicted states) is StepInfo.x_plan",
    "solved": "the MPC result's solved is StepInfo.fallback == 'none' (the QP answer was used)",
}
"""Names older code reads on a step record, and what replaces each."""

REMOVED_RECORDS: dict[str, str] = {
    "MPCResult": "MPCResult was removed: an MPC solve returns a quadmpc.control.StepInfo "
                 "(u0 -> command, u -> u_plan, x -> x_plan, solved -> fallback == 'none'; "
                 "status, qp_time_s, slack, iterations, fallback and cost as before)",
    "MPCStepDetails": "MPCStepDetails was removed: its fields (qps, stacked, unconstrained, "
                      "clipped, clipped_steps, disturbance, disturbance_scale) are fields of "
                      "the step record quadmpc.control.StepInfo",
    "QPDetails": "QPDetails was removed: each entry of StepInfo.qps is a StepInfo (status, "
                 "fallback, slack, iterations, target_unreachable, qp_time_s and the plan)",
    "RawSolve": "RawSolve was removed: LinearMPC.solve returns a quadmpc.control.StepInfo",
    "Outcome": "Outcome was removed: a decoupled solve strategy returns (du, StepInfo)",
}
"""Record types of older versions, and what replaces each (see :func:`removed_record`)."""


def removed_record(module: str, name: str) -> Exception:
    """The error for ``module.name``, a record type of an older version: an ImportError
    naming its replacement (:data:`REMOVED_RECORDS`); a plain AttributeError's message for
    other names."""
    msg = REMOVED_RECORDS.get(name)
    if msg is None:
        return AttributeError(f"module {module!r} has no attribute {name!r}")
    return ImportError(msg)


_MOVED_EXTRA: dict[str, str] = {
    "qp_time_s": "info.qp_time_s (the QP solver's time; NaN when no QP ran)",
    "disturbance": "info.disturbance", "disturbance_scale": "info.disturbance_scale",
    "batched": "info.stacked",
}


class StepExtra(dict[str, Any]):
    """``StepInfo.extra``: a dict in which the keys of older versions that are now fields of
    the record (``"qp_time_s"``, ``"disturbance"``, ``"disturbance_scale"``, ``"batched"``)
    raise a KeyError naming the field when missing."""

    __slots__ = ()

    def __missing__(self, key: str) -> Any:
        moved = _MOVED_EXTRA.get(key)
        if moved is not None:
            raise KeyError(f"info.extra[{key!r}] is now a field of the step record: read {moved}")
        raise KeyError(key)


def _no_step_summary(self: Any) -> Any:
    raise AttributeError(f"{type(self).__name__}.step_summary() was removed: read the step "
                         "record controller.info (its status, fallback, step_time_s, slack "
                         "and clipped)")


removed_step_summary = property(_no_step_summary, doc="Removed: read :attr:`info`.")
"""``step_summary`` of older controllers: reading it raises an AttributeError naming
``info``."""
