"""The hover model as the bias observer sees it: the disturbance columns, the motor-lag
input model, the thrust-direction error the linearisation leaves out, and the applied input
the hover model sees.

* :func:`disturbance_columns` — ``G_a``, ``G_α`` of ``d = G_a a + G_α R(ψ) α``;
* :func:`lagged_input_model` — the hover model with a first-order lag on every input;
* :func:`observer_matrices` — all of the bias observer's model for a vehicle;
* :func:`tilt_model_error` / :func:`tilt_error_terms` — the acceleration the thrust gives
  beyond the hover model (arrays / floats);
* :func:`hover_model_input` — the applied input as the hover model sees it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from quadmpc.linear.hover import full_discrete, linearize
from quadmpc.vehicles.model import NX, PHI, PSI, THETA, VX, VY, VZ
from quadmpc.vehicles.model import P as ROLL_RATE
from quadmpc.vehicles.model import Q as PITCH_RATE
from quadmpc.vehicles.model import R as YAW_RATE
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["LAG_NEGLIGIBLE", "ND", "disturbance_columns", "hover_model_input",
           "lagged_input_model", "observer_matrices", "tilt_error_terms", "tilt_model_error"]

Array = NDArray[np.float64]

ND = 6
"""Disturbance dimension: force (3) and torque bias (3)."""

LAG_NEGLIGIBLE = 0.05
"""The bias observer predicts with the vehicle's motor lag when ``motor_tau`` exceeds this
fraction of the sample time."""


def disturbance_columns(params: QuadrotorParams, dt: float) -> tuple[Array, Array]:
    """``(G_a (12, 3), G_α (12, 3))``: zero-order-hold images over ``dt`` [s] of a unit
    acceleration on the velocity rows and a unit angular acceleration on the rate rows of the
    hover model (yaw 0)."""
    lin = linearize(params)
    E = np.zeros((NX, ND))
    E[[VX, VY, VZ], [0, 1, 2]] = 1.0
    E[[ROLL_RATE, PITCH_RATE, YAW_RATE], [3, 4, 5]] = 1.0
    M = np.zeros((NX + ND, NX + ND))
    M[:NX, :NX] = lin.A
    M[:NX, NX:] = E
    G = scipy.linalg.expm(M * dt)[:NX, NX:]
    return G[:, :3].copy(), G[:, 3:].copy()


def lagged_input_model(params: QuadrotorParams, dt: float, tau: float
                       ) -> tuple[Array, Array, Array, float]:
    """The hover model with a first-order lag ``τ`` [s] on every input, over one sample.

    Returns ``(A (12, 12), B_act (12, 4), B_cmd (12, 4), a)`` with
    ``x⁺ = A x + B_act u_act + B_cmd u_cmd`` and ``u_act⁺ = a u_act + (1 − a) u_cmd``,
    ``a = exp(−dt/τ)``: the exact zero-order-hold discretisation of the cascade
    ``u̇_act = (u_cmd − u_act)/τ``, ``ẋ = A_c x + B_c u_act``.
    """
    lin = linearize(params)
    n, m = lin.B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = lin.A
    M[:n, n:n + m] = lin.B
    M[n:n + m, n:n + m] = -np.eye(m) / tau
    M[n:n + m, n + m:] = np.eye(m) / tau
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n].copy(), E[:n, n:n + m].copy(), E[:n, n + m:].copy(), math.exp(-dt / tau)


def observer_matrices(params: QuadrotorParams, dt: float, system: Any = None,
                      lag_fraction: float = LAG_NEGLIGIBLE
                      ) -> tuple[Array, Array, Array, Array, tuple[Array, Array, float] | None]:
    """The bias observer's model over one sample ``dt`` [s]: ``(A, B, G_a, G_α, lag)``.

    ``A`` (12, 12), ``B`` (12, 4) are the hover model's (or ``system.A``, ``system.B`` of a
    given discrete system); with a motor lag ``τ > lag_fraction · dt`` they are those of
    :func:`lagged_input_model` and ``lag = (B_act, B_cmd, a)``, else ``lag`` is None.
    ``G_a``, ``G_α`` (12, 3) are :func:`disturbance_columns`.
    """
    if system is None:
        sysd = full_discrete(params, dt)
        A, B = sysd.A, sysd.B
    else:
        A, B = system.A, system.B
    G_a, G_al = disturbance_columns(params, dt)
    lag = None
    tau = params.motor_tau
    if tau is not None and tau > lag_fraction * dt:
        A, B_act, B_cmd, a = lagged_input_model(params, dt, tau)
        lag = (B_act, B_cmd, a)
    return A, B, G_a, G_al, lag


def tilt_model_error(ft: float, ft_model: float, x_body: ArrayLike, x_head: ArrayLike,
                     params: QuadrotorParams) -> Array:
    """World-frame acceleration (3,) [m/s²] that the thrust gives beyond the hover model.

    The vehicle accelerates by ``g e₃ − (ft/m) R(φ, θ, ψ) e₃`` (NED) with the thrust ``ft``
    [N] it applies and its attitude (body frame, ``x_body`` (12,)); the hover model the
    observer and the MPC predict with says ``(−g θ_h, g φ_h, −(ft_model − m g)/m)`` with the
    heading-frame tilts of ``x_head`` (12,) and the model thrust ``ft_model`` [N] (the
    vertical part of ``ft`` when the MPC divides its thrust by ``cos φ cos θ``,
    :func:`hover_model_input`). The difference is what the
    linearisation leaves out: ``g (tan θ − θ)`` horizontally at a steady tilt (0.2 m/s² at
    22°) and, without the tilt feed-forward, the lost vertical thrust. Linear drag is in the
    hover model already and is not part of it.
    """
    xb = np.asarray(x_body, dtype=float)
    xh = np.asarray(x_head, dtype=float)
    return np.array(tilt_error_terms(float(ft), float(ft_model), float(xb[PHI]),
                                     float(xb[THETA]), float(xb[PSI]), float(xh[PHI]),
                                     float(xh[THETA]), params))


def tilt_error_terms(ft: float, ft_model: float, phi: float, theta: float, psi: float,
                     phi_h: float, theta_h: float, params: QuadrotorParams
                     ) -> tuple[float, float, float]:
    """:func:`tilt_model_error` on floats: the body attitude ``(phi, theta, psi)`` [rad],
    the heading-frame tilts ``(phi_h, theta_h)`` [rad], thrusts [N]; returns the world-frame
    acceleration ``(a_x, a_y, a_z)`` [m/s²]."""
    # eq. 5's thrust acceleration written out on floats: this runs twice per offset-free
    # step, and the call into quadmpc.vehicles.dynamics costs 4x as much (2.5 against 9.3 µs,
    # timeit at load 10); tests/test_dynamics.py holds it equal to that one definition
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    a = ft / params.m
    g = params.g
    return (-a * (sf * sp + cf * cp * st) + g * theta_h,
            -a * (cf * sp * st - cp * sf) - g * phi_h,
            g - a * ct * cf + (ft_model - params.hover_thrust) / params.m)


def hover_model_input(u: Array, x: Array, tilt_feedforward: bool) -> Array:
    """The applied input ``u`` (4,) as the MPC's hover model sees it at the state ``x`` (12,).

    With the tilt feed-forward on, the MPC divides its thrust by ``cos φ cos θ`` so that the
    vertical force is what the hover model asked for; the hover model's thrust is then the
    vertical part of the applied one, ``u[0] cos φ cos θ`` [N]. Feeding the estimator the
    divided thrust instead would read the feed-forward itself as a downward force of
    ``u[0] (1 − cos φ cos θ) / m`` (0.8 m/s² at a 22° tilt) and make the MPC push against a
    force that is not there. Without the feed-forward ``u`` is returned unchanged (a copy).
    """
    um = np.array(u, dtype=float)
    if tilt_feedforward:
        um[0] *= math.cos(float(x[PHI])) * math.cos(float(x[THETA]))
    return um
