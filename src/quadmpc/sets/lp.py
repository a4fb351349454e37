"""Linear programs over H-polytopes ``{x : F x ≤ f}`` (HiGHS through
:func:`scipy.optimize.linprog`): the one LP every set operation is built on."""

from __future__ import annotations

from typing import Literal

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

__all__ = ["LPStatus", "lp_max"]

Array = NDArray[np.float64]
LPStatus = Literal["optimal", "unbounded", "infeasible"]
"""Outcome of :func:`lp_max`."""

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


def lp_max(c: Array, F: Array, f: Array) -> tuple[LPStatus, float, Array | None]:
    """Maximise ``c·x`` over ``{x : F x ≤ f}``.

    Rows with a single nonzero coefficient are passed to HiGHS as variable bounds.

    Parameters
    ----------
    c : ndarray, shape (n,)
    F : ndarray, shape (k, n)
    f : ndarray, shape (k,)

    Returns
    -------
    status : {"optimal", "unbounded", "infeasible"}
    value : float
        The maximum; ``inf`` if unbounded, ``-inf`` if infeasible.
    argmax : ndarray, shape (n,), or None
        A maximiser (``None`` unless optimal).

    Raises
    ------
    RuntimeError
        If HiGHS fails for another reason (iteration limit, numerical trouble).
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
