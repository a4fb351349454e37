"""The Rawlings–Mayne stability assumptions as computed checks on one subsystem, and the LQR
ingredients (gain, DARE solution, Lyapunov residual) they are checked on.

Used by :func:`quadmpc.analysis.stability.certify_subsystem`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.control.lqr import dlqr
from quadmpc.sets import support

__all__ = [
    "LQRIngredients",
    "check_assumption_22",
    "check_assumption_23",
    "check_assumption_223a",
    "check_assumption_223b",
    "controllability",
    "lqr_ingredients",
]

Array = NDArray[np.float64]


def controllability(A: ArrayLike, B: ArrayLike, tol: float = 1e-9) -> dict[str, Any]:
    """Kalman rank and PBH test of ``(A, B)``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tol : float
        Rank tolerance on singular values relative to the largest one.

    Returns
    -------
    dict
        ``rank`` of ``[B, AB, …, A^{n−1}B]``, ``n``, ``controllable`` (rank = n),
        ``pbh_min_sigma`` (smallest over eigenvalues λ of the n-th singular value of
        ``[A − λI, B]``), ``pbh_controllable`` and ``stabilizable`` (PBH on ``|λ| ≥ 1``),
        and the eigenvalue moduli.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    W = np.hstack(blocks)
    s = np.linalg.svd(W, compute_uv=False)
    rank = int(np.sum(s > tol * max(1.0, s[0])))
    eig = np.linalg.eigvals(A)
    sig = []
    for lam in eig:
        M = np.hstack([A - lam * np.eye(n), B.astype(complex)])
        sig.append(float(np.linalg.svd(M, compute_uv=False)[n - 1]))
    sig_arr = np.asarray(sig)
    unstable = np.abs(eig) >= 1.0 - 1e-12
    pbh_tol = 1e-9
    return {
        "n": n,
        "rank": rank,
        "controllable": rank == n,
        "pbh_min_sigma": float(sig_arr.min()),
        "pbh_controllable": bool(np.all(sig_arr > pbh_tol)),
        "stabilizable": bool(np.all(sig_arr[unstable] > pbh_tol)) if np.any(unstable) else True,
        "eigenvalue_moduli": sorted(float(v) for v in np.abs(eig)),
    }


@dataclass(frozen=True)
class LQRIngredients:
    """LQR gain, DARE solution and the Lyapunov identity residual of one subsystem.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        ``u = K x``.
    P : ndarray, shape (n, n)
    A_K : ndarray, shape (n, n)
        ``A + B K``.
    spectral_radius : float
        Of ``A_K``.
    lyapunov_residual : float
        ``‖A_KᵀPA_K + Q + KᵀRK − P‖_max / ‖P‖_max``.
    """

    K: Array
    P: Array
    A_K: Array
    spectral_radius: float
    lyapunov_residual: float


def lqr_ingredients(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> LQRIngredients:
    """DARE/LQR with the Lyapunov identity checked (raises if ``(A, B)`` is not stabilizable)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    Q = np.asarray(Q, float)
    R = np.asarray(R, float)
    K, P = dlqr(A, B, Q, R)
    A_K = A + B @ K
    resid = A_K.T @ P @ A_K + Q + K.T @ R @ K - P
    rel = float(np.abs(resid).max() / max(1.0, np.abs(P).max()))
    rho = float(np.max(np.abs(np.linalg.eigvals(A_K))))
    return LQRIngredients(K, P, A_K, rho, rel)


def check_assumption_223a(ing: LQRIngredients, Q: Array, R: Array, Xf: Polyhedron, U: Box,
                pts: Array, verts: Array) -> dict[str, Any]:
    """Assumption 2.23(a): ``V_f(A_K x) − V_f(x) ≤ −ℓ(x, K x)`` and invariance on ``X_f``.

    Checked by the matrix inequality ``A_KᵀPA_K − P + Q + KᵀRK ⪯ 0``, at the vertices
    ``verts`` (k, n) and on the sample ``pts`` (s, n) of ``X_f``; ``A_K X_f ⊆ X_f`` and
    ``K X_f ⊆ U`` at the vertices (which implies them on all of ``X_f`` by convexity).
    """
    K, P, A_K = ing.K, ing.P, ing.A_K
    M = A_K.T @ P @ A_K - P + Q + K.T @ R @ K
    lam_M = float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())
    scale = max(1.0, float(np.abs(P).max()))

    def decrease(x: Array) -> Array:
        xp = x @ A_K.T
        u = x @ K.T
        vf = np.einsum("ij,jk,ik->i", x, P, x)
        vfp = np.einsum("ij,jk,ik->i", xp, P, xp)
        ell = np.einsum("ij,jk,ik->i", x, Q, x) + np.einsum("ij,jk,ik->i", u, R, u)
        return vfp - vf + ell  # should be <= 0

    both = np.vstack([verts, pts]) if pts.size else verts
    dec = decrease(both)
    dec_scale = np.maximum(1.0, np.einsum("ij,jk,ik->i", both, P, both))
    # invariance and input admissibility at the vertices imply them on all of X_f (convexity)
    inv_v = Xf.contains(verts @ A_K.T, tol=1e-7)
    inu_v = U.contains(verts @ K.T, tol=1e-7)
    inv_p = Xf.contains(pts @ A_K.T, tol=1e-7) if pts.size else np.ones(0, bool)
    tol = 1e-8
    passed = (lam_M <= tol * scale and bool(np.all(dec <= tol * dec_scale))
              and bool(np.all(inv_v)) and bool(np.all(inu_v)) and bool(np.all(inv_p)))
    return {
        "passed": bool(passed),
        "matrix_inequality_max_eig": lam_M,
        "matrix_inequality_tol": tol * scale,
        "vertices_checked": int(verts.shape[0]),
        "samples_checked": int(pts.shape[0]),
        "max_decrease_residual": float(dec.max()),
        "max_relative_decrease_residual": float((dec / dec_scale).max()),
        "A_K_vertices_in_Xf": int(inv_v.sum()),
        "K_vertices_in_U": int(inu_v.sum()),
        "A_K_samples_in_Xf": int(inv_p.sum()),
        "statement": "V_f(A_K x) - V_f(x) <= -l(x, Kx) on X_f, A_K X_f in X_f, K X_f in U",
    }


def check_assumption_223b(Q: Array, P: Array, K: Array, R: Array, pts: Array) -> dict[str, Any]:
    """Assumption 2.23(b): ``ℓ(x, u) ≥ λ_min(Q)|x|²`` and ``V_f(x) ≤ λ_max(P)|x|²``.

    Needs ``λ_min(Q) > 0``; both bounds are also evaluated on the points ``pts`` (s, n).
    """
    lam_q = float(np.linalg.eigvalsh(Q).min())
    lam_p = float(np.linalg.eigvalsh(P).max())
    n2 = np.sum(pts**2, axis=1)
    u = pts @ K.T
    ell = np.einsum("ij,jk,ik->i", pts, Q, pts) + np.einsum("ij,jk,ik->i", u, R, u)
    vf = np.einsum("ij,jk,ik->i", pts, P, pts)
    lower_ok = bool(np.all(ell >= lam_q * n2 - 1e-12 * (1 + n2)))
    upper_ok = bool(np.all(vf <= lam_p * n2 + 1e-12 * (1 + n2) * lam_p))
    return {
        "passed": bool(lam_q > 0 and np.isfinite(lam_p) and lower_ok and upper_ok),
        "lambda_min_Q": lam_q,
        "lambda_max_P": lam_p,
        "alpha1": f"{lam_q:.6g} |x|^2 (l(x,u) >= lambda_min(Q) |x|^2)",
        "alpha2": f"{lam_p:.6g} |x|^2 (V_f(x) <= lambda_max(P) |x|^2)",
        "samples_checked": int(pts.shape[0]),
        "lower_bound_holds_on_samples": lower_ok,
        "upper_bound_holds_on_samples": upper_ok,
    }


def check_assumption_22(A: Array, B: Array, Q: Array, R: Array, P: Array) -> dict[str, Any]:
    """Assumption 2.2: ``f(0, 0) = 0``, ``ℓ(0, 0) = 0``, ``V_f(0) = 0``, continuity."""
    n, m = B.shape
    f00 = float(np.abs(A @ np.zeros(n) + B @ np.zeros(m)).max())
    l00 = float(np.zeros(n) @ Q @ np.zeros(n) + np.zeros(m) @ R @ np.zeros(m))
    vf0 = float(np.zeros(n) @ P @ np.zeros(n))
    finite = bool(all(np.all(np.isfinite(M)) for M in (A, B, Q, R, P)))
    return {
        "passed": bool(f00 == 0.0 and l00 == 0.0 and vf0 == 0.0 and finite),
        "f_0_0": f00,
        "l_0_0": l00,
        "Vf_0": vf0,
        "continuity": "f linear, l and V_f quadratic with finite matrices" if finite
        else "non-finite matrix",
    }


def check_assumption_23(X: Box, U: Box, Xf: Polyhedron, K: Array) -> dict[str, Any]:
    """Assumption 2.3: X closed with 0, U compact with 0, ``0 ∈ X_f ⊆ X`` (and ``K X_f ⊆ U``).

    The inclusions are checked by one support LP per row of X and U (margins ≥ 0).
    """
    Xp = X.to_polyhedron()
    # X_f ⊆ X: max of each X row over X_f
    xf_margin = min(float(Xp.f[i] - support(Xf, Xp.F[i])) for i in range(Xp.F.shape[0]))
    Up = U.to_polyhedron()
    kxf_margin = min(float(Up.f[i] - support(Xf, (Up.F[i] @ K).ravel()))
                     for i in range(Up.F.shape[0]))
    x_closed = True  # finite intersection of closed half-spaces
    x_origin = bool(X.contains(np.zeros(X.dim)))
    u_bounded = bool(np.all(np.isfinite(U.lower)) and np.all(np.isfinite(U.upper)))
    u_origin = bool(U.contains(np.zeros(U.dim)))
    xf_origin = bool(Xf.contains(np.zeros(Xf.dim)))
    tol = 1e-7
    return {
        "passed": bool(x_closed and x_origin and u_bounded and u_origin and xf_origin
                       and xf_margin >= -tol and kxf_margin >= -tol),
        "X_closed": x_closed,
        "X_contains_origin": x_origin,
        "U_compact": u_bounded,
        "U_contains_origin": u_origin,
        "Xf_contains_origin": xf_origin,
        "Xf_in_X_margin": xf_margin,
        "K_Xf_in_U_margin": kxf_margin,
    }
