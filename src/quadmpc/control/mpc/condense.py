"""Condensing: the MPC problem with the states eliminated, built once.

With ``U = [u_0 … u_{N−1}]`` the predicted states are ``X = Φ x0 + Γ U + Λ d``. The QP's
data split into parts fixed at construction (Hessians, constraint matrices) and parts that
are **affine maps** of this step's data ``(x0, x_ref, u_ref, d)``:

* linear term ``f = F_x x0 + F_xr vec(x_ref[1:]) + F_ur vec(u_ref) + F_d d``
  (constant targets: ``F_xc x_ref + F_uc u_ref``);
* state rows ``x_sel = Φ_sel x0 + Λ_sel d + Γ_sel U`` (the coordinates with a finite bound);
* the unconstrained optimum ``U* = −H⁻¹ f``.

Decision vectors: hard QP ``z = U`` (state bounds as two-sided rows); soft QP
``z = [U, s_1 … s_N]`` with rows ``Γ_sel U − s ≤ hi − x_free``, ``−Γ_sel U − s ≤ x_free −
lo`` and the terminal rows ``A_f Γ_N U − s_N ≤ b_f + A_f (x_ref,N − x_free,N)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from quadmpc.constraints import Box, Polyhedron

__all__ = ["Condensed", "condense"]

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass
class Condensed:
    """The condensed matrices (see the module docstring); built by :func:`condense`."""

    Phi: Array
    Gam: Array
    Lam: Array
    F_x: Array
    F_xr: Array
    F_ur: Array
    F_d: Array
    F_xc: Array
    F_uc: Array
    H_u: Array
    neg_Hinv: Array
    sel: IntArray
    Phi_sel: Array
    Lam_sel: Array
    G_sel: Array
    x_lo_sel: Array
    x_hi_sel: Array
    A_hard: Array
    term_F: Array | None
    term_f: Array | None
    term_G: Array
    H_soft: Array
    A_soft: Array
    fin_hi: NDArray[np.bool_]
    fin_lo: NDArray[np.bool_]
    n_soft: int


def condense(A: Array, B: Array, N: int, Q: Array, R: Array, P_term: Array,
             state_box: Box, input_box: Box, terminal_set: Polyhedron | None,
             soft_quadratic: float) -> Condensed:
    """Condense the problem (``P_term``: terminal weight, zero for ``terminal="none"``)."""
    n, m = A.shape[0], B.shape[1]
    Apow = [np.eye(n)]
    for _ in range(N):
        Apow.append(A @ Apow[-1])
    Phi = np.vstack(Apow[1:])
    Gam = np.zeros((N * n, N * m))
    Lam = np.zeros((N * n, n))
    acc = np.zeros((n, n))
    for k in range(1, N + 1):
        acc = acc + Apow[k - 1]
        Lam[(k - 1) * n:k * n] = acc
        for j in range(k):
            Gam[(k - 1) * n:k * n, j * m:(j + 1) * m] = Apow[k - 1 - j] @ B
    Qbar = np.zeros((N * n, N * n))
    for k in range(N - 1):
        Qbar[k * n:(k + 1) * n, k * n:(k + 1) * n] = Q
    Qbar[(N - 1) * n:, (N - 1) * n:] = P_term
    Rbar = np.kron(np.eye(N), R)
    H_u = 2.0 * (Gam.T @ Qbar @ Gam + Rbar)
    H_u = 0.5 * (H_u + H_u.T)
    GQ2 = 2.0 * Gam.T @ Qbar  # f = GQ2 (free − X_ref) − 2 R̄ U_ref
    R2: Array = 2.0 * np.asarray(Rbar, float)
    nU = N * m
    lo, hi = state_box.lower, state_box.upper
    bounded = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
    sel = np.array([k * n + i for k in range(N) for i in bounded], dtype=np.intp)
    G_sel = Gam[sel]
    term_G = Gam[(N - 1) * n:]
    Af = (terminal_set.F @ term_G if terminal_set is not None else np.zeros((0, nU)))
    A_hard = np.vstack([G_sel, Af])
    x_hi_sel = np.tile(hi, N)[sel]
    x_lo_sel = np.tile(lo, N)[sel]
    fin_hi, fin_lo = np.isfinite(x_hi_sel), np.isfinite(x_lo_sel)
    stage = sel // n
    A_rows = np.vstack([G_sel[fin_hi], -G_sel[fin_lo], Af])
    stages = np.concatenate([stage[fin_hi], stage[fin_lo], np.full(Af.shape[0], N - 1)])
    n_rows = A_rows.shape[0]
    n_soft = N if n_rows else 0
    As = np.zeros((n_rows, n_soft))
    if n_rows:
        As[np.arange(n_rows), stages.astype(np.intp)] = -1.0
    H_soft = np.zeros((nU + n_soft, nU + n_soft))
    H_soft[:nU, :nU] = H_u
    if n_soft:
        H_soft[nU:, nU:] = soft_quadratic * np.eye(N)
    tile_x = np.tile(np.eye(n), (N, 1))
    tile_u = np.tile(np.eye(m), (N, 1))
    return Condensed(
        Phi=Phi, Gam=Gam, Lam=Lam, F_x=GQ2 @ Phi, F_xr=-GQ2, F_ur=-R2, F_d=GQ2 @ Lam,
        F_xc=-GQ2 @ tile_x, F_uc=-R2 @ tile_u, H_u=H_u, neg_Hinv=-np.linalg.inv(H_u),
        sel=sel, Phi_sel=Phi[sel], Lam_sel=Lam[sel], G_sel=G_sel, x_lo_sel=x_lo_sel,
        x_hi_sel=x_hi_sel, A_hard=A_hard,
        term_F=None if terminal_set is None else terminal_set.F,
        term_f=None if terminal_set is None else terminal_set.f, term_G=term_G,
        H_soft=H_soft, A_soft=np.hstack([A_rows, As]), fin_hi=fin_hi, fin_lo=fin_lo,
        n_soft=n_soft)
