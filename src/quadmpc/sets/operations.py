"""Basic operations on H-polytopes ``{x : F x ≤ f}``: row normalisation, intersection,
emptiness, membership, support function, Chebyshev ball and redundancy removal.

Tolerances are absolute on row-normalised inequalities (every row of ``F`` is scaled to unit
Euclidean norm before comparison), so ``tol`` is a distance in the state space.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.sets.checks import as_polyhedron
from quadmpc.sets.lp import lp_max

__all__ = [
    "chebyshev_ball",
    "contains",
    "intersect",
    "is_empty",
    "normalize",
    "remove_redundant",
    "support",
]

Array = NDArray[np.float64]


def normalize(P: Polyhedron, zero_tol: float = 1e-12) -> Polyhedron:
    """Scale every row to unit norm and drop trivial rows ``0·x ≤ f`` with ``f ≥ 0``.

    Raises
    ------
    ValueError
        If a row reads ``0·x ≤ f`` with ``f < 0`` (the set is empty) or ``f`` is NaN.
    """
    F, f = np.asarray(P.F, float), np.asarray(P.f, float)
    norms = np.linalg.norm(F, axis=1)
    zero = norms <= zero_tol
    if np.any(zero & (f < -zero_tol)):
        raise ValueError("the polyhedron is empty: it has a row 0·x ≤ f with f < 0")
    keep = ~zero & np.isfinite(f)
    if np.any(np.isneginf(f)):
        raise ValueError("the polyhedron is empty: a right-hand side is -inf")
    return Polyhedron(F[keep] / norms[keep, None], f[keep] / norms[keep])


def intersect(*sets: Polyhedron | Box) -> Polyhedron:
    """Intersection of polyhedra/boxes of equal dimension (rows stacked, not reduced)."""
    polys = [as_polyhedron(s) for s in sets]
    if not polys:
        raise ValueError("intersect needs at least one set")
    n = polys[0].dim
    for p in polys:
        if p.dim != n:
            raise ValueError(f"cannot intersect sets of dimension {n} and {p.dim}")
    return Polyhedron(np.vstack([p.F for p in polys]), np.concatenate([p.f for p in polys]))


def is_empty(P: Polyhedron | Box) -> bool:
    """True if ``{F x ≤ f}`` has no point (one LP)."""
    P = as_polyhedron(P)
    status, _, _ = lp_max(np.zeros(P.dim), P.F, P.f)
    return status == "infeasible"


def contains(P: Polyhedron | Box, x: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
    """Membership of point(s) ``x`` (..., n) in ``P`` with tolerance ``tol``.

    Returns
    -------
    ndarray of bool, shape (...)
    """
    P = as_polyhedron(P)
    x = np.asarray(x, float)
    if x.shape[-1] != P.dim:
        raise ValueError(f"x has {x.shape[-1]} coordinates but the set has dimension {P.dim}")
    return P.contains(x, tol)


def support(P: Polyhedron, c: ArrayLike) -> float:
    """Support function ``max {c·x : x ∈ P}`` (``inf`` if unbounded, ``-inf`` if empty)."""
    return lp_max(np.asarray(c, float), P.F, P.f)[1]


def chebyshev_ball(P: Polyhedron | Box) -> tuple[Array, float]:
    """Centre and radius of the largest Euclidean ball inside ``P`` (one LP).

    Returns
    -------
    centre : ndarray, shape (n,)
    radius : float
        ``inf`` if ``P`` contains arbitrarily large balls.

    Raises
    ------
    ValueError
        If ``P`` is empty.
    """
    P = as_polyhedron(P)
    n = P.dim
    norms = np.linalg.norm(P.F, axis=1)
    # maximise r s.t. F x + ||F_i|| r ≤ f, r ≥ 0
    A = np.hstack([P.F, norms[:, None]])
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = scipy.optimize.linprog(c, A_ub=A, b_ub=P.f, bounds=[(None, None)] * n + [(0, None)],
                                 method="highs")
    if res.status == 2:
        raise ValueError("the polyhedron is empty (no Chebyshev ball)")
    if res.status == 3:
        return np.zeros(n), float("inf")
    if res.status != 0:
        raise RuntimeError(f"HiGHS LP failed: {res.message}")
    return np.asarray(res.x[:n], float), float(res.x[n])


def remove_redundant(P: Polyhedron | Box, tol: float = 1e-9) -> Polyhedron:
    """Minimal H-representation of ``P``: rows normalised, duplicates and redundant rows gone.

    A row ``i`` is redundant if ``max {F_i x : F_j x ≤ f_j, j ≠ i kept}`` is at most
    ``f_i + tol`` (one HiGHS LP per row; the row is relaxed by 1 in its own LP so that it
    stays bounded).

    Parameters
    ----------
    P : Polyhedron or Box
    tol : float
        Absolute tolerance on the normalised rows.

    Returns
    -------
    Polyhedron
        The same set, fewest rows.

    Raises
    ------
    ValueError
        If ``P`` is empty.
    """
    P = normalize(as_polyhedron(P))
    if P.F.shape[0] == 0:
        return P
    if is_empty(P):
        raise ValueError("the polyhedron is empty")
    F, f = P.F, P.f
    # drop exact duplicates (same normal): keep the tightest
    order = np.lexsort((f, *np.round(F.T, 12)[::-1]))
    F, f = F[order], f[order]
    keep_rows: list[int] = []
    for i in range(F.shape[0]):
        if keep_rows and np.allclose(F[i], F[keep_rows[-1]], atol=1e-12):
            continue  # same normal, looser or equal offset (sorted by f)
        keep_rows.append(i)
    F, f = F[keep_rows], f[keep_rows]
    keep = np.ones(F.shape[0], bool)
    for i in range(F.shape[0]):
        keep[i] = False
        rows = keep.copy()
        Fi = np.vstack([F[rows], F[i]])
        fi = np.concatenate([f[rows], [f[i] + 1.0]])
        status, val, _ = lp_max(F[i], Fi, fi)
        if status == "infeasible":  # pragma: no cover - emptiness checked above
            raise ValueError("the polyhedron is empty")
        keep[i] = not (val <= f[i] + tol)
    return Polyhedron(F[keep], f[keep])
