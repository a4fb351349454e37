"""References whose horizon is a fixed linear map of a few numbers per step.

A circle's samples over a controller's horizon ``t + δ_k`` are, by the angle-addition
formulas, ``Σ_j q_j(t) B_j`` with ``q(t) = [cos a, sin a, 1, t]`` (``a = ω t + phase``) and
basis arrays ``B_j`` (K, 11) fixed by the horizon offsets ``δ_k``; a hover set point is
``q = [1]``. A reference that offers this (methods ``linear_horizon(offsets)`` returning
the (p, K, 11) basis or None, and ``horizon_features(t, out)`` writing ``q(t)`` (p,)) lets
the MPC compute its whole horizon of targets as one product of a precomputed matrix with
``q(t)`` (:class:`~quadmpc.control.mpc.plan.Planner`). The numbers equal those of
``sample`` to rounding (the angle is split as ``a + ω δ_k``), not exactly.

Columns of a basis array, as :meth:`~quadmpc.references.Circle.sample_into`: position (3),
velocity (3), acceleration (3), yaw, yaw rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["circle_basis", "circle_features", "hover_basis", "linear_horizon"]

Array = NDArray[np.float64]
Features = Callable[[float, Array], None]


def circle_basis(radius: float, omega: float, centre: tuple[float, float], altitude: float,
                 climb_rate: float, yaw: float, offsets: Array) -> Array:
    """Basis (4, K, 11) of a circle (or helix) at horizon ``offsets`` (K,) [s], for the
    features ``[cos a, sin a, 1, t]`` (:func:`circle_features`)."""
    r, w = radius, omega
    d = w * np.asarray(offsets, float)
    cd, sd = np.cos(d), np.sin(d)
    B = np.zeros((4, d.size, 11))
    # cos(a + δ) = cos a cos δ − sin a sin δ;  sin(a + δ) = sin a cos δ + cos a sin δ
    for j, (cc, ss) in enumerate(((cd, sd), (-sd, cd))):  # j = 0: cos a, j = 1: sin a
        B[j, :, 0], B[j, :, 1] = r * cc, r * ss
        B[j, :, 3], B[j, :, 4] = -r * w * ss, r * w * cc
        B[j, :, 6], B[j, :, 7] = -r * w * w * cc, -r * w * w * ss
    B[2, :, 0], B[2, :, 1] = centre
    B[2, :, 2] = altitude + climb_rate * np.asarray(offsets, float)
    B[2, :, 5] = climb_rate
    B[2, :, 9] = yaw
    B[3, :, 2] = climb_rate
    return B


def circle_features(omega: float, phase: float, t: float, out: Array) -> None:
    """Write ``[cos a, sin a, 1, t]``, ``a = ω t + phase``, into ``out`` (4,)."""
    a = omega * t + phase
    out[0] = math.cos(a)
    out[1] = math.sin(a)
    out[2] = 1.0
    out[3] = t


def hover_basis(position: tuple[float, float, float], yaw: float, offsets: Array) -> Array:
    """Basis (1, K, 11) of a fixed set point (feature ``[1]``)."""
    B = np.zeros((1, np.asarray(offsets).size, 11))
    B[0, :, 0:3] = position
    B[0, :, 9] = yaw
    return B


_OWNED: dict[type, bool] = {}


def linear_horizon(reference: object, offsets: Array) -> tuple[Array, Features] | None:
    """``(basis (p, K, 11), features)`` of ``reference`` over ``offsets`` (K,) [s], or None
    where it offers none (or its class overrides ``sample`` without them, or the basis is
    not finite). A reference offers a basis only where its yaw is constant over the
    horizon (the MPC then skips its yaw unwrapping).

    Parameters
    ----------
    reference : object
        Any reference.
    offsets : ndarray, shape (K,)
        Horizon offsets from the step time [s].

    Returns
    -------
    tuple or None
        The basis and ``features(t, out (p,))``.
    """
    cls = type(reference)
    ok = _OWNED.get(cls)
    if ok is None:
        def owner(name: str) -> type | None:
            return next((k for k in cls.__mro__ if name in k.__dict__), None)
        own = owner("sample")
        ok = own is not None and owner("linear_horizon") is own and owner(
            "horizon_features") is own
        _OWNED[cls] = ok
    if not ok:
        return None
    B = reference.linear_horizon(offsets)  # type: ignore[attr-defined]
    if B is None:
        return None
    B = np.asarray(B, dtype=float)
    K = np.asarray(offsets).size
    if B.ndim != 3 or B.shape[1:] != (K, 11) or not np.isfinite(B).all():
        return None
    return B, reference.horizon_features  # type: ignore[attr-defined]
