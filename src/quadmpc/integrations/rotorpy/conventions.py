"""Frame, attitude, rate, velocity, yaw and input conversions between quadmpc and RotorPy.

quadmpc (see :mod:`quadmpc.vehicles.model`) works in **NED** (x north, y east, z down) with a
forward-right-down body frame, ZYX Euler angles ``(φ, θ, ψ)``, body rates ``(p, q, r)``,
inertial velocities and positions; thrust pushes along body −z. RotorPy works in **ENU**
(x east, y north, z up) with a forward-left-up body frame, a unit quaternion
``[qx, qy, qz, qw]`` (scalar last) rotating body vectors into the world, body rates ``w``,
world velocity ``v``; thrust pushes along body +z.

The two world frames are related by the proper rotation ``C`` (swap x and y, negate z:
:func:`quadmpc.vehicles.model.ned_to_enu`), the two body frames by ``D = diag(1, −1, −1)`` (a half
turn about the forward axis). Hence

* position, velocity, wind, forces in the world: ``v_enu = C v_ned``;
* attitude: ``R_rotorpy = C R_ned D`` (``R_ned`` from
  :func:`quadmpc.vehicles.model.rotation_matrix`);
* body rates and body torques: ``w_rotorpy = D (p, q, r) = (p, −q, −r)``;
* yaw (heading of the body's forward axis): RotorPy measures it from east towards north,
  quadmpc from north towards east: ``yaw_rotorpy = π/2 − ψ``, ``yaw_dot_rotorpy = −ψ̇``.

A quadmpc vehicle at ψ = 0 (nose north) is therefore at RotorPy yaw π/2.

Every function here is pure numpy/scipy; none needs RotorPy itself.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from quadmpc.vehicles.model import (
    NX,
    PHI,
    POS,
    PSI,
    THETA,
    VEL,
    ned_to_enu,
    rotation_matrix,
    wrap_angle,
)

__all__ = [
    "BODY_FLIP",
    "NED_TO_ENU",
    "attitude_from_quaternion",
    "body_to_rotorpy",
    "enu_to_ned",
    "euler_from_rotation",
    "inputs_from_rotorpy",
    "inputs_to_rotorpy",
    "quaternion_from_attitude",
    "state_from_rotorpy",
    "state_to_rotorpy",
    "yaw_from_rotorpy",
    "yaw_rate_from_rotorpy",
    "yaw_rate_to_rotorpy",
    "yaw_to_rotorpy",
]

Array = NDArray[np.float64]

NED_TO_ENU: Array = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""``C`` (3, 3): world vectors NED → ENU (its own inverse and transpose)."""

BODY_FLIP: Array = np.diag([1.0, -1.0, -1.0])
"""``D`` (3, 3): body vectors forward-right-down (quadmpc) → forward-left-up (RotorPy)."""


def enu_to_ned(v: ArrayLike) -> Array:
    """World vectors (..., 3) from RotorPy's ENU to quadmpc's NED (inverse of ``ned_to_enu``)."""
    return ned_to_enu(v)  # the map is an involution


def body_to_rotorpy(v: ArrayLike) -> Array:
    """Body vectors (..., 3) (rates [rad/s], torques [N·m]) from quadmpc's FRD to RotorPy's FLU.

    The map ``(a, b, c) → (a, −b, −c)`` is its own inverse, so it also converts back.
    """
    a = np.asarray(v, dtype=float)
    if a.shape[-1:] != (3,):
        raise ValueError(f"body vector has shape {a.shape}; expected (..., 3)")
    out = a.copy()
    out[..., 1:] *= -1.0
    return out


# ------------------------------------------------------------------------------ yaw
def yaw_to_rotorpy(psi: ArrayLike) -> Array:
    """RotorPy yaw [rad] (from east, counter-clockwise seen from above) of a quadmpc yaw ψ.

    ``yaw = π/2 − ψ``; not wrapped (a continuous ψ history gives a continuous yaw history).

    Parameters
    ----------
    psi : array_like, shape (...)
        quadmpc yaw [rad] (from north, clockwise seen from above).

    Returns
    -------
    ndarray, shape (...)
    """
    return math.pi / 2 - np.asarray(psi, dtype=float)


def yaw_from_rotorpy(yaw: ArrayLike) -> Array:
    """quadmpc yaw ψ [rad] of a RotorPy yaw: ``ψ = π/2 − yaw`` (not wrapped)."""
    return math.pi / 2 - np.asarray(yaw, dtype=float)


def yaw_rate_to_rotorpy(psi_dot: ArrayLike) -> Array:
    """RotorPy yaw rate [rad/s] of a quadmpc yaw rate: ``yaw_dot = −ψ̇``."""
    return -np.asarray(psi_dot, dtype=float)


def yaw_rate_from_rotorpy(yaw_dot: ArrayLike) -> Array:
    """quadmpc yaw rate ψ̇ [rad/s] of a RotorPy yaw rate: ``ψ̇ = −yaw_dot``."""
    return -np.asarray(yaw_dot, dtype=float)


# ------------------------------------------------------------------------- attitude
def euler_from_rotation(R: ArrayLike) -> Array:
    """ZYX Euler angles ``(φ, θ, ψ)`` [rad] of rotation matrices ``R = Rz(ψ) Ry(θ) Rx(φ)``.

    Inverse of :func:`quadmpc.vehicles.model.rotation_matrix` for ``|θ| < π/2``; ψ in (−π, π].

    Parameters
    ----------
    R : array_like, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    m = np.asarray(R, dtype=float)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"R has shape {m.shape}; expected (..., 3, 3)")
    phi = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    theta = -np.arcsin(np.clip(m[..., 2, 0], -1.0, 1.0))
    psi = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def quaternion_from_attitude(phi: float, theta: float, psi: float) -> Array:
    """RotorPy quaternion ``[qx, qy, qz, qw]`` (4,) of a quadmpc attitude (φ, θ, ψ) [rad].

    The quaternion rotates RotorPy body (FLU) vectors into ENU: ``R = C R_ned(φ, θ, ψ) D``.
    Its sign is chosen with ``qw ≥ 0``.
    """
    R_ned = rotation_matrix(phi, theta, psi)
    R = NED_TO_ENU @ R_ned @ BODY_FLIP
    q = np.asarray(Rotation.from_matrix(R).as_quat(), dtype=float)
    return q if q[3] >= 0 else -q


def attitude_from_quaternion(q: ArrayLike) -> Array:
    """quadmpc attitude ``(φ, θ, ψ)`` [rad] (3,) of a RotorPy quaternion ``[qx, qy, qz, qw]``.

    The quaternion is normalised first; a zero or non-finite one is a ``ValueError``.
    """
    qa = np.asarray(q, dtype=float).reshape(-1)
    if qa.shape != (4,) or not np.all(np.isfinite(qa)) or np.linalg.norm(qa) < 1e-12:
        raise ValueError(f"quaternion must be 4 finite numbers [qx, qy, qz, qw] with a nonzero "
                         f"norm, got {q!r}")
    R = np.asarray(Rotation.from_quat(qa / np.linalg.norm(qa)).as_matrix(), dtype=float)
    R_ned = NED_TO_ENU @ R @ BODY_FLIP
    return euler_from_rotation(R_ned)


# ---------------------------------------------------------------------------- state
def state_to_rotorpy(x: ArrayLike, rotor_speeds: ArrayLike | None = None,
                     wind: ArrayLike = (0.0, 0.0, 0.0)) -> dict[str, Array]:
    """RotorPy state dict of a quadmpc state.

    Parameters
    ----------
    x : array_like, shape (12,)
        quadmpc state ``[φ, θ, ψ, p, q, r, vx, vy, vz, x, y, z]`` (NED, SI).
    rotor_speeds : array_like, shape (n_rotors,), optional
        Rotor speeds [rad/s]; default zeros (pass the hover speeds to start in hover).
    wind : array_like, shape (3,)
        Wind velocity [m/s] in **NED**; stored in ENU.

    Returns
    -------
    dict
        ``x`` (3,) [m] ENU, ``v`` (3,) [m/s] ENU, ``q`` (4,) scalar-last body → world,
        ``w`` (3,) [rad/s] body FLU, ``wind`` (3,) [m/s] ENU, ``rotor_speeds`` [rad/s].
    """
    xa = np.asarray(x, dtype=float)
    if xa.shape != (NX,):
        raise ValueError(f"state x has shape {xa.shape}; expected ({NX},)")
    if not np.all(np.isfinite(xa)):
        raise ValueError("state x must be finite")
    rs = np.zeros(4) if rotor_speeds is None else np.asarray(rotor_speeds, dtype=float).copy()
    return {"x": ned_to_enu(xa[POS]), "v": ned_to_enu(xa[VEL]),
            "q": quaternion_from_attitude(xa[PHI], xa[THETA], xa[PSI]),
            "w": body_to_rotorpy(xa[3:6]), "wind": ned_to_enu(np.asarray(wind, dtype=float)),
            "rotor_speeds": rs}


def state_from_rotorpy(state: dict[str, Any], yaw_hint: float | None = None) -> Array:
    """quadmpc state (12,) of a RotorPy state dict (keys ``x``, ``v``, ``q``, ``w``).

    Parameters
    ----------
    state : dict
        RotorPy state: ``x`` [m] and ``v`` [m/s] in ENU, ``q`` scalar-last quaternion
        body → world, ``w`` body rates [rad/s] (FLU).
    yaw_hint : float, optional
        A previous yaw [rad]; the returned ψ is the equivalent heading nearest to it
        (``hint + wrap(ψ − hint)``), so a yaw history stays continuous across ±π as in the
        package's own plant. Default: ψ in (−π, π].

    Returns
    -------
    ndarray, shape (12,)
        Non-finite entries are kept as NaN (callers check; see
        :func:`quadmpc.integrations.rotorpy.runner.simulate_rotorpy`).

    Raises
    ------
    TypeError
        If ``state`` is not a mapping with those keys.
    """
    if not isinstance(state, dict):
        raise TypeError(f"state must be a RotorPy state dict with keys x, v, q, w; got "
                        f"{type(state).__name__}")
    missing = [k for k in ("x", "v", "q", "w") if k not in state]
    if missing:
        raise TypeError(f"RotorPy state dict lacks keys {missing}; expected x, v, q, w")
    out = np.full(NX, np.nan)
    pos = np.asarray(state["x"], dtype=float).reshape(-1)
    vel = np.asarray(state["v"], dtype=float).reshape(-1)
    w = np.asarray(state["w"], dtype=float).reshape(-1)
    q = np.asarray(state["q"], dtype=float).reshape(-1)
    for name, a, n in (("x", pos, 3), ("v", vel, 3), ("w", w, 3), ("q", q, 4)):
        if a.shape != (n,):
            raise ValueError(f"RotorPy state {name!r} has shape {a.shape}; expected ({n},)")
    out[POS] = enu_to_ned(pos)
    out[VEL] = enu_to_ned(vel)
    out[3:6] = body_to_rotorpy(w)
    if np.all(np.isfinite(q)) and np.linalg.norm(q) > 1e-12:
        att = attitude_from_quaternion(q)
        if yaw_hint is not None and math.isfinite(yaw_hint):
            att[2] = yaw_hint + float(wrap_angle(att[2] - yaw_hint))
        out[PHI], out[THETA], out[PSI] = att
    return out


# --------------------------------------------------------------------------- inputs
def inputs_to_rotorpy(u: ArrayLike) -> tuple[float, Array]:
    """RotorPy ``(cmd_thrust [N], cmd_moment (3,) [N·m] FLU)`` of a quadmpc input.

    Parameters
    ----------
    u : array_like, shape (4,)
        ``[ft, τx, τy, τz]``: collective thrust [N] (absolute) and body torques [N·m] (FRD).
    """
    ua = np.asarray(u, dtype=float).reshape(-1)
    if ua.shape != (4,):
        raise ValueError(f"input u has shape {ua.shape}; expected (4,)")
    return float(ua[0]), body_to_rotorpy(ua[1:])


def inputs_from_rotorpy(thrust: float, moment: ArrayLike) -> Array:
    """quadmpc input ``[ft, τx, τy, τz]`` (4,) of a RotorPy thrust [N] and body moment (FLU)."""
    m = body_to_rotorpy(np.asarray(moment, dtype=float).reshape(-1))
    return np.concatenate([[float(thrust)], m])
