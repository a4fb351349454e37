"""What a condensed MPC commands when no QP answer is usable: the shifted previous plan
(while one is left), then the saturated LQR law rolled out over the horizon."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["KeptPlan", "saturated_lqr_plan", "state_violation"]

Array = NDArray[np.float64]


class KeptPlan:
    """The last accepted input plan and how many steps it has been shifted since.

    Attributes
    ----------
    plan : ndarray, shape (N, m), or None
    age : int
        Steps the plan has been shifted (0: accepted at the last step).
    """

    def __init__(self) -> None:
        self.plan: Array | None = None
        self.age = 0

    def keep(self, U: Array) -> None:
        """Adopt ``U`` (N, m) as the plan (age 0)."""
        self.plan, self.age = U, 0

    def clear(self) -> None:
        """Forget the plan."""
        self.plan, self.age = None, 0

    def shifted(self) -> Array | None:
        """The plan shifted by one more step, its last move repeated at the end (a new
        (N, m) array), while at least one move of it is left; else None (and forgotten)."""
        P = self.plan
        if P is None or self.age + 1 >= P.shape[0]:
            self.plan = None
            return None
        self.age += 1
        rest = P[self.age:]
        U = np.empty_like(P)
        U[:rest.shape[0]] = rest
        U[rest.shape[0]:] = rest[-1]
        return U


def saturated_lqr_plan(A: Array, B: Array, K: Array, x0: Array, xr: Array, ur: Array,
                       d: Array | None, lo: Array, hi: Array) -> Array:
    """The LQR law ``u = clip(u_ref + K (x − x_ref), lo, hi)`` rolled out on the model
    ``x⁺ = A x + B u + d`` from ``x0`` (n,) for targets ``xr`` (N+1, n), ``ur`` (N, m):
    the plan (N, m)."""
    N, m = ur.shape
    U = np.empty((N, m))
    x = x0.copy()
    for k in range(N):
        U[k] = np.clip(ur[k] + K @ (x - xr[k]), lo, hi)
        x = A @ x + B @ U[k] + (0.0 if d is None else d)
    return U


def state_violation(X: Array, lo: Array, hi: Array) -> tuple[float, Array]:
    """``(largest violation, per-stage largest violation (N,))`` of the predicted states
    ``X[1:]`` (``X`` (N+1, n)) outside ``[lo, hi]`` [state units, ≥ 0]."""
    viol = np.maximum(np.maximum(X[1:] - hi, lo - X[1:]), 0.0)
    if not viol.size:
        return 0.0, np.zeros(X.shape[0] - 1)
    return float(viol.max()), np.max(viol, axis=1)
