"""Argument conversion shared by the set operations: a :class:`~quadmpc.constraints.Box` as a
:class:`~quadmpc.constraints.Polyhedron`, and the check of a system pair ``(A, B)``."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.linear.lti import check_ab

__all__ = ["as_polyhedron", "check_system"]

Array = NDArray[np.float64]


def as_polyhedron(P: Polyhedron | Box) -> Polyhedron:
    """``P`` as a :class:`~quadmpc.constraints.Polyhedron` (a box through
    :meth:`~quadmpc.constraints.Box.to_polyhedron`, infinite bounds dropped)."""
    return P.to_polyhedron() if isinstance(P, Box) else P


def check_system(A: ArrayLike, B: ArrayLike) -> tuple[Array, Array]:
    """``(A, B)`` of ``x⁺ = A x + B u`` as float arrays, checked
    (:func:`quadmpc.linear.lti.check_ab`, which this extends to a 1-D ``B``).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m) or (n,)
        A 1-D ``B`` is read as one input column.

    Returns
    -------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)

    Raises
    ------
    ValueError
        If ``A`` is not square, ``B`` has a different number of rows, or either is not finite.
    """
    B = np.asarray(B, float)
    return check_ab(A, B[:, None] if B.ndim == 1 else B)
