"""Hover linearization (eqs 14–17), zero-order-hold discretization and the four subsystems.

The subsystems follow design erratum 1 (the paper's text swaps X and Y):

=========  ==========================  ==========  =====================
name       states                      input       B (nonzero entry)
=========  ==========================  ==========  =====================
``x``      (θ, q, vx, x)               τy          q̇ = τy / Iy, v̇x = −g θ
``y``      (φ, p, vy, y)               τx          ṗ = τx / Ix, v̇y = +g φ
``z``      (vz, z)                     δft         v̇z = −δft / m
``yaw``    (ψ, r)                      τz          ṙ = τz / Iz
=========  ==========================  ==========  =====================

``δft = ft − m g`` is the thrust deviation from hover (design erratum 3). All linear models
here are in deviation coordinates around the hover point ``(x̄, ū)``, in the paper's NED
frame (z down) and SI units (rad, rad/s, m/s, m; N, N·m); see ``docs/model.md``.

The generic state-space tools (:class:`LinearSystem`, :func:`discretize`,
:func:`add_actuator_lag`, :class:`Scaling`, :func:`check_ab`) live in :mod:`quadmpc.linear.lti`
and are re-exported here.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.linear.lti import LinearSystem, discretize
from quadmpc.vehicles.model import (
    FT,
    INPUT_NAMES,
    NU,
    NX,
    PHI,
    PSI,
    STATE_NAMES,
    TAUX,
    TAUY,
    TAUZ,
    THETA,
    VX,
    VY,
    VZ,
    P,
    Q,
    R,
    X,
    Y,
    Z,
)
from quadmpc.vehicles.params import QuadrotorParams

__all__ = [
    "SUBSYSTEM_NAMES",
    "Subsystem",
    "full_discrete",
    "gather_states",
    "linearize",
    "numerical_jacobian",
    "scatter_inputs",
    "subsystems",
]

Array = NDArray[np.float64]

SUBSYSTEM_NAMES: tuple[str, ...] = ("x", "y", "z", "yaw")


def linearize(params: QuadrotorParams | None = None, yaw: float = 0.0) -> LinearSystem:
    """Analytic continuous-time linearization at hover (eqs 14–17), any hover yaw.

    At ``φ = θ = 0``, ``ψ = ψ₀``, zero rates and velocities, ``ft = m g``:

    * ``φ̇ = p, θ̇ = q, ψ̇ = r``;
    * ``ṗ = τx/Ix, q̇ = τy/Iy, ṙ = τz/Iz``;
    * ``v̇x = −g (φ sin ψ₀ + θ cos ψ₀)``, ``v̇y = −g (θ sin ψ₀ − φ cos ψ₀)`` (for ψ₀ = 0 this is
      the paper's ``v̇x = −g θ``, ``v̇y = g φ``);
    * ``v̇z = −δft / m``; ``ẋ = vx, ẏ = vy, ż = vz``;
    * with linear body drag ``params.drag = (kx, ky, kz)`` (force ``−R D Rᵀ v``,
      ``D = diag(kx, ky, kz)``) the velocity rows gain ``−Rz(ψ₀) D Rz(ψ₀)ᵀ / m``: at
      ``ψ₀ = 0`` simply ``−kx/m``, ``−ky/m``, ``−kz/m`` on the diagonal (the attitude
      derivatives of the drag vanish at zero velocity). Without drag these entries stay 0.

    Parameters
    ----------
    params : QuadrotorParams, optional
    yaw : float
        Hover yaw ψ₀ [rad].

    Returns
    -------
    LinearSystem
        Continuous, 12 states, 4 inputs (``[δft, τx, τy, τz]``), outputs ``(x, y, z, ψ)``.
    """
    prm = params or QuadrotorParams()
    g = prm.g
    A = np.zeros((NX, NX))
    A[PHI, P] = A[THETA, Q] = A[PSI, R] = 1.0
    A[X, VX] = A[Y, VY] = A[Z, VZ] = 1.0
    s, c = np.sin(yaw), np.cos(yaw)
    A[VX, PHI] = -g * s
    A[VX, THETA] = -g * c
    A[VY, PHI] = g * c
    A[VY, THETA] = -g * s
    if any(prm.drag):
        kx, ky, kz = prm.drag
        A[VX, VX] = -(kx * c * c + ky * s * s) / prm.m
        A[VY, VY] = -(kx * s * s + ky * c * c) / prm.m
        A[VX, VY] = A[VY, VX] = -(kx - ky) * s * c / prm.m
        A[VZ, VZ] = -kz / prm.m
    B = np.zeros((NX, NU))
    B[VZ, FT] = -1.0 / prm.m
    B[P, TAUX] = 1.0 / prm.Ix
    B[Q, TAUY] = 1.0 / prm.Iy
    B[R, TAUZ] = 1.0 / prm.Iz
    C = np.zeros((4, NX))
    C[0, X] = C[1, Y] = C[2, Z] = C[3, PSI] = 1.0
    return LinearSystem(
        A, B, C, np.zeros((4, NU)), None,
        STATE_NAMES, ("delta_ft", *INPUT_NAMES[1:]), ("x", "y", "z", "psi"),
    )


def numerical_jacobian(
    f: Callable[[Array, Array], Array], x0: ArrayLike, u0: ArrayLike, eps: float = 1e-6
) -> tuple[Array, Array]:
    """Central finite-difference Jacobians ``(∂f/∂x, ∂f/∂u)`` of ``f`` at ``(x0, u0)``.

    Parameters
    ----------
    f : callable ``f(x, u) -> (n,)``
    x0 : array_like, shape (n,)
    u0 : array_like, shape (m,)
    eps : float
        Step size (relative to ``max(1, |x_i|)``).

    Returns
    -------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    """
    x0 = np.asarray(x0, float)
    u0 = np.asarray(u0, float)
    n, m = x0.size, u0.size
    A = np.empty((n, n))
    B = np.empty((n, m))
    for i in range(n):
        h = eps * max(1.0, abs(x0[i]))
        e = np.zeros(n)
        e[i] = h
        A[:, i] = (f(x0 + e, u0) - f(x0 - e, u0)) / (2 * h)
    for j in range(m):
        h = eps * max(1.0, abs(u0[j]))
        e = np.zeros(m)
        e[j] = h
        B[:, j] = (f(x0, u0 + e) - f(x0, u0 - e)) / (2 * h)
    return A, B

@dataclass(frozen=True)
class Subsystem:
    """One of the four decoupled subsystems.

    Parameters
    ----------
    name : str
        ``"x"``, ``"y"``, ``"z"`` or ``"yaw"``.
    state_indices : tuple of int
        Indices of its states in the full 12-state vector (in subsystem order).
    input_index : int
        Index of its input in the full 4-input vector (``FT`` means the thrust deviation).
    system : LinearSystem
        Its linear model (continuous or discrete), one input, one output (the tracked
        quantity: position, or ψ for yaw).
    """

    name: str
    state_indices: tuple[int, ...]
    input_index: int
    system: LinearSystem

    @property
    def output_index(self) -> int:
        """Index of the tracked output within the subsystem state."""
        return int(np.flatnonzero(self.system.C[0])[0])

    def gather(self, x: ArrayLike) -> Array:
        """Subsystem state(s) (..., n_s) from full state(s) (..., 12)."""
        return np.asarray(x, float)[..., list(self.state_indices)]

    def discretized(self, dt: float) -> Subsystem:
        """The same subsystem with its model discretized by ZOH."""
        return Subsystem(self.name, self.state_indices, self.input_index,
                         discretize(self.system, dt))


_LAYOUT: dict[str, tuple[tuple[int, ...], int]] = {
    "x": ((THETA, Q, VX, X), TAUY),
    "y": ((PHI, P, VY, Y), TAUX),
    "z": ((VZ, Z), FT),
    "yaw": ((PSI, R), TAUZ),
}
_OUTPUT: dict[str, int] = {"x": X, "y": Y, "z": Z, "yaw": PSI}


def subsystems(
    params: QuadrotorParams | None = None, dt: float | None = None
) -> dict[str, Subsystem]:
    """The four decoupled subsystems of the hover linearization (yaw ψ₀ = 0).

    They are exact sub-blocks of :func:`linearize` at zero yaw (the full model is block
    diagonal in this grouping), so nothing is approximated by splitting.

    Parameters
    ----------
    params : QuadrotorParams, optional
    dt : float, optional
        If given, each subsystem is discretized by ZOH with this sample time [s].

    Returns
    -------
    dict
        ``{"x": Subsystem, "y": ..., "z": ..., "yaw": ...}``.
    """
    full = linearize(params, yaw=0.0)
    out: dict[str, Subsystem] = {}
    for name in SUBSYSTEM_NAMES:
        idx, j = _LAYOUT[name]
        ix = list(idx)
        A = full.A[np.ix_(ix, ix)]
        B = full.B[ix, j : j + 1]
        C = np.zeros((1, len(ix)))
        C[0, ix.index(_OUTPUT[name])] = 1.0
        sys_ = LinearSystem(
            A, B, C, np.zeros((1, 1)), None,
            tuple(STATE_NAMES[i] for i in ix), (full.input_names[j],),
            (STATE_NAMES[_OUTPUT[name]],),
        )
        sub = Subsystem(name, tuple(idx), j, sys_)
        out[name] = sub.discretized(dt) if dt is not None else sub
    return out


def gather_states(x: ArrayLike, subs: dict[str, Subsystem]) -> dict[str, Array]:
    """Split full state(s) (..., 12) into subsystem states ``{name: (..., n_s)}``."""
    return {name: s.gather(x) for name, s in subs.items()}


def scatter_inputs(
    inputs: dict[str, float] | Sequence[float], subs: dict[str, Subsystem] | None = None
) -> Array:
    """Assemble subsystem inputs into the full deviation input ``[δft, τx, τy, τz]`` (4,).

    Parameters
    ----------
    inputs : dict or sequence
        ``{"x": τy, "y": τx, "z": δft, "yaw": τz}`` or the same in :data:`SUBSYSTEM_NAMES`
        order.
    subs : dict, optional
        Subsystems (for their input indices); default :func:`subsystems`.

    Returns
    -------
    ndarray, shape (4,)
        Deviation input; add :meth:`Quadrotor.hover_input` for the absolute input.
    """
    subs = subs or subsystems()
    if not isinstance(inputs, dict):
        seq = list(inputs)
        if len(seq) != len(SUBSYSTEM_NAMES):
            raise ValueError(f"expected {len(SUBSYSTEM_NAMES)} subsystem inputs, got {len(seq)}")
        inputs = dict(zip(SUBSYSTEM_NAMES, seq, strict=True))
    du = np.zeros(NU)
    for name, val in inputs.items():
        if name not in subs:
            raise ValueError(f"unknown subsystem {name!r}; expected one of {SUBSYSTEM_NAMES}")
        du[subs[name].input_index] = float(val)
    return du


def full_discrete(params: QuadrotorParams | None, dt: float) -> LinearSystem:
    """Full 12-state hover model discretized with ZOH at sample time ``dt`` [s]."""
    return discretize(linearize(params), dt)
