"""Calling a QP backend safely, the fused solution check, and the lean solve's record."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..qp import QPSolver
from .result import MPCResult

__all__ = ["RawSolve", "call_backend", "fused_check"]

Array = NDArray[np.float64]


class RawSolve(NamedTuple):
    """What :meth:`LinearMPC.solve_step` returns.

    Attributes
    ----------
    z : ndarray
        Accepted solution (``U`` flattened, then slacks), or the fallback plan flattened.
    status : str
    iterations : int
    slack : float
    qp_time_s : float
    fallback : MPCResult or None
        The fallback's full result when no solution was accepted.
    """

    z: Array
    status: str
    iterations: int
    slack: float
    qp_time_s: float
    fallback: MPCResult | None


def fused_check(z: Array, M: Array, up: Array, lo: Array, tol: float) -> bool:
    """``z`` finite and ``[z; A z] = M z`` within ``[lo, up]`` to ``tol`` relative to the
    size of the numbers (one mat-vec, one comparison)."""
    if z.shape != (M.shape[1],) or not math.isfinite(float(z.sum())):
        return False
    y = M @ z
    ymax = float(np.abs(y).max())
    return float(np.maximum(y - up, lo - y).max()) <= tol * (1.0 + ymax)


def call_backend(solver: QPSolver, f: Array, up: Array, lo: Array, nz: int
                 ) -> tuple[str, bool, int, Array]:
    """``(status, solved, iterations, z)`` of ``solver.solve``; an exception is a failure."""
    try:
        res = solver.solve(f, up, lo)
        z = res.z
        if type(z) is not np.ndarray or z.dtype != np.float64 or z.ndim != 1:
            z = np.asarray(z, float).reshape(-1)
        return res.status, bool(res.solved), int(res.iterations), z
    except Exception as exc:  # a backend must never take the controller down
        return f"error: {exc}", False, 0, np.full(nz, np.nan)
