"""The plan of a condensed MPC step's record (:class:`~quadmpc.control.StepInfo`).

The step itself (:meth:`~quadmpc.control.mpc.condensed.LinearMPC.solve_step`) keeps only the
accepted solution; this module builds the prediction and the cost around it when the record's
plan is first read (:func:`accepted_plan`), predicts the states of any plan (:func:`predict`),
and builds the record of the fallbacks when no QP answer is usable (:func:`fallback_record`):
the shifted previous plan while one is left, then the saturated LQR law.
"""

from __future__ import annotations

import time
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.control.base import FALLBACK_LQR, FALLBACK_SHIFTED, StepInfo
from quadmpc.control.mpc.condense import Condensed
from quadmpc.control.mpc.fallback import KeptPlan, saturated_lqr_plan, state_violation

__all__ = ["PlanModel", "accepted_plan", "fallback_record", "predict"]

Array = NDArray[np.float64]


class PlanModel(Protocol):
    """What the results need of a condensed MPC (see
    :class:`~quadmpc.control.mpc.condensed.LinearMPC`)."""

    N: int
    n: int
    m: int
    A: Array
    B: Array
    K: Array
    kept: KeptPlan

    def boxes(self, kappa: tuple[float, float] | None = None
              ) -> tuple[Array, Array, Array, Array]:
        """``(x_lo, x_hi, u_lo, u_hi)`` at the current box scale."""
        ...

    def rollout(self, x0: ArrayLike, U: ArrayLike, disturbance: ArrayLike | None = None
                ) -> Array:
        """Predicted states (N + 1, n) under the plan ``U`` (N, m)."""
        ...

    def cost(self, X: Array, U: Array, xr: Array, ur: Array, s: Array) -> float:
        """The objective of a prediction."""
        ...


def predict(cd: Condensed, N: int, n: int, x0: ArrayLike, U: ArrayLike,
            disturbance: ArrayLike | None = None) -> Array:
    """Predicted states (N + 1, n) of ``x⁺ = A x + B u + d`` from ``x0`` (n,) under the plan
    ``U`` (N, m), by the condensed maps ``cd`` (``X = Φ x0 + Γ U + Λ d``)."""
    Ua = np.asarray(U, float).reshape(cd.Gam.shape[1])
    x0a = np.asarray(x0, float)
    free = cd.Phi @ x0a
    if disturbance is not None:
        free = free + cd.Lam @ np.asarray(disturbance, float)
    X = np.empty((N + 1, n))
    X[0] = x0a
    X[1:] = (free + cd.Gam @ Ua).reshape(N, n)
    return X


def accepted_plan(mpc: PlanModel, x0: Array, xr: Array, ur: Array, d: Array | None,
                  z: Array, record: StepInfo) -> None:
    """Set the plan of the record of an accepted step (``z = [U flat (N m,), s]``): the
    input plan, the prediction under it and its cost."""
    N, m = mpc.N, mpc.m
    nU = N * m
    U = z[:nU].reshape(N, m)
    X = mpc.rollout(x0, U, d)
    s = z[nU:] if z.size > nU else np.zeros(0)
    record.u_plan = U
    record.x_plan = X
    record.cost = mpc.cost(X, U, xr, ur, s)


def fallback_record(mpc: PlanModel, x0: Array, xr: Array, ur: Array, d: Array | None,
                    status: str, t0: float, iters: int) -> StepInfo:
    """The record of a step with no usable QP answer: the shifted kept plan if one is left,
    else the saturated LQR law rolled out (``status``: the solver's; ``t0``: the
    :func:`time.perf_counter` at the start of the solve; ``iters``: iterations spent)."""
    N, m = mpc.N, mpc.m
    sx_lo, sx_hi, lo, hi = mpc.boxes()
    U = mpc.kept.shifted()
    fb = FALLBACK_SHIFTED
    if U is None:
        U = saturated_lqr_plan(mpc.A, mpc.B, mpc.K, x0, np.broadcast_to(xr, (N + 1, mpc.n)),
                               np.broadcast_to(ur, (N, m)), d, lo, hi)
        fb = FALLBACK_LQR
    X = mpc.rollout(x0, U, d)
    slack, s = state_violation(X, sx_lo, sx_hi)
    cost = mpc.cost(X, U, xr, ur, s)
    dt = time.perf_counter() - t0
    return StepInfo(status, dt, fb, slack, iters, qp_time_s=dt, command=U[0].copy(),
                    u_plan=U, x_plan=X, cost=cost)
