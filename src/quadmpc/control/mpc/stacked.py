"""The decoupled controller's four hard QPs as one QP, and its paper-mode target map.

The subsystems are separable, so the QP on the block-structured 12-state model (the
subsystem models, weights, boxes and terminal sets placed at their state and input indices,
cross terms zero) has the subsystems' optima as its optimum: one solver call per step instead
of four. It is written in model coordinates (``[φ, θ, ψ, p, q, r, vx, vy, vz, x, y, z]``,
inputs ``[δft, τx, τy, τz]``), so a step's plan feeds it without permutations.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.control.mpc.condensed import LinearMPC, Terminal
from quadmpc.control.mpc.subsystem import SubsystemMPC
from quadmpc.linear.lti import Scaling
from quadmpc.vehicles.model import NU, NX

__all__ = ["StackedQP"]

Array = NDArray[np.float64]


class StackedQP:
    """The stacked hard QP of the four subsystem MPCs.

    Parameters
    ----------
    mpcs : sequence of SubsystemMPC
        The subsystems (each state and input index used once).
    horizon : int
    terminal : {"none", "cost", "set"}
    check_tol : float
        Tolerance of the solution check.
    unconstrained_first : bool, optional
        As :class:`LinearMPC`.

    Attributes
    ----------
    mpc : LinearMPC
        The stacked problem (model coordinates); its hard QP is what the step solves.
    """

    def __init__(self, mpcs: Sequence[SubsystemMPC], horizon: int, terminal: Terminal,
                 check_tol: float = 1e-6, unconstrained_first: bool | None = None) -> None:
        A, B = np.zeros((NX, NX)), np.zeros((NX, NU))
        Q, P = np.zeros((NX, NX)), np.zeros((NX, NX))
        R = np.zeros((NU, NU))
        lo, hi = np.zeros(NX), np.zeros(NX)
        ulo, uhi = np.zeros(NU), np.zeros(NU)
        F_rows: list[Array] = []
        f_rows: list[Array] = []
        self.index = [(list(m.sub.state_indices), m.sub.input_index) for m in mpcs]
        for m, (idx, j) in zip(mpcs, self.index, strict=True):
            ix = np.ix_(idx, idx)
            A[ix], Q[ix], P[ix] = m.A, m.Q, m.P
            B[idx, j] = m.B[:, 0]
            R[j, j] = m.R[0, 0]
            lo[idx], hi[idx] = m.state_box.lower, m.state_box.upper
            ulo[j], uhi[j] = m.input_box.lower[0], m.input_box.upper[0]
            if terminal == "set" and m.terminal_set is not None:
                F = np.zeros((m.terminal_set.F.shape[0], NX))
                F[:, idx] = m.terminal_set.F
                F_rows.append(F)
                f_rows.append(m.terminal_set.f)
        ts = Polyhedron(np.vstack(F_rows), np.concatenate(f_rows)) if F_rows else None
        self.mpc = LinearMPC(A, B, horizon, Q, R, Box(lo, hi), Box(ulo, uhi), terminal, ts,
                             None, P=P, check_tol=check_tol,
                             unconstrained_first=unconstrained_first,
                             scaling=self._scaling(mpcs))
        self._selector_map(mpcs)

    def _scaling(self, mpcs: Sequence[SubsystemMPC]) -> Scaling | None:
        """The subsystems' scalings placed at their indices (None if none is scaled; an
        unscaled subsystem's coordinates get unit scales)."""
        if all(m.scaling is None for m in mpcs):
            return None
        sx, su = np.ones(NX), np.ones(NU)
        for m, (idx, j) in zip(mpcs, self.index, strict=True):
            if m.scaling is not None:
                sx[idx], su[j] = m.scaling.state, m.scaling.input[0]
        return Scaling(sx, su)

    def _selector_map(self, mpcs: Sequence[SubsystemMPC]) -> None:
        """Paper mode: the four exact target maps as one (model order), ``rhs = [−d_s, r_s]``
        per subsystem → ``[x (12,); u (4,)]``."""
        sels = [m.selector for m in mpcs]
        self.exact = all(sl.exact for sl in sels)
        rows: list[Array] = []
        r_pos: list[int] = []
        d_pos: list[list[int]] = []
        off = 0
        for sl in sels:
            rows.append(sl.selection_map)
            d_pos.append(list(range(off, off + sl.n)))
            r_pos += list(range(off + sl.n, off + sl.n + sl.p))
            off += sl.n + sl.p
        Mb = scipy.linalg.block_diag(*rows)  # rows: [x_s; u_s] per subsystem
        M = np.zeros((NX + NU, off))
        lo, hi = np.zeros(NX + NU), np.zeros(NX + NU)
        r0 = 0
        for sl, (idx, j) in zip(sels, self.index, strict=True):
            M[idx] = Mb[r0:r0 + sl.n]
            M[NX + j] = Mb[r0 + sl.n]
            lo[idx], hi[idx] = sl.x_lo, sl.x_hi
            lo[NX + j], hi[NX + j] = sl.u_lo[0], sl.u_hi[0]
            r0 += sl.n + sl.m
        self._M, self._lo, self._hi = M, lo, hi
        self._rpos = np.array(r_pos, dtype=np.intp)
        self._dpos = d_pos
        self._out = np.array([idx[m.sub.output_index] for m, (idx, _) in
                              zip(mpcs, self.index, strict=True)], dtype=np.intp)
        self._rhs = np.zeros(off)
        self._dpos_flat = np.array([i for pos in d_pos for i in pos], dtype=np.intp)
        # entry of the 12-state disturbance each concatenated subsystem entry is
        self._cat_from = np.array([i for idx, _ in self.index for i in idx], dtype=np.intp)
        self._d12_from = np.argsort(self._cat_from)
        self._dcat: Array | None = None
        self._rhs_stale = False
        self.d: Array | None = None
        """The 12-state disturbance of the prediction (None: zero)."""

    def set_disturbance(self, ds: Sequence[Array | None]) -> None:
        """Per-subsystem disturbances (None: zero) for the prediction and the target map."""
        if all(d is None for d in ds):
            self.d = None
            self._dcat = None
        else:
            dcat = np.concatenate([np.zeros(len(pos)) if d is None else d
                                   for pos, d in zip(self._dpos, ds, strict=True)])
            self.d = dcat.take(self._d12_from)
            self._dcat = dcat
        self._rhs_stale = True  # the target map's right-hand side: rebuilt when asked

    def set_full_disturbance(self, d: Array) -> None:
        """The disturbance as the 12-state vector (finite; each subsystem's part at its
        state indices): as :meth:`set_disturbance` with ``d`` split per subsystem."""
        self.d = d.copy()
        self._dcat = d.take(self._cat_from)
        self._rhs_stale = True

    def _sync_rhs(self) -> None:
        dcat = self._dcat
        if dcat is None:
            self._rhs.put(self._dpos_flat, 0.0)
        else:
            self._rhs.put(self._dpos_flat, -dcat)
        self._rhs_stale = False

    def targets(self, x_ref_now: Array) -> tuple[Array, Array] | None:
        """Paper-mode targets ``(x (12,), u (4,))`` for the current reference state (12,);
        None if a subsystem's target is outside its boxes (then the selectors run)."""
        if not self.exact:
            return None
        if self._rhs_stale:
            self._sync_rhs()
        rhs = self._rhs
        rhs.put(self._rpos, x_ref_now.take(self._out))
        z = self._M.dot(rhs)
        tol = 1e-9
        if (np.count_nonzero(np.subtract(z, self._hi) > tol)
                or np.count_nonzero(np.subtract(self._lo, z) > tol)):
            return None
        return z[:NX], z[NX:]

    def solve(self, x0: Array, xr: Array, ur: Array, d: Array | None,
              packed: Array | None = None) -> tuple[Array, str, int] | None:
        """The stacked hard QP (unconstrained optimum first): ``(U (N, 4), status,
        iterations)``, or None if it gave no usable answer (``packed``: as
        :meth:`~quadmpc.control.mpc.condensed.LinearMPC.hard_solve`)."""
        got = self.mpc.hard_solve(x0, xr, ur, d, packed)
        if got is None:
            return None
        z, status, it = got
        return z.reshape(self.mpc.N, NU), status, it

