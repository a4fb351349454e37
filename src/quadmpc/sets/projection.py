"""Vertices and projections of H-polytopes: vertex enumeration (qhull), exact projection onto
two coordinates (support-function LPs) or more (vertex enumeration), and slices at fixed
coordinates."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.spatial
from numpy.typing import NDArray

from quadmpc.constraints import Polyhedron
from quadmpc.sets.checks import as_polyhedron
from quadmpc.sets.lp import lp_max
from quadmpc.sets.operations import chebyshev_ball, remove_redundant, support

__all__ = ["polygon_vertices", "project", "project_2d", "slice_polytope", "vertices"]

Array = NDArray[np.float64]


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
    P = as_polyhedron(P)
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
    P = as_polyhedron(P)
    d = P.dim
    i, j = (int(v) for v in dims)
    if len(dims) != 2 or not (0 <= i < d and 0 <= j < d) or i == j:
        raise ValueError(f"dims must be two distinct coordinates of a {d}-D set, got {dims!r}")

    def supp(direction: Array) -> Array:
        c = np.zeros(d)
        c[i], c[j] = direction
        status, _, z = lp_max(c, P.F, P.f)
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
    P = as_polyhedron(P)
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
