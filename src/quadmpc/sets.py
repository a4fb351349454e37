"""Polytope operations for the stability certificate and the MPC terminal set.

Every set here is an H-polytope ``{x : F x ≤ f}`` (:class:`quadmpc.constraints.Polyhedron`).
The operations are the ones the certificate of paper §IV needs:

* redundancy removal (one HiGHS LP per row), emptiness, Chebyshev centre and radius, membership;
* the one-step pre-set of an autonomous map and of a controlled map ``x⁺ = A x + B u``;
* the maximal positively invariant (MPI) set of ``x⁺ = A_K x`` inside a polytope, by the
  standard finite-determination iteration, and the MPC terminal set under the LQR law
  ``u = K x`` (:func:`terminal_set`);
* exact projection of a polytope onto two coordinates (support-function LPs), vertex
  enumeration (qhull) and the N-step backward reachable (controllable) sets that give the
  region of attraction ``X_N`` of an MPC with terminal set.

This module sits below :mod:`quadmpc.control` (it imports only numpy, scipy and
:mod:`quadmpc.constraints`) so that the MPC can use the terminal set.

Tolerances are absolute on row-normalised inequalities (every row of ``F`` is scaled to unit
Euclidean norm before comparison), so ``tol`` is a distance in the state space.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.spatial
from numpy.typing import ArrayLike, NDArray

from .constraints import Box, Polyhedron

__all__ = [
    "InvariantSetResult",
    "backward_reachable_sets",
    "chebyshev_ball",
    "contains",
    "controlled_pre_set",
    "horizon_polytope",
    "intersect",
    "is_empty",
    "maximal_invariant_set",
    "normalize",
    "polygon_vertices",
    "pre_set",
    "project",
    "project_2d",
    "remove_redundant",
    "slice_polytope",
    "support",
    "terminal_set",
    "vertices",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class InvariantSetResult:
    """Result of :func:`maximal_invariant_set` / :func:`terminal_set`.

    Attributes
    ----------
    polyhedron : Polyhedron
        ``{x : A_f x ≤ b_f}`` in minimal form (no redundant rows, rows of unit norm);
        ``polyhedron.F`` is ``A_f`` (k, n) and ``polyhedron.f`` is ``b_f`` (k,).
    iterations : int
        Number of iterations ``k`` to finite determination: the set equals
        ``{x : F A_K^j x ≤ f, j = 0..k}``.
    converged : bool
        ``False`` if ``max_iter`` was reached before finite determination (the returned set
        is then an outer approximation of the MPI set, not invariant).
    """

    polyhedron: Polyhedron
    iterations: int
    converged: bool


# --------------------------------------------------------------------------- LP helpers


_Bounds = list[tuple[float | None, float | None]]


def _split_bounds(F: Array, f: Array) -> tuple[Array, Array, _Bounds]:
    """Move rows with a single nonzero coefficient into variable bounds (faster HiGHS LPs)."""
    n = F.shape[1]
    nnz = np.count_nonzero(F, axis=1)
    single = nnz == 1
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    if np.any(single):
        rows = np.flatnonzero(single)
        cols = np.argmax(F[rows] != 0, axis=1)
        coef = F[rows, cols]
        val = f[rows] / coef
        for c, a, v in zip(cols, coef, val, strict=True):
            if a > 0:
                hi[c] = min(hi[c], v)
            else:
                lo[c] = max(lo[c], v)
    keep = ~single & (nnz > 0)
    bounds = [(None if not np.isfinite(a) else float(a), None if not np.isfinite(b) else float(b))
              for a, b in zip(lo, hi, strict=True)]
    return F[keep], f[keep], bounds


def _lp_max(c: Array, F: Array, f: Array) -> tuple[str, float, Array | None]:
    """Maximise ``c·x`` over ``{F x ≤ f}``: (status, value, argmax).

    status is ``"optimal"``, ``"unbounded"`` or ``"infeasible"``.
    """
    zero = ~np.any(F != 0, axis=1)
    if np.any(zero & (f < 0)):
        return "infeasible", -np.inf, None
    G, g, bounds = _split_bounds(F, f)
    if any(a is not None and b is not None and a > b for a, b in bounds):
        return "infeasible", -np.inf, None
    res = scipy.optimize.linprog(
        -c, A_ub=G if G.shape[0] else None, b_ub=g if G.shape[0] else None, bounds=bounds,
        method="highs",
    )
    if res.status == 0:
        return "optimal", float(-res.fun), np.asarray(res.x, float)
    if res.status == 2:
        return "infeasible", -np.inf, None
    if res.status == 3:
        return "unbounded", np.inf, None
    raise RuntimeError(f"HiGHS LP failed: {res.message}")


def _as_poly(P: Polyhedron | Box) -> Polyhedron:
    return P.to_polyhedron() if isinstance(P, Box) else P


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
    polys = [_as_poly(s) for s in sets]
    if not polys:
        raise ValueError("intersect needs at least one set")
    n = polys[0].dim
    for p in polys:
        if p.dim != n:
            raise ValueError(f"cannot intersect sets of dimension {n} and {p.dim}")
    return Polyhedron(np.vstack([p.F for p in polys]), np.concatenate([p.f for p in polys]))


def is_empty(P: Polyhedron | Box) -> bool:
    """True if ``{F x ≤ f}`` has no point (one LP)."""
    P = _as_poly(P)
    status, _, _ = _lp_max(np.zeros(P.dim), P.F, P.f)
    return status == "infeasible"


def contains(P: Polyhedron | Box, x: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
    """Membership of point(s) ``x`` (..., n) in ``P`` with tolerance ``tol``.

    Returns
    -------
    ndarray of bool, shape (...)
    """
    P = _as_poly(P)
    x = np.asarray(x, float)
    if x.shape[-1] != P.dim:
        raise ValueError(f"x has {x.shape[-1]} coordinates but the set has dimension {P.dim}")
    return P.contains(x, tol)


def support(P: Polyhedron, c: ArrayLike) -> float:
    """Support function ``max {c·x : x ∈ P}`` (``inf`` if unbounded, ``-inf`` if empty)."""
    return _lp_max(np.asarray(c, float), P.F, P.f)[1]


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
    P = _as_poly(P)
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
    P = normalize(_as_poly(P))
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
        status, val, _ = _lp_max(F[i], Fi, fi)
        if status == "infeasible":  # pragma: no cover - emptiness checked above
            raise ValueError("the polyhedron is empty")
        keep[i] = not (val <= f[i] + tol)
    return Polyhedron(F[keep], f[keep])


# --------------------------------------------------------------------------- pre-sets


def pre_set(P: Polyhedron, A: ArrayLike) -> Polyhedron:
    """Pre-set ``{x : A x ∈ P}`` of the autonomous map ``x⁺ = A x`` (rows ``F A``)."""
    A = np.asarray(A, float)
    if A.shape != (P.dim, P.dim):
        raise ValueError(f"A has shape {A.shape} but should be ({P.dim}, {P.dim})")
    return Polyhedron(P.F @ A, P.f)


def _lifted_one_step(A: Array, B: Array, target: Polyhedron, X: Polyhedron,
                     U: Polyhedron) -> Polyhedron:
    n, m = B.shape
    G = np.vstack([
        np.hstack([target.F @ A, target.F @ B]),
        np.hstack([X.F, np.zeros((X.F.shape[0], m))]),
        np.hstack([np.zeros((U.F.shape[0], n)), U.F]),
    ])
    g = np.concatenate([target.f, X.f, U.f])
    return Polyhedron(G, g)


def controlled_pre_set(A: ArrayLike, B: ArrayLike, target: Polyhedron | Box,
                       X: Polyhedron | Box, U: Polyhedron | Box) -> Polyhedron:
    """``Pre(S) ∩ X = {x ∈ X : ∃ u ∈ U, A x + B u ∈ S}`` as an H-polytope in x.

    Exact projection of the lifted polytope in ``(x, u)``: by support LPs for ``n = 2``
    (:func:`project_2d`), by vertex enumeration otherwise (:func:`project`).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    target, X : Polyhedron or Box, dimension n
    U : Polyhedron or Box, dimension m

    Returns
    -------
    Polyhedron
        Minimal form.
    """
    A, B = _check_AB(A, B)
    n = A.shape[0]
    lifted = _lifted_one_step(A, B, _as_poly(target), _as_poly(X), _as_poly(U))
    return project(lifted, list(range(n)))


def _check_AB(A: ArrayLike, B: ArrayLike) -> tuple[Array, Array]:
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A has shape {A.shape} but should be (n, n)")
    if B.ndim == 1:
        B = B[:, None]
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise ValueError(f"B has shape {B.shape} but should be ({A.shape[0]}, m)")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("A and B must be finite")
    return A, B


# --------------------------------------------------------------------------- MPI set


def maximal_invariant_set(A_K: ArrayLike, F: ArrayLike, f: ArrayLike, max_iter: int = 200,
                          tol: float = 1e-9) -> InvariantSetResult:
    """Maximal positively invariant set of ``x⁺ = A_K x`` inside ``{x : F x ≤ f}``.

    The standard iteration (Gilbert & Tan 1991): ``Ω₀ = {F x ≤ f}``,
    ``Ω_{k+1} = Ω_k ∩ {F A_K^{k+1} x ≤ f}``, stopping at the first ``k`` for which every
    new row is redundant on ``Ω_k`` (one LP per new row); then ``Ω_k`` is the MPI set
    (finite determination). Redundant rows are dropped as they are found and the result is
    reduced to minimal form.

    Parameters
    ----------
    A_K : array_like, shape (n, n)
        Closed-loop matrix; must be Schur stable (spectral radius < 1), which together with
        the origin in the interior of the constraint set guarantees finite determination
        when the set is bounded.
    F : array_like, shape (k, n)
    f : array_like, shape (k,)
        Constraint set ``{F x ≤ f}``; ``f > 0`` (origin in the interior) is required.
    max_iter : int
        Iteration cap.
    tol : float
        Redundancy tolerance on normalised rows.

    Returns
    -------
    InvariantSetResult

    Raises
    ------
    ValueError
        Wrong shapes, ``A_K`` not Schur stable, an empty constraint set, or a constraint set
        whose interior does not contain the origin.
    """
    A_K = np.asarray(A_K, float)
    if A_K.ndim != 2 or A_K.shape[0] != A_K.shape[1]:
        raise ValueError(f"A_K has shape {A_K.shape} but should be (n, n)")
    if not np.all(np.isfinite(A_K)):
        raise ValueError("A_K must be finite")
    n = A_K.shape[0]
    F = np.atleast_2d(np.asarray(F, float))
    f = np.asarray(f, float).reshape(-1)
    if F.shape[1] != n:
        raise ValueError(f"F has shape {F.shape} but should be (k, {n})")
    if F.shape[0] != f.size:
        raise ValueError(f"F has {F.shape[0]} rows but f has {f.size} entries")
    if not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise ValueError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    rho = float(np.max(np.abs(np.linalg.eigvals(A_K)))) if n else 0.0
    if rho >= 1.0:
        raise ValueError(
            f"A_K is not Schur stable (spectral radius {rho:.6g} >= 1): the MPI set is not "
            "finitely determined; is (A, B) stabilizable and K a stabilizing gain?"
        )
    base = normalize(Polyhedron(F, f))
    if base.F.shape[0] and is_empty(base):
        raise ValueError("the constraint set {x : F x <= f} is empty")
    if np.any(base.f <= 0):
        bad = np.flatnonzero(base.f <= 0)
        raise ValueError(
            "the constraint set must contain the origin in its interior (f > 0), but rows "
            f"{bad.tolist()} have f <= 0"
        )
    cur_F, cur_f = base.F, base.f
    rows_F, rows_f = base.F, base.f  # F A_K^k (normalised), propagated
    # bounding box of Ω₀ (contains every Ω_k): rows whose maximum over it is below their
    # offset are redundant without an LP
    box_lo, box_hi = _box_of(base)
    k = 0
    converged = False
    while k < max_iter:
        nxt = rows_F @ A_K
        nrm = np.linalg.norm(nxt, axis=1)
        # rows that became (numerically) zero are trivially satisfied: 0 <= f, f > 0
        live = nrm > 1e-14
        nxt_F = nxt[live] / nrm[live, None]
        nxt_f = rows_f[live] / nrm[live]
        new_F: list[Array] = []
        new_f: list[float] = []
        with np.errstate(invalid="ignore"):
            contrib = np.where(nxt_F > 0, nxt_F * box_hi, np.where(nxt_F < 0, nxt_F * box_lo, 0.0))
        box_max = contrib.sum(axis=1)
        for i in range(nxt_F.shape[0]):
            if np.isfinite(box_max[i]) and box_max[i] <= nxt_f[i] + tol:
                continue
            status, val, _ = _lp_max(nxt_F[i], cur_F, cur_f)
            if status == "unbounded" or val > nxt_f[i] + tol:
                new_F.append(nxt_F[i])
                new_f.append(float(nxt_f[i]))
        k += 1
        if not new_F:
            converged = True
            k -= 1  # Ω_{k-1} already equalled Ω_k
            break
        cur_F = np.vstack([cur_F, np.asarray(new_F)])
        cur_f = np.concatenate([cur_f, np.asarray(new_f)])
        rows_F, rows_f = nxt_F, nxt_f
    poly = remove_redundant(Polyhedron(cur_F, cur_f), tol)
    return InvariantSetResult(poly, int(k), converged)


def _box_of(P: Polyhedron) -> tuple[Array, Array]:
    """Bounding box of ``P`` (2n LPs); ``±inf`` where unbounded."""
    n = P.dim
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    for i in range(n):
        c = np.zeros(n)
        c[i] = 1.0
        hi[i] = _lp_max(c, P.F, P.f)[1]
        lo[i] = -_lp_max(-c, P.F, P.f)[1]
    return lo, hi


def terminal_set(A: ArrayLike, B: ArrayLike, K: ArrayLike, state_box: Box | Polyhedron,
                 input_box: Box | Polyhedron, max_iter: int = 200) -> InvariantSetResult:
    """MPC terminal set: the MPI set of ``x⁺ = (A + B K) x`` inside ``{x ∈ X, K x ∈ U}``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    K : array_like, shape (m, n)
        Gain with the quadmpc convention ``u = K x`` (:func:`quadmpc.control.lqr.dlqr`).
    state_box : Box or Polyhedron, dimension n
        State constraint set X (deviation coordinates).
    input_box : Box or Polyhedron, dimension m
        Input constraint set U (deviation input).
    max_iter : int

    Returns
    -------
    InvariantSetResult
        ``polyhedron`` is X_f = ``{x : A_f x ≤ b_f}``, positively invariant under the LQR law
        with ``X_f ⊆ X`` and ``K X_f ⊆ U``.

    Raises
    ------
    ValueError
        Shapes, an unstable ``A + B K`` (e.g. an unstabilizable pair), empty constraint sets
        or constraint sets whose interior misses the origin.
    """
    A, B = _check_AB(A, B)
    n, m = B.shape
    K = np.atleast_2d(np.asarray(K, float))
    if K.shape != (m, n):
        raise ValueError(f"K has shape {K.shape} but should be ({m}, {n}) (u = K x)")
    X = _as_poly(state_box)
    U = _as_poly(input_box)
    if X.dim != n:
        raise ValueError(f"state_box has dimension {X.dim} but the system has {n} states")
    if U.dim != m:
        raise ValueError(f"input_box has dimension {U.dim} but the system has {m} inputs")
    for name, S in (("state", X), ("input", U)):
        if S.F.shape[0] and is_empty(S):
            raise ValueError(f"the {name} constraint set is empty")
        if np.any(normalize(S).f <= 0):
            raise ValueError(f"the {name} constraint set must contain the origin in its interior")
    F = np.vstack([X.F, U.F @ K])
    f = np.concatenate([X.f, U.f])
    return maximal_invariant_set(A + B @ K, F, f, max_iter=max_iter)


# --------------------------------------------------------------------------- projection


def polygon_vertices(P: Polyhedron, tol: float = 1e-9) -> Array:
    """Vertices (k, 2) of a bounded 2-D polytope, counter-clockwise.

    Raises
    ------
    ValueError
        If ``P`` is not 2-D, is empty or is unbounded.
    """
    if P.dim != 2:
        raise ValueError(f"polygon_vertices needs a 2-D set, got dimension {P.dim}")
    return vertices(P, tol)


def vertices(P: Polyhedron, tol: float = 1e-9) -> Array:
    """Vertices (k, n) of a bounded, full-dimensional polytope (qhull halfspace intersection).

    In 2-D they are returned counter-clockwise.
    """
    P = _as_poly(P)
    centre, radius = chebyshev_ball(P)
    if not np.isfinite(radius):
        raise ValueError("the polyhedron is unbounded: it has no finite vertex set")
    n = P.dim
    if radius <= tol:
        raise ValueError("the polyhedron is not full-dimensional (Chebyshev radius ~ 0)")
    hs = np.hstack([P.F, -P.f[:, None]])
    V = scipy.spatial.HalfspaceIntersection(hs, centre).intersections
    V = V[np.all(np.isfinite(V), axis=1)]
    # merge duplicates
    V = _unique_rows(V, 1e-9 * max(1.0, float(np.abs(V).max())))
    if np.any(np.abs(V) > 1e12):
        raise ValueError("the polyhedron is unbounded: it has no finite vertex set")
    if n == 2:
        c = V.mean(axis=0)
        V = V[np.argsort(np.arctan2(V[:, 1] - c[1], V[:, 0] - c[0]))]
    return V


def _unique_rows(V: Array, tol: float) -> Array:
    if V.shape[0] == 0:
        return V
    keep: list[int] = []
    for i in range(V.shape[0]):
        if not keep or np.min(np.max(np.abs(V[keep] - V[i]), axis=1)) > tol:
            keep.append(i)
    return V[keep]


def project_2d(P: Polyhedron, dims: Sequence[int] = (0, 1), tol: float = 1e-9,
               max_lp: int = 2000) -> Polyhedron:
    """Exact projection of a bounded polytope onto two of its coordinates.

    Support-function algorithm: start from the support points in eight directions, then for
    every edge of the current polygon solve one LP in its outward normal direction; if the
    support value exceeds the edge's offset the LP's point becomes a new vertex, otherwise the
    edge is a facet of the projection. The number of LPs is (vertices + facets) of the
    projection plus 8.

    Parameters
    ----------
    P : Polyhedron, dimension d ≥ 2
    dims : 2 ints
        Coordinates kept.
    tol : float
        Absolute tolerance on the support values.
    max_lp : int
        Safety cap on the LP count.

    Returns
    -------
    Polyhedron
        2-D, minimal form, rows of unit norm, counter-clockwise facet order.

    Raises
    ------
    ValueError
        If ``P`` is empty, unbounded in the projected coordinates, or projects to a set with
        empty interior.
    """
    P = _as_poly(P)
    d = P.dim
    i, j = (int(v) for v in dims)
    if len(dims) != 2 or not (0 <= i < d and 0 <= j < d) or i == j:
        raise ValueError(f"dims must be two distinct coordinates of a {d}-D set, got {dims!r}")

    def supp(direction: Array) -> Array:
        c = np.zeros(d)
        c[i], c[j] = direction
        status, _, z = _lp_max(c, P.F, P.f)
        if status == "infeasible":
            raise ValueError("cannot project an empty polyhedron")
        if status == "unbounded" or z is None:
            raise ValueError("the polyhedron is unbounded in the projected coordinates")
        return np.array([z[i], z[j]])

    angles = np.arange(8) * np.pi / 4
    pts = np.array([supp(np.array([np.cos(a), np.sin(a)])) for a in angles])
    lps = 8
    V = _ccw_hull(pts, tol)
    if V.shape[0] < 3:
        raise ValueError("the projection has empty interior (it is a point or a segment)")
    done = np.zeros(V.shape[0], bool)  # done[k]: edge V[k] -> V[k+1] is a facet
    while not np.all(done):
        k = int(np.flatnonzero(~done)[0])
        a, b = V[k], V[(k + 1) % V.shape[0]]
        e = b - a
        nrm = np.array([e[1], -e[0]]) / np.linalg.norm(e)  # outward for CCW order
        p = supp(nrm)
        lps += 1
        if lps > max_lp:
            raise RuntimeError(f"project_2d needed more than {max_lp} LPs")
        if nrm @ p > nrm @ a + tol:
            V = np.insert(V, k + 1, p, axis=0)
            done = np.insert(done, k + 1, False)
            done[k] = False
        else:
            done[k] = True
    # facets from edges
    Fs, fs = [], []
    for k in range(V.shape[0]):
        a, b = V[k], V[(k + 1) % V.shape[0]]
        e = b - a
        nrm = np.array([e[1], -e[0]]) / np.linalg.norm(e)
        Fs.append(nrm)
        fs.append(float(nrm @ a))
    return _merge_collinear(np.asarray(Fs), np.asarray(fs))


def _ccw_hull(pts: Array, tol: float) -> Array:
    pts = _unique_rows(pts, tol)
    if pts.shape[0] < 3:
        return pts
    try:
        hull = scipy.spatial.ConvexHull(pts)
    except scipy.spatial.QhullError:
        return pts[:2]
    V = pts[hull.vertices]  # counter-clockwise in 2-D
    return V


def _merge_collinear(F: Array, f: Array) -> Polyhedron:
    keep = [0]
    for k in range(1, F.shape[0]):
        if np.allclose(F[k], F[keep[-1]], atol=1e-9):
            f[keep[-1]] = max(f[keep[-1]], f[k])
        else:
            keep.append(k)
    if len(keep) > 1 and np.allclose(F[keep[-1]], F[keep[0]], atol=1e-9):
        f[keep[0]] = max(f[keep[0]], f[keep[-1]])
        keep.pop()
    return Polyhedron(F[keep], f[keep])


def project(P: Polyhedron, dims: Sequence[int], tol: float = 1e-9) -> Polyhedron:
    """Exact projection of a bounded polytope onto the coordinates ``dims``.

    Two coordinates: :func:`project_2d` (LPs only). More: vertex enumeration of ``P``
    (qhull), projection of the vertices and the facets of their convex hull (coplanar
    triangles merged) — exact, but its cost grows quickly with the dimension and the number
    of facets (the reason the paper's region of attraction "did not work well for high
    dimensional states").

    Returns
    -------
    Polyhedron
        Minimal form up to numerically near-coplanar facets (each row is a supporting
        hyperplane of a facet of the projection).
    """
    P = _as_poly(P)
    dims = [int(v) for v in dims]
    if len(dims) == 2:
        return project_2d(P, dims, tol)
    if len(dims) == 1:
        c = np.zeros(P.dim)
        c[dims[0]] = 1.0
        hi, lo = support(P, c), -support(P, -c)
        return Polyhedron(np.array([[1.0], [-1.0]]), np.array([hi, -lo]))
    if sorted(dims) == list(range(P.dim)):
        return remove_redundant(Polyhedron(P.F[:, dims], P.f), tol)
    V = vertices(P, tol)[:, dims]
    hull = scipy.spatial.ConvexHull(V)
    eq = hull.equations  # a·x + b ≤ 0, unit normals; triangulated, so coplanar repeats
    eq = _unique_rows(eq, 1e-9)
    return Polyhedron(eq[:, :-1], -eq[:, -1])


def slice_polytope(P: Polyhedron, fixed: dict[int, float]) -> tuple[Polyhedron, list[int]]:
    """Fix some coordinates of ``P``: ``{z_free : (z_free, z_fixed) ∈ P}``.

    Parameters
    ----------
    P : Polyhedron, dimension d
    fixed : dict
        ``{coordinate index: value}``.

    Returns
    -------
    Polyhedron
        In the remaining coordinates (in increasing index order).
    list of int
        The remaining coordinate indices of ``P``.
    """
    idx_fixed = sorted(int(k) for k in fixed)
    if any(k < 0 or k >= P.dim for k in idx_fixed):
        raise ValueError(f"fixed coordinates {idx_fixed} out of range for dimension {P.dim}")
    free = [k for k in range(P.dim) if k not in fixed]
    vals = np.array([float(fixed[k]) for k in idx_fixed])
    f = P.f - (P.F[:, idx_fixed] @ vals if idx_fixed else 0.0)
    return Polyhedron(P.F[:, free], f), free


# --------------------------------------------------------------------------- horizon sets


def horizon_polytope(A: ArrayLike, B: ArrayLike, X: Polyhedron | Box, U: Polyhedron | Box,
                     terminal: Polyhedron | Box, N: int) -> Polyhedron:
    """Feasible set of the MPC constraints in ``z = (x₀, u₀, …, u_{N−1})``.

    ``x_k ∈ X`` for ``k = 0..N−1``, ``u_k ∈ U`` for ``k = 0..N−1``, ``x_N ∈ X_f`` with
    ``x_{k+1} = A x_k + B u_k``. Its projection on ``x₀`` is the region of attraction ``X_N``.

    Parameters
    ----------
    A : (n, n), B : (n, m)
    X, terminal : sets of dimension n
    U : set of dimension m
    N : int, horizon ≥ 1

    Returns
    -------
    Polyhedron
        Dimension ``n + N m``.
    """
    A, B = _check_AB(A, B)
    if not isinstance(N, int | np.integer) or N < 1:
        raise ValueError(f"N must be an integer horizon >= 1, got {N!r}")
    n, m = B.shape
    X, U, T = _as_poly(X), _as_poly(U), _as_poly(terminal)
    d = n + N * m
    # x_k = Phi_k z with Phi_k (n, d)
    Phi = np.zeros((n, d))
    Phi[:, :n] = np.eye(n)
    rows_F: list[Array] = []
    rows_f: list[Array] = []
    for k in range(N):
        rows_F.append(X.F @ Phi)
        rows_f.append(X.f)
        Su = np.zeros((U.F.shape[0], d))
        Su[:, n + k * m: n + (k + 1) * m] = U.F
        rows_F.append(Su)
        rows_f.append(U.f)
        Sel = np.zeros((m, d))
        Sel[:, n + k * m: n + (k + 1) * m] = np.eye(m)
        Phi = A @ Phi + B @ Sel
    rows_F.append(T.F @ Phi)
    rows_f.append(T.f)
    return Polyhedron(np.vstack(rows_F), np.concatenate(rows_f))


def backward_reachable_sets(A: ArrayLike, B: ArrayLike, X: Polyhedron | Box,
                            U: Polyhedron | Box, target: Polyhedron | Box,
                            N: int, tol: float = 1e-9) -> list[Polyhedron]:
    """N-step controllable sets ``K_0 = target``, ``K_{j+1} = Pre(K_j) ∩ X``.

    ``K_N`` is the region of attraction ``X_N`` of the MPC with horizon N, state set X, input
    set U and terminal set ``target`` (``target ⊆ X``). Each step is an exact projection
    (:func:`controlled_pre_set`); cheap for ``n = 2``.

    Returns
    -------
    list of Polyhedron
        ``[K_0, K_1, …, K_N]``, each in minimal form.
    """
    A, B = _check_AB(A, B)
    if not isinstance(N, int | np.integer) or N < 0:
        raise ValueError(f"N must be a non-negative integer, got {N!r}")
    Xp, Up = _as_poly(X), _as_poly(U)
    sets = [remove_redundant(target, tol)]
    for _ in range(N):
        sets.append(controlled_pre_set(A, B, sets[-1], Xp, Up))
    return sets
