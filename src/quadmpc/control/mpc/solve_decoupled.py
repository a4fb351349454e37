"""How the decoupled controller solves a step: a swappable strategy.

:class:`Stacked` (the default with the default backend) solves the four hard QPs as one
(:class:`~quadmpc.control.mpc.stacked.StackedQP`, unconstrained optimum first) and falls
through to :class:`PerSubsystem` (each subsystem's hard → soft → fallback chain) when that
gives no usable answer.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import FALLBACK_LQR, FALLBACK_NONE, FALLBACK_SHIFTED
from quadmpc.control.mpc.backend_call import RawSolve
from quadmpc.control.mpc.plan import StepPlan
from quadmpc.control.mpc.result import MPCResult, MPCStepDetails, qp_details, step_details
from quadmpc.control.mpc.stacked import StackedQP
from quadmpc.vehicles.model import NU

__all__ = ["Outcome", "PerSubsystem", "Stacked", "Strategy"]

Array = NDArray[np.float64]
_RANK = {FALLBACK_NONE: 0, FALLBACK_SHIFTED: 1, FALLBACK_LQR: 2}


class Outcome(NamedTuple):
    """The solved step: deviation input ``du`` (4,) in the heading frame (read-only: it may
    be a view of the plan) and what happened (``details``/``results`` are built on
    demand)."""

    du: Array
    ok: bool
    fallback: str
    slack: float
    iterations: int
    qp_time_s: float
    details: Callable[[bool, int], MPCStepDetails]
    """``details(clipped, clipped_steps)``: the step's typed record."""
    results: Callable[[], dict[str, MPCResult]]
    hard: bool = True
    """Every QP's answer satisfies its hard constraints: no fallback and no slack (an
    unconstrained, hard or zero-slack soft optimum)."""


class Strategy(Protocol):
    """``solve(controller, plan) -> Outcome``."""

    def solve(self, ctrl: Any, plan: StepPlan) -> Outcome:
        """Solve the step's QPs."""
        ...


def _sub_targets(plan: StepPlan, idx: list[int], j: int) -> tuple[Array, Array]:
    xr = plan.x_ref[:, idx] if plan.x_ref.ndim == 2 else plan.x_ref[idx]
    ur = plan.u_ref[:, j:j + 1] if plan.u_ref.ndim == 2 else plan.u_ref[j:j + 1]
    return xr, ur


class PerSubsystem:
    """Each subsystem on its own: hard QP, soft QP, fallbacks (any backend)."""

    def solve(self, ctrl: Any, plan: StepPlan) -> Outcome:
        """Solve the four subsystem problems (each result built only on request)."""
        du = np.zeros(NU)
        raws: list[tuple[Any, Array, Array, Array, Array | None, RawSolve]] = []
        fb, slack, iters, ok, hard = FALLBACK_NONE, 0.0, 0, True, True
        t0 = time.perf_counter()
        for (mpc, idx, j, _), d in zip(ctrl.parts, ctrl.disturbances, strict=True):
            xr, ur = _sub_targets(plan, idx, j)
            mpc.set_box_scale(plan.kappa)
            x0 = plan.x0[idx]
            raw = mpc.solve_step(x0, xr, ur, d)
            raws.append((mpc, x0, xr, ur, d, raw))
            du[j] = raw.z[0]
            hard = hard and raw.fallback is None and raw.slack <= 0.0
            if raw.fallback is not None:
                ok = False
                if _RANK[raw.fallback.fallback] > _RANK[fb]:
                    fb = raw.fallback.fallback
            slack = max(slack, raw.slack)
            iters += raw.iterations
        tq = time.perf_counter() - t0
        names = ctrl.qp_names
        built: list[dict[str, MPCResult]] = []

        def results() -> dict[str, MPCResult]:
            if not built:
                built.append({n: m.result_of(x0, xr, ur, d, raw)
                              for n, (m, x0, xr, ur, d, raw) in zip(names, raws,
                                                                     strict=True)})
            return built[0]

        def details(clipped: bool, count: int) -> MPCStepDetails:
            qps = {n: qp_details(raw.status, FALLBACK_NONE if raw.fallback is None
                                 else raw.fallback.fallback, raw.slack, raw.iterations, u)
                   for n, (*_, raw), u in zip(names, raws, plan.unreachable, strict=True)}
            return step_details(qps, False, all(raw.status == "unconstrained"
                                                for *_, raw in raws), clipped, count)

        return Outcome(du, ok, fb, slack, iters, tq, details, results, hard)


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

    def solve(self, ctrl: Any, plan: StepPlan) -> Outcome:
        """Solve the step."""
        st = self.stack
        st.mpc.set_box_scale(plan.kappa)
        if self._direct:
            out = self.fallback.solve(ctrl, plan)
            self._direct = not out.hard
            return out
        t0 = time.perf_counter()
        got = st.solve(plan.x0, plan.x_ref, plan.u_ref, st.d, plan.packed)
        tq = time.perf_counter() - t0
        if got is None:
            U = self._pending
            if U is not None:  # the subsystems' shifted-plan fallbacks continue from it
                for mpc, _, j, _ in ctrl.parts:
                    mpc.keep_plan(U[:, j:j + 1])
                self._pending = None
            out = self.fallback.solve(ctrl, plan)
            self._direct = not out.hard
            return out
        U, status, it = got
        self._pending = U
        x0, d = plan.x0, st.d

        def details(clipped: bool, count: int) -> MPCStepDetails:
            return step_details({n: qp_details(status, FALLBACK_NONE, 0.0, it, u)
                                 for n, u in zip(ctrl.qp_names, plan.unreachable,
                                                 strict=True)},
                                True, status == "unconstrained", clipped, count)

        def results() -> dict[str, MPCResult]:
            X = st.mpc.rollout(x0, U, d)
            out = {}
            for (mpc, idx, j, _), name in zip(ctrl.parts, ctrl.qp_names, strict=True):
                Us = U[:, j:j + 1].copy()
                Xs = X[:, idx]
                xr, ur = _sub_targets(plan, idx, j)
                out[name] = MPCResult(Us[0].copy(), Us, Xs, status, tq, 0.0, it,
                                      FALLBACK_NONE, True,
                                      mpc.cost(Xs, Us, xr, ur, np.zeros(0)))
            return out

        return Outcome(U[0], True, FALLBACK_NONE, 0.0, it, tq, details, results)
