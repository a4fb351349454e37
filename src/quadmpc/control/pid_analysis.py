"""Linear closed-loop analysis of the cascaded PID around hover (one axis at a time).

Around hover at zero yaw the cascade of :class:`~quadmpc.control.pid.CascadedPID` decouples:
the x axis is ``ẍ = −g θ``, ``θ̈ = τy/Iy`` with the position loop feeding ``θ_d = −a_x/g``
into the pitch loop (y is its mirror image through roll and has the same eigenvalues), and
the z axis is ``z̈ = a_z``. This module builds the exact sampled-data closed loop of those
linear models (plant under zero-order hold at ``dt``, controller integrators updated as in
the controller: the integral used at step k is that of the errors up to step k − 1) and
returns its eigenvalues. The derivative filter is taken as off.

Use it to see whether a gain set is stable before simulating:

>>> from quadmpc.control.pid_analysis import spectral_radius
>>> from quadmpc.pid_gains import PIDSettings
>>> spectral_radius(PIDSettings(), axis="x") > 1   # Table III: the xy cascade is unstable
True
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from quadmpc.defaults import DT, check_dt
from quadmpc.pid_gains import PIDSettings
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["closed_loop_matrix", "continuous_poles", "spectral_radius"]

Array = NDArray[np.float64]


def _zoh(A: Array, B: Array, dt: float) -> tuple[Array, Array]:
    n, m = B.shape
    M = scipy.linalg.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * dt)
    return M[:n, :n], M[:n, n:]


def closed_loop_matrix(settings: PIDSettings | None = None,
                       params: QuadrotorParams | None = None, dt: float = DT,
                       axis: str = "x") -> Array:
    """Transition matrix of the sampled closed loop of one axis.

    Parameters
    ----------
    settings : PIDSettings, optional
        Gains and loop form (default Table III).
    params : QuadrotorParams, optional
    dt : float
        Sample time [s].
    axis : {"x", "z"}
        ``"x"``: state ``[x, vx, θ, q, ∫e_x, ∫e_θ]`` (6, 6); ``"z"``: ``[z, vz, ∫e_z]`` (3, 3).
        Integrator states whose KI is zero are left out (they feed nothing back).

    Returns
    -------
    ndarray
        ``F`` with ``s_{k+1} = F s_k`` for a zero reference.
    """
    s = settings or PIDSettings()
    prm = params or QuadrotorParams()
    g = prm.g
    dt = check_dt(dt)
    if axis == "z":
        kp, ki, kd = (float(np.asarray(getattr(s.position, k))[2]) for k in ("kp", "ki", "kd"))
        Ad, Bd = _zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), dt)
        a = np.array([-kp, -kd, ki])               # a_z as a function of [z, vz, I]
        F = np.zeros((3, 3))
        F[:2, :2] = Ad
        F[:2, :] += Bd @ a[None, :]
        F[2, 0], F[2, 2] = -dt, 1.0                 # I += dt·(0 − z)
        return F if ki > 0 else F[:2, :2]
    if axis != "x":
        raise ValueError(f"axis must be 'x' or 'z', got {axis!r}")
    kp, ki, kd = (float(np.asarray(getattr(s.position, k))[0]) for k in ("kp", "ki", "kd"))
    akp, aki, akd = (float(np.asarray(getattr(s.angle, k))[1]) for k in ("kp", "ki", "kd"))
    A = np.zeros((4, 4))
    A[0, 1], A[1, 2], A[2, 3] = 1.0, -g, 1.0
    Ad, Bd = _zoh(A, np.array([[0.0], [0.0], [0.0], [1.0]]), dt)
    n = 6
    unit = np.eye(n)
    a_x = -kp * unit[0] - kd * unit[1] + ki * unit[4]
    e_th = -a_x / g - unit[2]                       # θ_d − θ
    if s.angle_form == "cascade":
        alpha = akd * (akp * e_th + aki * unit[5] - unit[3])
    else:
        alpha = akp * e_th + aki * unit[5] - akd * unit[3]
    F = np.zeros((n, n))
    F[:4, :4] = Ad
    F[:4, :] += Bd @ alpha[None, :]
    F[4] = unit[4] - dt * unit[0]
    F[5] = unit[5] + dt * e_th
    # an integrator whose gain is zero feeds nothing back: drop its (eigenvalue-1) state
    keep = [0, 1, 2, 3] + ([4] if ki > 0 else []) + ([5] if aki > 0 else [])
    return F[np.ix_(keep, keep)]


def spectral_radius(settings: PIDSettings | None = None, params: QuadrotorParams | None = None,
                    dt: float = DT, axis: str = "x") -> float:
    """Largest eigenvalue modulus of :func:`closed_loop_matrix` (< 1: stable)."""
    return float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(settings, params, dt,
                                                                      axis)))))


def continuous_poles(settings: PIDSettings | None = None, params: QuadrotorParams | None = None,
                     dt: float = DT, axis: str = "x") -> NDArray[np.complex128]:
    """Equivalent continuous poles ``log(z)/dt`` [rad/s] of the sampled closed loop.

    Their damping ratio is ``−Re(s)/|s|`` and their natural frequency ``|s|``.
    """
    z = np.linalg.eigvals(closed_loop_matrix(settings, params, dt, axis)).astype(complex)
    return np.asarray(np.log(z) / dt)
