"""The MPC objective, and the offset-free MPC's step record."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import StepInfo

__all__ = ["objective", "step_record"]

Array = NDArray[np.float64]


def objective(X: Array, U: Array, xr: Array, ur: Array, s: Array, Q: Array, R: Array,
              P: Array | None, rho: float, eps: float) -> float:
    """MPC objective of states ``X`` (N+1, n), inputs ``U`` (N, m), targets ``xr``
    (N+1, n) or (n,), ``ur`` (N, m) or (m,), slacks ``s`` (negative parts ignored);
    ``P`` None for no terminal cost."""
    N = U.shape[0]
    e = X - xr
    du = U - ur
    J = float(np.einsum("ki,ij,kj->", e[:N], Q, e[:N]))
    J += float(np.einsum("ki,ij,kj->", du, R, du))
    if P is not None:
        J += float(e[N] @ P @ e[N])
    sp = np.maximum(np.asarray(s, float), 0.0)
    return J + float(rho * sp.sum() + 0.5 * eps * sp @ sp)


def step_record(base: StepInfo, step_time_s: float,
                handed: Callable[[], tuple[dict[str, Array], dict[str, float]]]) -> StepInfo:
    """The offset-free step's record: a copy of the MPC's ``base`` with the whole step's
    time ``step_time_s`` [s] and, when first read, the disturbance handed on and its scale per
    subsystem (``handed()`` gives them; ``d̂`` as lists in the record). The MPC's record is
    left as it is."""
    new = base.__copy__() if type(base) is StepInfo else base.replace()
    new.step_time_s = step_time_s

    def fill(rec: StepInfo) -> None:
        dist, scale = handed()
        rec.disturbance = {k: v.tolist() for k, v in dist.items()}
        rec.disturbance_scale = scale

    new.defer(fill)
    return new
