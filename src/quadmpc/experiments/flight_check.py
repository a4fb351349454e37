"""Recursive feasibility and cost decrease of the MPC actually flown, measured along a run.

The stability certificate (:mod:`quadmpc.analysis.stability`) proves its properties for the
*regulation* MPC with a terminal **set** on the *linear* subsystems. The reproduction flies a
*tracking* MPC with a terminal **cost** on the *nonlinear* plant, for which no such proof
applies. :class:`FlightMonitor` wraps a controller and records, at every step, what can be
measured through the controller's public interface:

* **feasibility**: the step's :class:`~quadmpc.control.base.StepInfo` — solved (status
  ``"ok"``), no fallback, and the state-constraint slack of the soft constraints (zero slack
  means the hard-constrained problem was feasible at that state);
* **cost decrease**: the optimal value ``V_k`` (sum over the subsystems of
  ``last_results[name].cost``) and the relative change ``(V_{k+1} − V_k) / max(1, V_k)``.
  Along a moving reference on the nonlinear plant the cost is not guaranteed to fall; the
  monitor measures by how much it rises.

Controllers without ``last_results`` (PID, LQR) are passed through and reported as
``"monitored": False``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

__all__ = ["DECREASE_TOL", "SLACK_TOL", "FlightMonitor", "collect", "merge_checks"]

SLACK_TOL = 1e-6
"""Largest slack [constraint units] that still counts as 'feasible with zero slack'."""
DECREASE_TOL = 1e-6
"""Relative cost increase ``(V_{k+1} − V_k)/max(1, V_k)`` above which a step counts as an
increase."""


class FlightMonitor:
    """A controller wrapper that measures feasibility and cost decrease at every step.

    Parameters
    ----------
    controller : Controller
        Any controller (``dt``, ``reset()``, ``step(t, x, ref)``, ``info``); every other
        attribute is forwarded to it.
    """

    def __init__(self, controller: Any) -> None:
        self._inner = controller
        self.dt = controller.dt
        self.monitored = hasattr(controller, "last_results")
        self._costs: list[float] = []
        self._slack: list[float] = []
        self._bad: list[str] = []

    def __getattr__(self, name: str) -> Any:
        # only called for attributes not found on the wrapper: forward to the controller
        return getattr(self.__dict__["_inner"], name)

    @property
    def info(self) -> Any:
        """The wrapped controller's :class:`~quadmpc.control.base.StepInfo`."""
        return self._inner.info

    def reset(self) -> None:
        """Reset the controller and the records."""
        self._inner.reset()
        self._costs, self._slack, self._bad = [], [], []

    def step(self, t: float, x: Any, reference: Any) -> Any:
        """One controller step; records its status, slack and optimal cost."""
        u = self._inner.step(t, x, reference)
        if self.monitored:
            info = self._inner.info
            self._slack.append(float(info.slack))
            if info.status != "ok" or info.fallback != "none":
                self._bad.append(f"t={t:.2f} s: status {info.status}, fallback {info.fallback}")
            results = self._inner.last_results
            self._costs.append(float(sum(r.cost for r in results.values())))
        return u

    def summary(self) -> dict[str, Any]:
        """Worst margins of the run.

        Returns
        -------
        dict
            ``monitored`` (bool); for an MPC also ``steps``, ``unsolved_steps`` (not solved
            or a fallback used), ``first_unsolved`` (str or None), ``max_slack``,
            ``slack_steps`` (slack > :data:`SLACK_TOL`), ``max_relative_increase`` (largest
            ``(V_{k+1} − V_k)/max(1, V_k)``; negative = the cost fell at every step),
            ``increase_steps`` (above :data:`DECREASE_TOL`), ``cost_first``, ``cost_last``.
        """
        if not self.monitored:
            return {"monitored": False}
        c = np.asarray(self._costs, float)
        s = np.asarray(self._slack, float)
        rel = (np.diff(c) / np.maximum(1.0, c[:-1])) if c.size > 1 else np.zeros(0)
        return {
            "monitored": True,
            "steps": int(c.size),
            "unsolved_steps": len(self._bad),
            "first_unsolved": self._bad[0] if self._bad else None,
            "max_slack": float(s.max()) if s.size else 0.0,
            "slack_steps": int(np.sum(s > SLACK_TOL)),
            "max_relative_increase": float(rel.max()) if rel.size else math.nan,
            "increase_steps": int(np.sum(rel > DECREASE_TOL)),
            "cost_first": float(c[0]) if c.size else math.nan,
            "cost_last": float(c[-1]) if c.size else math.nan,
        }


def merge_checks(per_run: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Worst margins over runs: the totals and, for each margin, the run that set it.

    Parameters
    ----------
    per_run : mapping
        Run key → :meth:`FlightMonitor.summary` (unmonitored runs are skipped).

    Returns
    -------
    dict
        ``runs``, ``steps``, ``unsolved_steps``, ``slack_steps``, ``increase_steps``,
        ``max_slack`` and ``max_slack_run``, ``max_relative_increase`` and
        ``max_relative_increase_run``, ``runs_with_increase`` (keys), ``feasible`` (every
        step solved, no fallback, slack ≤ :data:`SLACK_TOL`), ``decreasing`` (no step above
        :data:`DECREASE_TOL`), ``slack_tol``, ``decrease_tol``.
    """
    mon = {k: v for k, v in per_run.items() if v.get("monitored")}

    def worst(field: str) -> tuple[float, str | None]:
        vals = [(float(v[field]), k) for k, v in mon.items() if math.isfinite(v[field])]
        return max(vals) if vals else (math.nan, None)

    ms, ms_run = worst("max_slack")
    mi, mi_run = worst("max_relative_increase")

    def total(field: str) -> int:
        return sum(int(v[field]) for v in mon.values())

    return {"runs": len(mon), "steps": total("steps"), "unsolved_steps": total("unsolved_steps"),
            "slack_steps": total("slack_steps"), "increase_steps": total("increase_steps"),
            "max_slack": ms, "max_slack_run": ms_run,
            "max_relative_increase": mi, "max_relative_increase_run": mi_run,
            "runs_with_increase": sorted(k for k, v in mon.items() if v["increase_steps"]),
            "feasible": total("unsolved_steps") == 0 and total("slack_steps") == 0,
            "decreasing": total("increase_steps") == 0,
            "slack_tol": SLACK_TOL, "decrease_tol": DECREASE_TOL}


def collect(records: Iterable[Any]) -> dict[str, dict[str, Any]]:
    """Run key → flight check of every record that carries one (``metrics["flight_check"]``)."""
    out: dict[str, dict[str, Any]] = {}
    for r in records:
        fc = r.metrics.get("flight_check") if getattr(r, "error", None) is None else None
        if isinstance(fc, Mapping):
            out[r.key] = dict(fc)
    return out
