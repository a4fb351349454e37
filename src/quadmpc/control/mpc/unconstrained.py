"""The unconstrained optimum of a condensed MPC QP and its feasibility test, in one pass.

``U* = −H⁻¹ f`` is the optimum of the strictly convex QP whenever it satisfies every bound
and row. Both ``U*`` and the state rows are affine maps of the step's data, evaluated as two
matrix–vector products (:meth:`UnconstrainedCheck.fused`):

* ``U* = K [x0; d; targets]`` with ``K = −H⁻¹ [F_x, F_d, F_targets]`` (built once per target
  layout: packed ``(N+1, n+m)`` targets, per-stage targets or constant targets);
* ``r = [Γ_sel, Φ_sel, Λ_sel] [U*; x0; d]``, the bounded state rows.

The test stacks ``v = [U*; x0; d; r; T U*; −U*; −x0; −d; −r]`` (terminal rows ``T U*``) and
compares it with ``[u_hi; ∞; ∞; x_hi; t_hi; −u_lo; ∞; ∞; −x_lo]`` at this step's heading-frame
box scale: one comparison and one reduction, in preallocated buffers. The comparisons are
those of the bounds themselves (``−z ≤ −lo`` ⇔ ``z ≥ lo``), so the verdict is exactly that of
checking each bound; ``x0`` and ``d`` meet only infinite bounds (they are in ``v`` so that
``[U*; x0; d]`` is one contiguous vector).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from quadmpc.constraints import Box
from quadmpc.control.mpc.condense import Condensed

__all__ = ["LAYOUTS", "UnconstrainedCheck"]

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]

LAYOUTS = ("packed", "stage", "const")
"""Target layouts of :meth:`UnconstrainedCheck.fused`: ``"packed"`` one (N+1, n+m) array whose
first n columns are the state targets and last m the input targets (the last row's inputs
unused); ``"stage"`` state targets (N+1, n) and input targets (N, m); ``"const"`` (n,), (m,)."""


class UnconstrainedCheck:
    """Buffers, maps and bounds of the unconstrained shortcut of one condensed QP.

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
        m = input_box.dim
        n = cd.F_x.shape[1]
        nU = N * m
        nb = cd.G_sel.shape[0]
        nt = cd.A_hard.shape[0] - nb
        self.cd, self.N, self.n, self.m = cd, N, n, m
        npos = nU + 2 * n + nb  # [z, x0, d, r]
        self.v = np.zeros(2 * npos + nt)
        v = self.v
        self._z = v[:nU]
        self._w = v[:nU + 2 * n]  # [z, x0, d]: the input of the state-row product
        self._x0d = v[nU:nU + 2 * n]
        self._d = v[nU + n:nU + 2 * n]
        self._r = v[nU + 2 * n:npos]
        self._t = v[npos:npos + nt]
        self._pos, self._neg = v[:npos], v[npos + nt:]
        inf2 = np.full(2 * n, np.inf)
        self._hl0 = np.concatenate([np.tile(input_box.upper, N), inf2, cd.x_hi_sel,
                                    np.full(nt, np.inf), -np.tile(input_box.lower, N), inf2,
                                    -cd.x_lo_sel])
        self._hl = self._hl0.copy()
        self._hl_t = self._hl[npos:npos + nt]
        self._ok = np.zeros(v.size, dtype=bool)
        self._T = cd.A_hard[nb:]
        mx, mu = np.zeros(v.size, dtype=bool), np.zeros(v.size, dtype=bool)
        r0, n0 = nU + 2 * n, npos + nt
        if heading_rows is not None and heading_rows.size:
            hx = np.zeros(nb, dtype=bool)
            hx[heading_rows] = True
            mx[r0:npos], mx[v.size - nb:] = hx, hx
        if heading_inputs is not None and heading_inputs.size:
            hu = np.zeros(nU, dtype=bool)
            hu[heading_inputs] = True
            mu[:nU], mu[n0:n0 + nU] = hu, hu
        self._scaled = bool(mx.any() or mu.any())
        self._pick = mx.astype(np.intp) + 2 * mu.astype(np.intp)  # 0: 1, 1: κ_x, 2: κ_u
        self._k = np.ones(3)
        self._scale = np.ones(v.size)
        self._kappa = (1.0, 1.0)
        self._maps: dict[str, tuple[Array, Array, tuple[Array, ...]]] = {}
        self._GP: Array | None = None
        self._d_set = False  # the d segment holds a disturbance (else zeros)

    @property
    def last_optimum(self) -> Array:
        """The ``U*`` (N m,) of the last :meth:`fused` call, feasible or not (a buffer,
        overwritten by the next call)."""
        return self._z

    def bounds(self, kappa: tuple[float, float]) -> Array:
        """The stacked bounds at box scale ``kappa`` (recomputed only when it changes)."""
        if kappa != self._kappa and self._scaled:
            kv = self._k
            kv[1], kv[2] = kappa
            kv.take(self._pick, out=self._scale)
            np.multiply(self._hl0, self._scale, out=self._hl)
            self._kappa = kappa
        return self._hl

    def _verdict(self, hl: Array, term_hi: Array | None) -> Array | None:
        z = self._z
        if term_hi is not None:
            self._T.dot(z, out=self._t)
            self._hl_t[:] = term_hi
        np.negative(self._pos, out=self._neg)
        if np.count_nonzero(np.less_equal(self.v, hl, out=self._ok)) == self._ok.size:
            return z.copy()
        return None

    # ------------------------------------------------------------------ fused maps
    def prepare(self, layouts: tuple[str, ...] = (), like: UnconstrainedCheck | None = None
                ) -> None:
        """Build the maps of these layouts now (so that no step pays for them; any other is
        built on first use), after taking those of ``like``, a check of the same condensed
        problem."""
        if like is not None and like.cd is self.cd:
            self._maps, self._GP = like._maps, like._GP
        for layout in layouts:
            self._map(layout)
        if layouts:
            self._rows()

    def rows(self) -> Array:
        """``[Γ_sel, Φ_sel, Λ_sel]`` (nb, N m + 2 n), built once (do not modify)."""
        return self._rows()

    def _rows(self) -> Array:
        """:meth:`rows`."""
        GP = self._GP
        if GP is None:
            cd = self.cd
            GP = self._GP = np.ascontiguousarray(np.hstack([cd.G_sel, cd.Phi_sel,
                                                            cd.Lam_sel]))
        return GP

    def _map(self, layout: str) -> tuple[Array, Array, tuple[Array, ...]]:
        """``(K, buffer, views)`` of a target layout: ``U* = K buffer``, ``buffer = [x0; d;
        targets]``; ``views`` are the buffer's segments ``([x0; d], x0, d, *targets)`` (the
        step writes into them: cheaper than a concatenation)."""
        got = self._maps.get(layout)
        if got is None:
            cd, N, n, m = self.cd, self.N, self.n, self.m
            if layout == "packed":
                nU = N * m
                sizes = [(N + 1) * (n + m)]
                Ft = np.zeros((nU, N + 1, n + m))
                Ft[:, 1:, :n] = cd.F_xr.reshape(nU, N, n)
                Ft[:, :-1, n:] = cd.F_ur.reshape(nU, N, m)
                F_t = Ft.reshape(nU, -1)
            elif layout == "stage":
                F_t = np.hstack([cd.F_xr, cd.F_ur])
                sizes = [cd.F_xr.shape[1], cd.F_ur.shape[1]]
            elif layout == "const":
                F_t = np.hstack([cd.F_xc, cd.F_uc])
                sizes = [n, m]
            else:
                raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
            K = np.ascontiguousarray(cd.neg_Hinv @ np.hstack([cd.F_x, cd.F_d, F_t]))
            buf = np.zeros(K.shape[1])
            ends = np.cumsum([n, n, *sizes]).tolist()
            segs = [buf[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]
            got = (K, buf, (buf[:2 * n], *segs))
            self._maps[layout] = got
        return got

    def fused(self, x0: Array, d: Array | None, targets: tuple[Array, ...], layout: str,
              term_hi: Array | None, kappa: tuple[float, float]) -> Array | None:
        """``U*`` from the step's data and its test against every bound and row (see the module
        docstring).

        Parameters
        ----------
        x0 : ndarray, shape (n,)
        d : ndarray, shape (n,) or None
            Disturbance (None: zero).
        targets : tuple of 1-D arrays
            The targets flattened in ``layout`` order: ``(packed.ravel(),)``,
            ``(x_ref[1:].ravel(), u_ref.ravel())`` or ``(x_ref, u_ref)``.
        layout : {"packed", "stage", "const"}
        term_hi : ndarray or None
            Terminal rows' upper bounds (None without a terminal set).
        kappa : tuple of float
            This step's box scale.

        Returns
        -------
        ndarray, shape (N m,) or None
            ``U*`` (a new array) if it satisfies every bound and row, else None.
        """
        hl = self.bounds(kappa)
        K, buf, (head, bx, bd, *bt) = self._map(layout)
        if d is None:
            if self._d_set:
                self._d[:] = 0.0
                self._d_set = False
            dz = self._d
        else:
            dz = d
        bx[...] = x0  # buf = [x0; d; targets], segment by segment
        bd[...] = dz
        bt[0][...] = targets[0]
        if len(bt) > 1:
            bt[1][...] = targets[1]
        K.dot(buf, out=self._z)
        self._x0d[...] = head
        self._d_set = d is not None
        self._rows().dot(self._w, out=self._r)
        return self._verdict(hl, term_hi)

    def step_optimum(self, x0: Array, xr: Array, ur: Array, d: Array | None,
                     packed: Array | None, term_hi: Array | None,
                     kappa: tuple[float, float]) -> Array | None:
        """:meth:`fused` for a step's targets ``xr`` ((N+1, n) or (n,)), ``ur`` ((N, m) or
        (m,)), read through ``packed`` (N+1, n+m) when given (their common array)."""
        if packed is not None:
            return self.fused(x0, d, (packed.reshape(-1),), "packed", term_hi, kappa)
        if xr.ndim == 2:
            return self.fused(x0, d, (xr[1:].reshape(-1), ur.reshape(-1)), "stage", term_hi,
                              kappa)
        return self.fused(x0, d, (xr, ur), "const", term_hi, kappa)
