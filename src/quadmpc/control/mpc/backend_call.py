"""Calling a QP backend safely, the fused solution check, and the
backends of a condensed MPC wrapped to solve in scaled units."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from quadmpc.argcheck import all_finite
from quadmpc.control.mpc.condense import Condensed
from quadmpc.control.qp import QPSolver, ScaledQP
from quadmpc.linear.lti import Scaling

__all__ = ["SolutionCheck", "call_backend", "restart_backend", "scaled_backends"]

Array = NDArray[np.float64]


class SolutionCheck:
    """The check of a solver's answer ``z`` to ``min ½zᵀHz + fᵀz, lo ≤ [z; A z] ≤ up``:
    finite, and every bound and row met to ``tol`` relative to the size of the numbers,
    ``max(y − up, lo − y) ≤ tol (1 + max|y|)`` with ``y = [z; A z]``, in preallocated
    buffers.

    Parameters
    ----------
    A : ndarray, shape (k, n)
        The general rows (float64; a view with unit column stride, such as the leading
        columns of a larger matrix, is used as it is).
    """

    def __init__(self, A: Array) -> None:
        self.A = A if (A.dtype == np.float64 and A.ndim == 2 and A.strides[1] == 8) else (
            np.ascontiguousarray(A, dtype=float))
        k, n = self.A.shape
        self.n = n
        self._y = np.zeros(n + k)
        self._yz, self._ya = self._y[:n], self._y[n:]
        self._a = np.zeros(n + k)
        self._b = np.zeros(n + k)

    def __call__(self, z: Array, up: Array, lo: Array, tol: float) -> bool:
        """Whether ``z`` (n,) passes against ``up``, ``lo`` (n + k,)."""
        if z.shape != (self.n,) or not all_finite(z):
            return False
        y = self._y
        self._yz[:] = z
        self.A.dot(z, out=self._ya)
        a = np.subtract(y, up, out=self._a)
        a = np.maximum(a, np.subtract(lo, y, out=self._b), out=a)
        viol = float(a[a.argmax()])  # = a.max() (NaN included), cheaper
        # the tolerance is at least tol: the size of the numbers matters only above it
        return viol <= tol or viol <= tol * (1.0 + float(np.abs(y).max()))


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


def restart_backend(solver: QPSolver, H: Array, f: Array, A: Array, upper: Array,
                    lower: Array) -> bool:
    """``solver.restart`` (on copies of the vectors) for a backend that has it: given the
    same ``H`` and ``A`` objects as its last setup, it restarts without reading them again
    (see :class:`~quadmpc.control.qp.QPSolver`); False otherwise (then ``setup``)."""
    restart = getattr(solver, "restart", None)
    if restart is None:
        return False
    return bool(restart(H, f.copy(), A, upper.copy(), lower.copy()))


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
