"""Rotor-feasible commands with priorities: roll and pitch torque first, then thrust, yaw last.

A command ``u = (ft, τx, τy, τz)`` asks each rotor ``i`` for ``w_i = (M⁻¹ u)_i`` (``w = ω²``,
the mixing of :func:`~quadmpc.vehicles.model.mixing_matrix`). When some ``w_i`` falls outside
the rotors' range ``[ω_min², ω_max²]`` the rotors clip one by one, and the clip takes from
every component at once: at full thrust a quadrotor loses its roll and pitch torque and, with
it, its attitude. :func:`prioritized_command` instead returns the command the rotors can
produce that keeps, in this order,

1. the roll and pitch torques (scaled down together, keeping their direction, only when no
   thrust at all makes them feasible);
2. the thrust nearest the one asked for that leaves room for them;
3. the largest fraction of the yaw torque that still fits.

A command the rotors can produce is returned unchanged. This is the priority order of
common flight-controller mixers ("airmode"-like desaturation); the plant itself still clips
rotor by rotor, as real rotors do.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["prioritized_command", "rotor_feasible"]

Array = NDArray[np.float64]


def rotor_feasible(u: ArrayLike, mixing_inverse: ArrayLike, w_min: float, w_max: float,
                   tol: float = 1e-12) -> bool:
    """Whether the rotors can produce the command ``u`` (4,) [N, N·m].

    Parameters
    ----------
    u : array_like, shape (4,)
        Thrust and body torques.
    mixing_inverse : array_like, shape (4, 4)
        ``M⁻¹``: rotor speeds squared [rad²/s²] per unit of command.
    w_min, w_max : float
        The rotors' range of ``ω²`` [rad²/s²].
    tol : float
        Relative slack on the range.
    """
    w = np.asarray(mixing_inverse, float) @ np.asarray(u, float)
    slack = tol * max(abs(w_max), 1.0)
    return bool(np.all(w >= w_min - slack) and np.all(w <= w_max + slack))


def prioritized_command(u: ArrayLike, mixing_inverse: ArrayLike, w_min: float,
                        w_max: float) -> Array:
    """The rotor-feasible command nearest ``u`` by priority (see the module docstring).

    Parameters
    ----------
    u : array_like, shape (4,)
        Thrust [N] and body torques [N·m] asked for.
    mixing_inverse : array_like, shape (4, 4)
        ``M⁻¹`` of the vehicle; its thrust column must be positive (every rotor adds thrust).
    w_min, w_max : float
        The rotors' range of ``ω²`` [rad²/s²], ``0 ≤ w_min < w_max``.

    Returns
    -------
    ndarray, shape (4,)
        ``u`` itself (a copy) when the rotors can produce it; otherwise ``(ft', k τx, k τy,
        f τz)`` with ``k, f ∈ [0, 1]`` as large as possible in that order and ``ft'`` the
        thrust nearest ``ft`` that keeps the roll and pitch torques feasible.
    """
    cmd = np.array(u, dtype=float)
    minv = np.asarray(mixing_inverse, dtype=float)
    if cmd.shape != (4,) or minv.shape != (4, 4):
        raise ValueError(f"u must have shape (4,) and mixing_inverse (4, 4), got "
                         f"{cmd.shape} and {minv.shape}")
    if not 0.0 <= w_min < w_max:
        raise ValueError(f"the rotor range must satisfy 0 <= w_min < w_max, got "
                         f"[{w_min!r}, {w_max!r}]")
    a = minv[:, 0]
    if not np.all(a > 0.0):
        raise ValueError("mixing_inverse's thrust column must be positive")
    if rotor_feasible(cmd, minv, w_min, w_max):
        return cmd
    # 1. roll/pitch: the largest k in [0, 1] for which some thrust fits every rotor:
    #    (w_min - k r_i) / a_i <= (w_max - k r_j) / a_j for all i, j
    r = minv[:, 1:3] @ cmd[1:3]
    k = 1.0
    ra = r / a
    for i in range(4):
        for j in range(4):
            coef = ra[j] - ra[i]
            if coef > 0.0:
                k = min(k, (w_max / a[j] - w_min / a[i]) / coef)
    k = max(k, 0.0)
    r = k * r
    # 2. the thrust interval that keeps them feasible, and the nearest thrust in it
    lo = float(np.max((w_min - r) / a))
    hi = float(np.min((w_max - r) / a))
    ft = min(max(float(cmd[0]), lo), max(lo, hi))
    base = a * ft + r
    # 3. the largest fraction of the yaw torque that still fits
    y = minv[:, 3] * cmd[3]
    f = 1.0
    for b_i, y_i in zip(base.tolist(), y.tolist(), strict=True):
        if y_i > 0.0:
            f = min(f, (w_max - b_i) / y_i)
        elif y_i < 0.0:
            f = min(f, (w_min - b_i) / y_i)
    f = min(max(f, 0.0), 1.0)
    return np.array([ft, k * cmd[1], k * cmd[2], f * cmd[3]], dtype=float)
