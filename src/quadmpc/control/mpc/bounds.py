"""The bound vectors of a condensed MPC's two QPs, kept in place between steps.

The hard QP (``z = U``) and the soft QP (``z = [U, s]``) of
:class:`~quadmpc.control.mpc.condensed.LinearMPC` share the input bounds; the state-row
bounds move with the free response every step, and the boxes of heading-rotated coordinates
scale with the box scale ``κ = (κ_x, κ_u)``. :class:`QPBounds` holds these arrays (daqp's
layout: simple bounds first, then the rows) and rescales them only when a QP needs them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from quadmpc.constraints import Box
from quadmpc.control.mpc.condense import Condensed

__all__ = ["QPBounds"]

Array = NDArray[np.float64]


class QPBounds:
    """The hard and soft QPs' bound vectors, updated in place.

    Parameters
    ----------
    cd : Condensed
        Affine maps of the horizon (:func:`~quadmpc.control.mpc.condense.condense`).
    input_box : Box, dim m
        Hard input bounds (per stage).
    N : int
        Horizon [samples].
    n, m : int
        State and input dimensions.
    n_rows : int
        Rows of the soft QP's constraint matrix.
    soft_penalty : float
        Linear slack weight ``ρ`` (the soft QP's linear term on the slacks).

    Attributes
    ----------
    hb : ndarray, shape (2, N m + r)
        Hard QP bounds ``[upper; lower]`` (inputs, then the ``r`` rows of ``cd.A_hard``).
    xb : ndarray, shape (2, s)
        State-row bounds ``[hi; lo]`` of the ``s`` selected state entries (at the box scale).
    upper, lower : ndarray, shape (N m + n_soft + n_rows,)
        Soft QP bounds (inputs, slacks, then rows).
    f : ndarray, shape (N m + n_soft,)
        Soft QP linear term (its input part is written every step).
    masks : tuple of ndarray or None
        ``(state_mask (n,), input_mask (m,))`` of the rotated coordinates, or None.
    stale : bool
        The box scale changed since the bounds were last scaled.
    """

    def __init__(self, cd: Condensed, input_box: Box, N: int, n: int, m: int,
                 n_rows: int, soft_penalty: float) -> None:
        nU, nr = N * m, cd.A_hard.shape[0]
        self.nU = nU
        self.u_coord = np.arange(nU) % m
        self.sel_coord = cd.sel % n
        self.masks: tuple[NDArray[np.bool_], NDArray[np.bool_]] | None = None
        self.hb = np.empty((2, nU + nr))
        self.hb[0, :nU], self.hb[1, :nU] = np.tile(input_box.upper, N), np.tile(input_box.lower, N)
        self.hb[0, nU:], self.hb[1, nU:] = np.inf, -np.inf
        self.u_hi, self.u_lo = self.hb[0, :nU], self.hb[1, :nU]
        self.xb = np.vstack([cd.x_hi_sel, cd.x_lo_sel])
        self.x_hi_sel, self.x_lo_sel = self.xb[0], self.xb[1]
        nb = nU + cd.n_soft
        self.n_vars = nb
        self.upper = np.full(nb + n_rows, np.inf)
        self.lower = np.full(nb + n_rows, -np.inf)
        self.upper[:nU], self.lower[:nU] = self.u_hi, self.u_lo
        self.lower[nU:nb] = 0.0
        self.f = np.zeros(nb)
        self.f[nU:] = soft_penalty
        self.fin_hi, self.fin_lo = cd.fin_hi, cd.fin_lo
        self.n_hi = int(cd.fin_hi.sum())
        self.n_lo = int(cd.fin_lo.sum())
        self.soft_stale = False
        self.stale = False
        self.hsel = np.zeros(0, dtype=np.intp)
        self.hu = np.zeros(0, dtype=np.intp)

    def set_masks(self, state_mask: NDArray[np.bool_], input_mask: NDArray[np.bool_]) -> None:
        """Record which state (n,) and input (m,) coordinates the box scale applies to; the
        bounds must be at scale ``(1, 1)`` (their nominal values) when this is called."""
        sm, um = state_mask, input_mask
        self.masks = (sm, um) if (sm.any() or um.any()) else None
        self.hsel = np.flatnonzero(sm[self.sel_coord])  # entries of the state rows
        self.hu = np.flatnonzero(um[self.u_coord])  # entries of U
        # the nominal bounds and which factor of [1, κ_x, κ_u] scales each entry of
        # [xb; hb's inputs] (flattened): one take and one product per rescale
        nU = self.nU
        self._nom = np.concatenate([self.xb.reshape(-1), self.hb[:, :nU].reshape(-1)])
        pick_x = np.zeros(self.xb.shape, dtype=np.intp)
        pick_x[:, self.hsel] = 1
        pick_u = np.zeros((2, nU), dtype=np.intp)
        pick_u[:, self.hu] = 2
        self._pick = np.concatenate([pick_x.reshape(-1), pick_u.reshape(-1)])
        self._k = np.ones(3)
        self._fac = np.ones(self._pick.size)
        self._scaled = np.zeros(self._pick.size)
        nx = self.xb.size
        self._scaled_x = self._scaled[:nx].reshape(self.xb.shape)
        self._scaled_u = self._scaled[nx:].reshape(2, nU)

    def sync(self, kappa: tuple[float, float]) -> None:
        """Scale the rotated coordinates' bounds to ``kappa`` if it changed (see
        :attr:`stale`)."""
        if self.stale:
            k = self._k
            k[1], k[2] = kappa
            np.multiply(self._nom, k.take(self._pick, out=self._fac), out=self._scaled)
            self.xb[...] = self._scaled_x
            self.hb[:, :self.nU] = self._scaled_u
            self.soft_stale = True
            self.stale = False

    def soft_vectors(self, kappa: tuple[float, float], f_u: Array, fs: Array,
                     term: Array | None) -> tuple[Array, Array, Array]:
        """The soft QP's ``(f, upper, lower)`` (the buffers, valid until the next call).

        Parameters
        ----------
        kappa : tuple of float
            Box scale.
        f_u : ndarray, shape (N m,)
            Linear term of the inputs.
        fs : ndarray, shape (s,)
            Free response at the selected state entries.
        term : ndarray or None
            Upper bounds of the terminal-set rows, or None without them.
        """
        if self.stale:
            self.sync(kappa)
        nU, nb = self.nU, self.n_vars
        if self.soft_stale:
            self.upper[:nU], self.lower[:nU] = self.u_hi, self.u_lo
            self.soft_stale = False
        f = self.f
        f[:nU] = f_u
        up = self.upper
        a, b, hi, lo = self.n_hi, self.n_lo, self.fin_hi, self.fin_lo
        up[nb:nb + a] = self.x_hi_sel[hi] - fs[hi]
        up[nb + a:nb + a + b] = fs[lo] - self.x_lo_sel[lo]
        if term is not None:
            up[nb + a + b:] = term
        return f, up, self.lower

    def hard_vectors(self, fs: Array, term: Array | None, up: Array, lo: Array) -> None:
        """Write the hard QP's state-row (and terminal-row) bounds into ``up``/``lo`` (copies
        of :attr:`hb` or :attr:`hb` itself) for the free response ``fs`` (s,)."""
        nU, nb = self.nU, fs.size
        np.subtract(self.x_hi_sel, fs, out=up[nU:nU + nb])
        np.subtract(self.x_lo_sel, fs, out=lo[nU:nU + nb])
        if term is not None:
            up[nU + nb:] = term
