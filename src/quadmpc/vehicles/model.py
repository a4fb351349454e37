"""Nonlinear quadrotor model: the paper's eqs 1–7, written down exactly.

Frame and conventions
---------------------
* Inertial frame is the paper's, **NED**: x north, y east, **z down**. Gravity is ``+g`` on
  ``v̇z`` (eq. 5), and a positive collective thrust pushes along body −z (up).
* State ``x`` (12,) in the order of eq. 9::

      [φ, θ, ψ, p, q, r, vx, vy, vz, x, y, z]

  angles [rad] (roll, pitch, yaw, ZYX Euler), body rates [rad/s], inertial velocities [m/s],
  inertial positions [m].
* Input ``u`` (4,) in the order of eq. 10: ``[ft, τx, τy, τz]`` — collective thrust [N] and
  body torques [N·m].
* Rotor mixing (eq. 7) maps squared rotor speeds ``w = ω²`` [rad²/s²] to ``u``.

Every function accepts a single state ``(12,)`` or a batch ``(..., 12)`` and broadcasts.
Use the index constants (``PHI``, ``VX``, ...) instead of bare integers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.vehicles.dynamics import equations_of_motion
from quadmpc.vehicles.params import QuadrotorParams

__all__ = [
    "FT",
    "INPUT_NAMES",
    "NU",
    "NX",
    "PHI",
    "POS",
    "PSI",
    "STATE_NAMES",
    "TAUX",
    "TAUY",
    "TAUZ",
    "THETA",
    "VEL",
    "VX",
    "VY",
    "VZ",
    "P",
    "Q",
    "Quadrotor",
    "R",
    "X",
    "Y",
    "Z",
    "enu_to_ned",
    "euler_rate_matrix",
    "mixing_matrix",
    "ned_to_enu",
    "rotation_matrix",
    "wrap_angle",
]

Array = NDArray[np.float64]

# State indices (eq. 9)
PHI, THETA, PSI, P, Q, R, VX, VY, VZ, X, Y, Z = range(12)
NX = 12
# Input indices (eq. 10)
FT, TAUX, TAUY, TAUZ = range(4)
NU = 4

STATE_NAMES: tuple[str, ...] = (
    "phi", "theta", "psi", "p", "q", "r", "vx", "vy", "vz", "x", "y", "z",
)
INPUT_NAMES: tuple[str, ...] = ("ft", "tau_x", "tau_y", "tau_z")
POS = slice(X, Z + 1)
VEL = slice(VX, VZ + 1)


def rotation_matrix(phi: ArrayLike, theta: ArrayLike, psi: ArrayLike) -> Array:
    """ZYX rotation matrix ``R = Rz(ψ) Ry(θ) Rx(φ)`` of eq. 1 (body → inertial).

    Parameters
    ----------
    phi, theta, psi : array_like, shape (...)
        Roll, pitch and yaw [rad]; broadcast against each other.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    phi, theta, psi = np.broadcast_arrays(
        np.asarray(phi, float), np.asarray(theta, float), np.asarray(psi, float)
    )
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    out = np.empty((*phi.shape, 3, 3))
    out[..., 0, 0] = ct * cp
    out[..., 0, 1] = sf * st * cp - cf * sp
    out[..., 0, 2] = cf * st * cp + sf * sp
    out[..., 1, 0] = ct * sp
    out[..., 1, 1] = sf * st * sp + cf * cp
    out[..., 1, 2] = cf * st * sp - sf * cp
    out[..., 2, 0] = -st
    out[..., 2, 1] = sf * ct
    out[..., 2, 2] = cf * ct
    return out


def euler_rate_matrix(phi: ArrayLike, theta: ArrayLike) -> Array:
    """Matrix ``T`` of eq. 2 mapping body rates (p, q, r) to Euler-angle rates.

    Singular at ``θ = ±π/2`` (the Euler-angle gimbal lock); callers that integrate the model
    should stop before reaching it (the simulator does).

    Parameters
    ----------
    phi, theta : array_like, shape (...)
        Roll and pitch [rad].

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    phi, theta = np.broadcast_arrays(np.asarray(phi, float), np.asarray(theta, float))
    cf, sf = np.cos(phi), np.sin(phi)
    ct, tt = np.cos(theta), np.tan(theta)
    out = np.zeros((*phi.shape, 3, 3))
    out[..., 0, 0] = 1.0
    out[..., 0, 1] = sf * tt
    out[..., 0, 2] = cf * tt
    out[..., 1, 1] = cf
    out[..., 1, 2] = -sf
    out[..., 2, 1] = sf / ct
    out[..., 2, 2] = cf / ct
    return out


def mixing_matrix(params: QuadrotorParams) -> Array:
    """Rotor mixing matrix ``M`` of eq. 7: ``u = M w`` with ``w = ω²`` (4,).

    Derived from the rotor positions ``(x_i, y_i)`` (body forward, right) and spin signs
    ``s_i`` of :attr:`QuadrotorParams.rotor_positions` / ``rotor_spins``: rotor ``i``
    pushes with ``b w_i`` along body −z, so its moment is ``r_i × (0, 0, −b w_i)``, and
    its reaction torque is ``s_i d w_i`` about body z::

        ft = Σ b w_i,  τx = −Σ y_i b w_i,  τy = Σ x_i b w_i,  τz = Σ s_i d w_i.

    For the paper's ``+`` frame this is eq. 7 (rows ``[b b b b]``, ``[−bL 0 bL 0]``,
    ``[0 −bL 0 bL]``, ``[d −d d −d]``); in the ``x`` frame the roll/pitch entries are
    ``±b L/√2`` and every rotor contributes to both τx and τy.

    Parameters
    ----------
    params : QuadrotorParams
        Uses ``b`` [N·s²], ``d`` [N·m·s²], ``L`` [m] and ``frame``.

    Returns
    -------
    ndarray, shape (4, 4)
        Rows ``[ft, τx, τy, τz]`` [N, N·m], columns rotors 1–4, per unit ``ω²`` [rad²/s²].
    """
    b, d = params.b, params.d
    pos = params.rotor_positions
    # + 0.0 turns the −0.0 of rotors on an axis into +0.0 (so the "+" matrix is exactly eq. 7)
    return np.array(
        [
            [b, b, b, b],
            [-(b * float(y)) + 0.0 for y in pos[:, 1]],
            [b * float(x) + 0.0 for x in pos[:, 0]],
            [d * float(s) for s in params.rotor_spins],
        ]
    )


def ned_to_enu(v: ArrayLike) -> Array:
    """Convert vectors (..., 3) from NED (x north, y east, z down) to ENU (x east, y north, up).

    The map swaps x and y and negates z; it is its own inverse.
    """
    a = np.asarray(v, float)
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


def enu_to_ned(v: ArrayLike) -> Array:
    """Convert vectors (..., 3) from ENU to NED; the inverse of :func:`ned_to_enu`."""
    a = np.asarray(v, float)
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


@dataclass(frozen=True)
class Quadrotor:
    """The nonlinear quadrotor plant of the paper (eqs 1–7) for one parameter set.

    Parameters
    ----------
    params : QuadrotorParams
        Physical parameters (default: Bresciani 2008).

    Examples
    --------
    >>> quad = Quadrotor()
    >>> x, u = quad.hover_state(position=(0, 0, -1)), quad.hover_input()
    >>> bool(np.allclose(quad.f(x, u), 0))
    True
    """

    params: QuadrotorParams = field(default_factory=QuadrotorParams)

    # ---------------------------------------------------------------- mixing
    @property
    def mixing(self) -> Array:
        """Mixing matrix ``M`` (4, 4), ``u = M ω²``."""
        return mixing_matrix(self.params)

    @property
    def mixing_inverse(self) -> Array:
        """Inverse mixing ``M⁻¹`` (4, 4), ``ω² = M⁻¹ u``."""
        inv: Array = np.asarray(np.linalg.inv(self.mixing), dtype=np.float64)
        return inv

    def rotor_speeds_squared(self, u: ArrayLike) -> Array:
        """Squared rotor speeds ``ω²`` (..., 4) [rad²/s²] that realise inputs ``u`` (..., 4)."""
        return np.asarray(u, float) @ self.mixing_inverse.T

    def inputs_from_rotor_speeds_squared(self, w: ArrayLike) -> Array:
        """Inputs ``u = M ω²`` (..., 4) from squared rotor speeds ``w`` (..., 4)."""
        return np.asarray(w, float) @ self.mixing.T

    def saturate(self, u: ArrayLike) -> Array:
        """Saturate inputs through the rotors: ``M clip(M⁻¹ u, 0, ω_max²)``.

        This is what a real vehicle can deliver: each rotor speed lies in ``[0, ω_max]``.

        Parameters
        ----------
        u : array_like, shape (..., 4)

        Returns
        -------
        ndarray, shape (..., 4)
        """
        w = np.clip(self.rotor_speeds_squared(u), 0.0, self.params.omega_max**2)
        return self.inputs_from_rotor_speeds_squared(w)

    # ------------------------------------------------------------- equilibrium
    def hover_input(self) -> Array:
        """Hover input ``ū = [m g, 0, 0, 0]`` of eq. 13 (4,)."""
        return np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])

    def hover_state(self, position: ArrayLike = (0.0, 0.0, 0.0), yaw: float = 0.0) -> Array:
        """Hover equilibrium ``x̄`` (12,) of eq. 12 at a position [m] (NED) and yaw [rad]."""
        x = np.zeros(NX)
        x[POS] = np.asarray(position, float)
        x[PSI] = float(yaw)
        return x

    # ---------------------------------------------------------------- dynamics
    def f(self, x: ArrayLike, u: ArrayLike) -> Array:
        """Right-hand side ``ẋ = f(x, u)`` of eqs 3–6
        (:func:`~quadmpc.vehicles.dynamics.equations_of_motion` on arrays).

        Parameters
        ----------
        x : array_like, shape (..., 12)
            State (eq. 9 order, NED, SI).
        u : array_like, shape (..., 4)
            Input ``[ft, τx, τy, τz]`` [N, N·m]; broadcast against ``x``.

        Returns
        -------
        ndarray, shape (..., 12)
            Time derivative of the state.
        """
        x = np.asarray(x, float)
        u = np.asarray(u, float)
        if x.shape[-1:] != (NX,):
            raise ValueError(f"x has shape {x.shape} but should be (..., {NX})")
        if u.shape[-1:] != (NU,):
            raise ValueError(f"u has shape {u.shape} but should be (..., {NU})")
        prm = self.params
        eom = equations_of_motion(prm, np)
        shape = np.broadcast_shapes(x.shape, (*u.shape[:-1], NX))
        dx = np.empty(shape)
        derivatives = eom(*(x[..., i] for i in range(VZ + 1)), u[..., FT] / prm.m,
                          u[..., TAUX] / prm.Ix, u[..., TAUY] / prm.Iy, u[..., TAUZ] / prm.Iz,
                          0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for i, d in enumerate(derivatives):
            dx[..., i] = d
        return dx

    __call__ = f


def wrap_angle(a: ArrayLike) -> Array:
    """Wrap angle(s) [rad] to the half-open interval (−π, π]: ``(a + π) mod 2π − π``, with
    −π taken to π. An array gives an array of its shape, a number a 0-d array (a float is
    wrapped with Python's ``%``, numpy's ``np.mod`` rule exactly, and cheaply enough to
    call on every control step)."""
    if isinstance(a, float):
        w = (a + math.pi) % _TWO_PI - math.pi
        return np.array(math.pi if w == -math.pi else w)
    a = np.asarray(a, float)
    w = np.mod(a + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


_TWO_PI = 2 * math.pi
