"""Sampling and sizing of a subsystem's region of attraction X_N (a polytope in the lifted
state-and-input space): feasibility of sampled states, bounding boxes, binomial confidence
intervals, uniform samples, and a JSON form of a polytope.

Used by :func:`quadmpc.analysis.stability.certify_subsystem`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.optimize
import scipy.stats
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Polyhedron
from quadmpc.sets import support

__all__ = ["bounding_box", "clopper_pearson", "feasible_states", "polytope_json", "sample_in"]

Array = NDArray[np.float64]


def feasible_states(H: Polyhedron, n: int, x0: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
    """Whether each ``x0`` lies in the projection of the horizon polytope (one LP each).

    Parameters
    ----------
    H : Polyhedron
        :func:`quadmpc.sets.horizon_polytope` in ``(x₀, u)``.
    n : int
        State dimension (the first ``n`` coordinates of ``H``).
    x0 : array_like, shape (k, n)
    margin : float
        Tighten every row by this amount (a positive margin certifies robust membership).

    Returns
    -------
    ndarray of bool, shape (k,)
    """
    pts = np.atleast_2d(np.asarray(x0, float))
    Fx, Fu = H.F[:, :n], H.F[:, n:]
    d = Fu.shape[1]
    out = np.zeros(pts.shape[0], bool)
    for k, x in enumerate(pts):
        res = scipy.optimize.linprog(np.zeros(d), A_ub=Fu, b_ub=H.f - Fx @ x - margin,
                                     bounds=[(None, None)] * d, method="highs")
        out[k] = res.status == 0
    return out


def bounding_box(H: Polyhedron, n: int) -> tuple[Array, Array]:
    lo, hi = np.empty(n), np.empty(n)
    for i in range(n):
        c = np.zeros(H.dim)
        c[i] = 1.0
        hi[i] = support(H, c)
        lo[i] = -support(H, -c)
    return lo, hi


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    import scipy.stats

    a = 1.0 - level
    lo = 0.0 if k == 0 else float(scipy.stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(scipy.stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def polytope_json(P: Polyhedron) -> dict[str, Any]:
    return {"A": P.F.tolist(), "b": P.f.tolist(), "facets": int(P.F.shape[0])}




def sample_in(P: Polyhedron, count: int, rng: np.random.Generator,
               max_draws: int = 200_000) -> Array:
    """Uniform samples of a bounded polytope by rejection from its bounding box."""
    lo, hi = bounding_box(P, P.dim)
    out: list[Array] = []
    drawn = 0
    while sum(len(o) for o in out) < count and drawn < max_draws:
        cand = rng.uniform(lo, hi, size=(max(4 * count, 256), P.dim))
        drawn += cand.shape[0]
        out.append(cand[P.contains(cand)])
    pts = np.vstack(out) if out else np.zeros((0, P.dim))
    return pts[:count]
