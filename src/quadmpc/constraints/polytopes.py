"""Convex sets in ``F x ≤ f`` form: :class:`Polyhedron` and the named, axis-aligned :class:`Box`.

Generic geometry used for constraint sets; :mod:`quadmpc.constraints` builds the paper's and
the vehicle's boxes with these types and re-exports them (``from quadmpc.constraints import
Box`` keeps working). Bounds may be ``±inf`` for unbounded coordinates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Box", "Polyhedron"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Polyhedron:
    """A polyhedron ``{x : F x ≤ f}``.

    Parameters
    ----------
    F : ndarray, shape (k, n)
    f : ndarray, shape (k,)
    """

    F: Array
    f: Array

    def __post_init__(self) -> None:
        F = np.atleast_2d(np.asarray(self.F, float))
        f = np.asarray(self.f, float).reshape(-1)
        if F.shape[0] != f.shape[0]:
            raise ValueError(f"F has {F.shape[0]} rows but f has {f.shape[0]} entries")
        if np.any(np.isnan(F)) or np.any(np.isnan(f)) or not np.all(np.isfinite(F)):
            raise ValueError("polyhedron data must not contain NaN (F must be finite)")
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "f", f)

    @property
    def dim(self) -> int:
        """Dimension ``n`` of the space."""
        return int(self.F.shape[1])

    def contains(self, x: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Membership of point(s) ``x`` (..., n) with tolerance ``tol``."""
        x = np.asarray(x, float)
        return np.all(x @ self.F.T <= self.f + tol, axis=-1)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box ``lower ≤ x ≤ upper`` with named coordinates.

    Parameters
    ----------
    lower, upper : ndarray, shape (n,)
        Bounds (``±inf`` allowed for unbounded coordinates).
    names : tuple of str
        Coordinate names, used in error messages and reports.
    """

    lower: Array
    upper: Array
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, float).reshape(-1)
        hi = np.asarray(self.upper, float).reshape(-1)
        if lo.shape != hi.shape:
            raise ValueError(f"lower has shape {lo.shape} but upper has shape {hi.shape}")
        names = tuple(self.names) or tuple(f"x{i}" for i in range(lo.size))
        if len(names) != lo.size:
            raise ValueError(f"{len(names)} names given for a box of dimension {lo.size}")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ValueError("box bounds must not be NaN")
        bad = [names[i] for i in np.flatnonzero(lo > hi)]
        if bad:
            raise ValueError(f"empty box: lower > upper for {bad}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "names", names)

    @property
    def dim(self) -> int:
        """Dimension of the box."""
        return int(self.lower.size)

    def contains(self, x: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Membership of point(s) ``x`` (..., n)."""
        x = np.asarray(x, float)
        return np.all((x >= self.lower - tol) & (x <= self.upper + tol), axis=-1)

    def contains_origin_strictly(self) -> bool:
        """True if the origin lies in the interior."""
        return bool(np.all(self.lower < 0) and np.all(self.upper > 0))

    def select(self, indices: Sequence[int]) -> Box:
        """Sub-box of the given coordinates (in that order)."""
        idx = list(indices)
        return Box(self.lower[idx], self.upper[idx], tuple(self.names[i] for i in idx))

    def to_polyhedron(self) -> Polyhedron:
        """``[I; −I] x ≤ [upper; −lower]``, dropping infinite bounds (eqs 24–27 form)."""
        n = self.dim
        F = np.vstack([np.eye(n), -np.eye(n)])
        f = np.concatenate([self.upper, -self.lower])
        keep = np.isfinite(f)
        return Polyhedron(F[keep], f[keep])
