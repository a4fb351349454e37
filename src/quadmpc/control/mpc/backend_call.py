"""Calling a QP backend safely, the fused solution check, the lean solve's record, and the
backends of a condensed MPC wrapped to solve in scaled units."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ...lti import Scaling
from ..qp import QPSolver, ScaledQP
from .condense import Condensed
from .result import MPCResult

__all__ = ["RawSolve", "call_backend", "fused_check", "scaled_backends"]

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


def scaled_backends(cd: Condensed, sc: Scaling, horizon: int, solver: QPSolver,
                    hard_solver: QPSolver | None
                    ) -> tuple[ScaledQP, ScaledQP | None, Array]:
    """Both QPs of ``cd`` in the units of ``sc``: inputs ``ũ = u / s_u``, the state rows
    divided by ``s_x`` of their coordinate, the terminal rows by the largest entry of
    ``F S_x`` (slacks stay in state units).

    Returns
    -------
    tuple
        The soft and hard backends wrapped in :class:`~quadmpc.control.qp.ScaledQP`, and
        ``−H⁻¹`` (N m, N m) computed from the scaled Hessian (``H⁻¹ = S H̃⁻¹ S``).
    """
    n = sc.state.size
    cs = np.tile(sc.input, horizon)
    r_sel = 1.0 / sc.state[cd.sel % n]
    r_term = np.zeros(0)
    if cd.term_F is not None:
        big = np.abs(cd.term_F * sc.state[None, :]).max(axis=1)
        r_term = np.where(big > 0, 1.0 / np.where(big > 0, big, 1.0), 1.0)
    SS = np.outer(cs, cs)
    neg_hinv: Array = -(np.linalg.inv(cd.H_u * SS) * SS)
    soft = ScaledQP(solver, np.concatenate([cs, np.ones(cd.n_soft)]),
                    np.concatenate([r_sel[cd.fin_hi], r_sel[cd.fin_lo], r_term]))
    hard = (None if hard_solver is None
            else ScaledQP(hard_solver, cs, np.concatenate([r_sel, r_term])))
    return soft, hard, neg_hinv
