"""The quadrotor's equations of motion (the paper's eqs 3–6), written down once.

:meth:`RigidBody.equations` (:func:`equations_of_motion`) is the one right-hand side of the
package: the Euler-angle rates (eq. 4), the rotational dynamics (eq. 6), the translational
dynamics (eq. 5) and the kinematics (eq. 3), with an external force and torque (per unit
mass and inertia) as arguments. Every model of the
vehicle evaluates it: :meth:`Quadrotor.f <quadmpc.vehicles.model.Quadrotor.f>` on numpy
arrays, the plant's integrator (:mod:`quadmpc.vehicles.rk4`) and the measurement guard's
one-step prediction on Python floats, where numpy's per-call overhead would dominate on one
12-vector. Wind, gusts, constant disturbances and rotor drag enter as *terms*
(:data:`Term`): callables of the time and the stage state that give the force [N]
(inertial, NED) and torque [N·m] (body) added to the rigid body; :func:`body_drag_force` is
the linear rotor drag.

Frame and units: NED (z down), SI; state ``[φ, θ, ψ, p, q, r, vx, vy, vz, x, y, z]``, input
``[ft, τx, τy, τz]`` (see :mod:`quadmpc.vehicles.model`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.vehicles.params import QuadrotorParams

__all__ = [
    "EquationsOfMotion",
    "Rhs",
    "RigidBody",
    "Term",
    "body_drag_force",
    "equations_of_motion",
    "sum_terms",
    "vehicle_rhs",
]

EquationsOfMotion = Callable[..., tuple[Any, ...]]
"""``eom(φ, θ, ψ, p, q, r, vx, vy, vz, ft/m, τx/Ix, τy/Iy, τz/Iz, Fx/m, Fy/m, Fz/m, Tx/Ix,
Ty/Iy, Tz/Iz) -> 12 derivatives`` (see :func:`equations_of_motion`)."""
Term = Callable[..., Sequence[float]]
"""``term(t, φ, θ, ψ, p, q, r, vx, vy, vz, x, y, z) -> (Fx, Fy, Fz, Tx, Ty, Tz)``: an external
force [N] (inertial NED) and torque [N·m] (body) at time ``t`` [s] and the stage state's 12
components (one float each)."""
Rhs = Callable[..., Any]
"""``f(t, φ, θ, ψ, p, q, r, vx, vy, vz, x, y, z, extra) -> 12 derivatives``: a right-hand
side on Python floats, called by :func:`quadmpc.vehicles.rk4.rk4` with the stage state's
components and the stage value of its further states (``None`` without them); the 12
derivatives may come as a tuple of floats or an array (12,)."""


@dataclass(frozen=True)
class RigidBody:
    """The constants of eqs 4–6 for one parameter set.

    Attributes
    ----------
    m : float
        Mass [kg].
    g : float
        Gravitational acceleration [m/s²].
    Ix, Iy, Iz : float
        Principal moments of inertia [kg·m²].
    cx, cy, cz : float
        Gyroscopic coefficients ``(Iy − Iz)/Ix``, ``(Iz − Ix)/Iy``, ``(Ix − Iy)/Iz`` [-].
    """

    m: float
    g: float
    Ix: float
    Iy: float
    Iz: float
    cx: float
    cy: float
    cz: float

    @classmethod
    def of(cls, params: QuadrotorParams) -> RigidBody:
        """The constants of ``params`` (the same object for equal parameters, kept for the
        last 64)."""
        return _rigid_body(params)

    @functools.cached_property
    def eom(self) -> EquationsOfMotion:
        """:meth:`equations` on :mod:`math` (Python floats), built once."""
        return self.equations(math)

    @property
    def gyroscopic_bound(self) -> float:
        """``max(|cx|, |cy|, |cz|)`` [-]: bounds each body-rate product term of eq. 6."""
        return max(abs(self.cx), abs(self.cy), abs(self.cz))

    def equations(self, trig: Any = math) -> EquationsOfMotion:
        """The right-hand side of eqs 3–6 of this body.

        The input and the external force and torque enter per unit mass and inertia (what
        eqs 5–6 add to the accelerations), so that a caller holding the input over a step
        divides once: ``a = ft/m``, ``ax = τx/Ix``, ``ex = Fx/m``, ``epx = Tx/Ix``, ...

        Parameters
        ----------
        trig : module
            Where ``cos``, ``sin`` and ``tan`` come from: :mod:`math` for Python floats (the
            integrator), :mod:`numpy` for arrays of any one broadcastable shape.

        Returns
        -------
        callable
            ``eom(phi, theta, psi, p, q, r, vx, vy, vz, a, ax, ay, az, ex, ey, ez, epx, epy,
            epz)``: the state's angles [rad], body rates [rad/s] and inertial velocities [m/s]; the
            collective thrust per mass ``a = ft/m`` [m/s²] and the torques per inertia
            ``(ax, ay, az) = (τx/Ix, τy/Iy, τz/Iz)`` [rad/s²]; an external force per mass
            ``(ex, ey, ez)`` [m/s²] (inertial NED) and torque per inertia ``(epx, epy, epz)``
            [rad/s²] (body). Returns the 12 derivatives of ``[φ, θ, ψ, p, q, r, vx, vy, vz, x,
            y, z]``. With no external terms it is the paper's model; the positions'
            derivatives are the velocities (eq. 3).
        """
        g, cx, cy, cz = self.g, self.cx, self.cy, self.cz
        cos, sin, tan = trig.cos, trig.sin, trig.tan

        def eom(phi: Any, theta: Any, psi: Any, p: Any, q: Any, r: Any, vx: Any, vy: Any,
                vz: Any, a: Any, ax: Any, ay: Any, az: Any, ex: Any, ey: Any, ez: Any,
                epx: Any, epy: Any, epz: Any) -> tuple[Any, ...]:
            cf, sf = cos(phi), sin(phi)
            ct, st, tt = cos(theta), sin(theta), tan(theta)
            cp, sp = cos(psi), sin(psi)
            return (p + r * cf * tt + q * sf * tt,  # eq. 4: Euler-angle rates
                    q * cf - r * sf,
                    r * cf / ct + q * sf / ct,
                    cx * r * q + ax + epx,  # eq. 6: rotational dynamics
                    cy * p * r + ay + epy,
                    cz * p * q + az + epz,
                    -a * (sf * sp + cf * cp * st) + ex,  # eq. 5: translational dynamics
                    -a * (cf * sp * st - cp * sf) + ey,
                    g - a * (ct * cf) + ez,
                    vx, vy, vz)  # eq. 3: kinematics

        return eom


@functools.lru_cache(maxsize=64)
def _rigid_body(params: QuadrotorParams) -> RigidBody:
    Ix, Iy, Iz = float(params.Ix), float(params.Iy), float(params.Iz)
    return RigidBody(float(params.m), float(params.g), Ix, Iy, Iz,
                     (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz)


@functools.lru_cache(maxsize=64)
def equations_of_motion(params: QuadrotorParams, trig: Any = math) -> EquationsOfMotion:
    """The right-hand side of eqs 3–6 for parameters ``params``:
    :meth:`RigidBody.equations` of ``RigidBody.of(params)``.

    Parameters
    ----------
    params : QuadrotorParams
        Uses ``m``, ``g``, ``Ix``, ``Iy``, ``Iz``.
    trig : module
        :mod:`math` for Python floats, :mod:`numpy` for arrays.
    """
    return RigidBody.of(params).equations(trig)


def body_drag_force(k: Sequence[float] | NDArray[np.float64], phi: Any, theta: Any, psi: Any,
                    vx: Any, vy: Any, vz: Any, trig: Any = math) -> tuple[Any, Any, Any]:
    """Linear rotor drag ``F = −R diag(k) Rᵀ v`` [N], inertial NED.

    Parameters
    ----------
    k : 3 floats
        Body-frame drag coefficients ``(kx, ky, kz)`` [N·s/m].
    phi, theta, psi : float or ndarray
        Attitude [rad] (``R`` of eq. 1, body → inertial).
    vx, vy, vz : float or ndarray
        Inertial velocity [m/s].
    trig : module
        :mod:`math` (floats) or :mod:`numpy` (arrays).

    Returns
    -------
    3 floats or ndarrays
        The force's inertial components.
    """
    cf, sf = trig.cos(phi), trig.sin(phi)
    ct, st = trig.cos(theta), trig.sin(theta)
    cp, sp = trig.cos(psi), trig.sin(psi)
    r00, r01, r02 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
    r10, r11, r12 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
    r20, r21, r22 = -st, sf * ct, cf * ct
    b0 = k[0] * (r00 * vx + r10 * vy + r20 * vz)
    b1 = k[1] * (r01 * vx + r11 * vy + r21 * vz)
    b2 = k[2] * (r02 * vx + r12 * vy + r22 * vz)
    return (-(r00 * b0 + r01 * b1 + r02 * b2), -(r10 * b0 + r11 * b1 + r12 * b2),
            -(r20 * b0 + r21 * b1 + r22 * b2))


def sum_terms(terms: Sequence[Term]) -> Term | None:
    """One term adding the forces and torques of ``terms`` in order (``None`` for none)."""
    if not terms:
        return None
    if len(terms) == 1:
        return terms[0]
    parts = tuple(terms)

    def total(t: float, *s: float) -> tuple[float, ...]:
        f0 = f1 = f2 = g0 = g1 = g2 = 0.0
        for part in parts:
            a0, a1, a2, b0, b1, b2 = part(t, *s)
            f0, f1, f2, g0, g1, g2 = f0 + a0, f1 + a1, f2 + a2, g0 + b0, g1 + b1, g2 + b2
        return f0, f1, f2, g0, g1, g2

    return total


def vehicle_rhs(body: RigidBody, u: Sequence[float], term: Term | None = None) -> Rhs:
    """The right-hand side (:data:`Rhs`) of the 12 states on floats under the held input
    ``u``: :func:`equations_of_motion` with the external force and torque of ``term``.

    Parameters
    ----------
    body : RigidBody
        The vehicle (``RigidBody.of(params)``).
    u : 4 floats
        ``[ft, τx, τy, τz]`` [N, N·m] (what the rotors deliver).
    term : callable, optional
        External force and torque (see :data:`Term`); ``None``: none.
    """
    eom = body.eom
    m, Ix, Iy, Iz = body.m, body.Ix, body.Iy, body.Iz
    a, ax, ay, az = u[0] / m, u[1] / Ix, u[2] / Iy, u[3] / Iz
    if term is None:
        def free(t: float, phi: float, th: float, psi: float, p: float, q: float, r: float,
                 vx: float, vy: float, vz: float, px: float, py: float, pz: float,
                 extra: Any) -> tuple[float, ...]:
            return eom(phi, th, psi, p, q, r, vx, vy, vz, a, ax, ay, az,
                       0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

        return free

    def forced(t: float, phi: float, th: float, psi: float, p: float, q: float, r: float,
               vx: float, vy: float, vz: float, px: float, py: float, pz: float,
               extra: Any) -> tuple[float, ...]:
        fx, fy, fz, mx, my, mz = term(t, phi, th, psi, p, q, r, vx, vy, vz, px, py, pz)
        return eom(phi, th, psi, p, q, r, vx, vy, vz, a, ax, ay, az,
                   fx / m, fy / m, fz / m, mx / Ix, my / Iy, mz / Iz)

    return forced
