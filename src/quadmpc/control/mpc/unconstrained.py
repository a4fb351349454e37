"""The unconstrained optimum of a condensed MPC QP and its feasibility test, in one pass.

``U* = −H⁻¹ f`` is the optimum of the strictly convex QP whenever it satisfies every bound
and row. The test stacks ``v = [U*; r; T U*; −U*; −r]`` (state rows ``r = G_sel U* +
x_free,sel``, terminal rows ``T U*``) and compares it with the bounds ``[u_hi; x_hi;
t_hi; −u_lo; −x_lo]`` at this step's heading-frame box scale: one comparison and one
reduction, in preallocated buffers. The comparisons are those of the bounds themselves
(``−z ≤ −lo`` ⇔ ``z ≥ lo``), so the verdict is exactly that of checking each bound.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...constraints import Box
from .condense import Condensed

__all__ = ["UnconstrainedCheck"]

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]


class UnconstrainedCheck:
    """Buffers and bounds of the unconstrained shortcut of one condensed QP.

    Parameters
    ----------
    cd : Condensed
        The condensed problem (``N m`` inputs, ``nb`` bounded state rows, ``nt`` terminal
        rows).
    input_box : Box, dim m
        The nominal input box.
    horizon : int
    heading_rows : ndarray of int, optional
        Entries of the state rows scaled by ``κ_x`` (the rotated coordinates).
    heading_inputs : ndarray of int, optional
        Entries of ``U`` scaled by ``κ_u``.
    """

    def __init__(self, cd: Condensed, input_box: Box, horizon: int,
                 heading_rows: IntArray | None = None,
                 heading_inputs: IntArray | None = None) -> None:
        N = horizon
        nU = N * input_box.dim
        nb = cd.G_sel.shape[0]
        nt = cd.A_hard.shape[0] - nb
        self.cd = cd
        self.v = np.zeros(2 * (nU + nb) + nt)
        v = self.v
        self._z, self._r, self._t = v[:nU], v[nU:nU + nb], v[nU + nb:nU + nb + nt]
        self._pos, self._neg = v[:nU + nb], v[nU + nb + nt:]
        self._hl0 = np.concatenate([np.tile(input_box.upper, N), cd.x_hi_sel,
                                    np.full(nt, np.inf), -np.tile(input_box.lower, N),
                                    -cd.x_lo_sel])
        self._hl = self._hl0.copy()
        self._hl_t = self._hl[nU + nb:nU + nb + nt]
        self._ok = np.zeros(v.size, dtype=bool)
        self._T = cd.A_hard[nb:]
        mx, mu = np.zeros(v.size, dtype=bool), np.zeros(v.size, dtype=bool)
        if heading_rows is not None and heading_rows.size:
            hx = np.zeros(nb, dtype=bool)
            hx[heading_rows] = True
            mx[nU:nU + nb], mx[v.size - nb:] = hx, hx
        if heading_inputs is not None and heading_inputs.size:
            hu = np.zeros(nU, dtype=bool)
            hu[heading_inputs] = True
            mu[:nU], mu[nU + nb + nt:nU + nb + nt + nU] = hu, hu
        self._scaled = bool(mx.any() or mu.any())
        self._pick = mx.astype(np.intp) + 2 * mu.astype(np.intp)  # 0: 1, 1: κ_x, 2: κ_u
        self._k = np.ones(3)
        self._scale = np.ones(v.size)
        self._kappa = (1.0, 1.0)

    def bounds(self, kappa: tuple[float, float]) -> Array:
        """The stacked bounds at box scale ``kappa`` (recomputed only when it changes)."""
        if kappa != self._kappa and self._scaled:
            kv = self._k
            kv[1], kv[2] = kappa
            kv.take(self._pick, out=self._scale)
            np.multiply(self._hl0, self._scale, out=self._hl)
            self._kappa = kappa
        return self._hl

    def optimum(self, f: Array, free_sel: Array, term_hi: Array | None,
                kappa: tuple[float, float]) -> Array | None:
        """``U* = −H⁻¹ f`` (a new array) if it satisfies every input bound, state row
        (``free_sel``: the free response of the bounded states) and terminal row
        (``term_hi``: their upper bounds; None without a terminal set), else None."""
        hl = self.bounds(kappa)
        cd = self.cd
        z = self._z
        np.matmul(cd.neg_Hinv, f, out=z)
        np.matmul(cd.G_sel, z, out=self._r)
        self._r += free_sel
        if term_hi is not None:
            np.matmul(self._T, z, out=self._t)
            self._hl_t[:] = term_hi
        np.negative(self._pos, out=self._neg)
        if np.logical_and.reduce(np.less_equal(self.v, hl, out=self._ok)):
            return z.copy()
        return None
