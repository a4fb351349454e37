"""How the decoupled controller solves a step: a swappable strategy.

:class:`Stacked` (the default with the default backend) solves the four hard QPs as one
(:class:`~quadmpc.control.mpc.stacked.StackedQP`, unconstrained optimum first) and falls
through to :class:`PerSubsystem` (each subsystem's hard → soft → fallback chain) when that
gives no usable answer.
"""

from __future__ import annotations

import math
import time
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import FALLBACK_LQR, FALLBACK_NONE, FALLBACK_SHIFTED, StepInfo
from quadmpc.control.mpc.plan import StepPlan
from quadmpc.control.mpc.stacked import StackedQP
from quadmpc.vehicles.model import NU

__all__ = ["PerSubsystem", "Stacked", "Strategy"]

Array = NDArray[np.float64]
_RANK = {FALLBACK_NONE: 0, FALLBACK_SHIFTED: 1, FALLBACK_LQR: 2}
NAN = math.nan


class Strategy(Protocol):
    """``solve(controller, plan) -> (du, record)``: the deviation input ``du`` (4,) in the
    heading frame (read-only: it may be a view of the plan) and the step's
    :class:`~quadmpc.control.StepInfo` so far (status, fallback, slack, iterations,
    ``qp_time_s``, ``qps``, ``stacked``, ``unconstrained``; the controller adds the rest)."""

    def solve(self, ctrl: Any, plan: StepPlan) -> tuple[Array, StepInfo]:
        """Solve the step's QPs."""
        ...


def _sub_targets(plan: StepPlan, idx: Any, j: int) -> tuple[Array, Array]:
    xr = plan.x_ref[:, idx] if plan.x_ref.ndim == 2 else plan.x_ref[idx]
    ur = plan.u_ref[:, j:j + 1] if plan.u_ref.ndim == 2 else plan.u_ref[j:j + 1]
    return xr, ur


class PerSubsystem:
    """Each subsystem on its own: hard QP, soft QP, fallbacks (any backend)."""

    def solve(self, ctrl: Any, plan: StepPlan) -> tuple[Array, StepInfo]:
        """Solve the four subsystem problems (each record's plan built when first read)."""
        du = np.zeros(NU)
        qps: dict[str, StepInfo] = {}
        fb, slack, iters, ok, unc = FALLBACK_NONE, 0.0, 0, True, True
        t0 = time.perf_counter()
        for (mpc, idx, j, _), d, name, unr in zip(ctrl.parts, ctrl.disturbances,
                                                  ctrl.qp_names, plan.unreachable,
                                                  strict=True):
            xr, ur = _sub_targets(plan, idx, j)
            mpc.set_box_scale(plan.kappa)
            rec = mpc.solve_step(plan.x0[idx], xr, ur, d)
            rec.target_unreachable = unr
            qps[name] = rec
            du[j] = rec.command[0]
            if rec.fallback != FALLBACK_NONE:
                ok = False
                if _RANK[rec.fallback] > _RANK[fb]:
                    fb = rec.fallback
            if rec.status != "unconstrained":
                unc = False
            slack = max(slack, rec.slack)
            iters += rec.iterations
        tq = time.perf_counter() - t0
        return du, StepInfo("ok" if ok else "fallback", 0.0, fb, slack, iters, False, False,
                            None, NAN if unc else tq, qps=qps, unconstrained=unc)


class Stacked:
    """The stacked hard QP, then :class:`PerSubsystem` if it gave no usable answer.

    The stacked QP is the four hard QPs side by side: it is feasible exactly when each of
    them is, and then its optimum is theirs (to rounding). After a step whose subsystem
    solves needed slack or a fallback, the next step goes to the subsystems directly
    (the stacked QP would most likely be infeasible again, and its infeasibility costs a
    full solve); it returns to the stacked QP after a step whose subsystems were all
    feasible.
    """

    def __init__(self, stack: StackedQP, fallback: Strategy | None = None) -> None:
        self.stack = stack
        self.fallback = fallback or PerSubsystem()
        self._pending: Array | None = None  # last stacked plan, not yet handed down
        self._direct = False  # the last step's subsystems were not all feasible

    def reset(self) -> None:
        """Forget the last stacked plan."""
        self._pending = None
        self._direct = False

    def _subsystems(self, ctrl: Any, plan: StepPlan) -> tuple[Array, StepInfo]:
        du, rec = self.fallback.solve(ctrl, plan)
        # every answer within its hard constraints: no fallback, no slack
        self._direct = not (rec.fallback == FALLBACK_NONE and rec.slack <= 0.0)
        return du, rec

    def solve(self, ctrl: Any, plan: StepPlan) -> tuple[Array, StepInfo]:
        """Solve the step."""
        st = self.stack
        st.mpc.set_box_scale(plan.kappa)
        if self._direct:
            return self._subsystems(ctrl, plan)
        t0 = time.perf_counter()
        got = st.solve(plan.x0, plan.x_ref, plan.u_ref, st.d, plan.packed)
        tq = time.perf_counter() - t0
        if got is None:
            U = self._pending
            if U is not None:  # the subsystems' shifted-plan fallbacks continue from it
                for mpc, _, j, _ in ctrl.parts:
                    mpc.keep_plan(U[:, j:j + 1])
                self._pending = None
            return self._subsystems(ctrl, plan)
        U, status, it = got
        self._pending = U
        x0, d = plan.x0, st.d
        unc = status == "unconstrained"
        tqp = NAN if unc else tq

        def qps(rec: StepInfo) -> None:
            X = st.mpc.rollout(x0, U, d)
            out = {}
            for (mpc, idx, j, _), name, unr in zip(ctrl.parts, ctrl.qp_names,
                                                   plan.unreachable, strict=True):
                Us = U[:, j:j + 1].copy()
                Xs = X[:, idx]
                xr, ur = _sub_targets(plan, idx, j)
                out[name] = StepInfo(status, tq, FALLBACK_NONE, 0.0, it, False, unr, None, tqp,
                                     command=Us[0].copy(), u_plan=Us, x_plan=Xs,
                                     cost=mpc.cost(Xs, Us, xr, ur, np.zeros(0)))
            rec.qps = out

        return U[0], StepInfo("ok", 0.0, FALLBACK_NONE, 0.0, it, False, False, None, tqp,
                              stacked=True, unconstrained=unc, lazy=qps)
