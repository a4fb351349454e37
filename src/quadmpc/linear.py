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
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from .model import (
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
from .params import QuadrotorParams

__all__ = [
    "SUBSYSTEM_NAMES",
    "LinearSystem",
    "Scaling",
    "Subsystem",
    "add_actuator_lag",
    "check_ab",
    "discretize",
    "full_discrete",
    "gather_states",
    "linearize",
    "numerical_jacobian",
    "scatter_inputs",
    "subsystems",
]

Array = NDArray[np.float64]

SUBSYSTEM_NAMES: tuple[str, ...] = ("x", "y", "z", "yaw")


def check_ab(A: ArrayLike, B: ArrayLike) -> tuple[Array, Array]:
    """Validate a state-space pair and return it as float arrays.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)

    Raises
    ------
    ValueError
        Wrong shapes (the message gives the expected one) or non-finite entries.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"A has shape {A.shape} but should be (n, n)")
    n = A.shape[0]
    if B.ndim != 2 or B.shape[0] != n:
        raise ValueError(f"B has shape {B.shape} but should be ({n}, m)")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ValueError("A and B must be finite")
    return A, B


@dataclass(frozen=True)
class LinearSystem:
    """A linear time-invariant system ``ẋ = A x + B u`` (continuous) or ``x⁺ = A x + B u``.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)
        Output matrix (``y = C x + D u``).
    D : ndarray, shape (p, m)
    dt : float or None
        Sample time [s]; ``None`` for a continuous-time system.
    state_names, input_names, output_names : tuple of str
    """

    A: Array
    B: Array
    C: Array
    D: Array
    dt: float | None = None
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        A, B, C, D = (np.asarray(M, float) for M in (self.A, self.B, self.C, self.D))
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError(f"A has shape {A.shape} but should be (n, n)")
        n = A.shape[0]
        if B.ndim != 2 or B.shape[0] != n:
            raise ValueError(f"B has shape {B.shape} but should be ({n}, m)")
        if C.ndim != 2 or C.shape[1] != n:
            raise ValueError(f"C has shape {C.shape} but should be (p, {n})")
        if D.shape != (C.shape[0], B.shape[1]):
            raise ValueError(f"D has shape {D.shape} but should be {(C.shape[0], B.shape[1])}")
        if self.dt is not None and not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a positive finite sample time or None, got {self.dt!r}")
        for M in (A, B, C, D):
            if not np.all(np.isfinite(M)):
                raise ValueError("system matrices must be finite (found NaN or inf)")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)
        for attr, count, prefix in (
            ("state_names", n, "x"),
            ("input_names", B.shape[1], "u"),
            ("output_names", C.shape[0], "y"),
        ):
            names = tuple(getattr(self, attr))
            if not names:
                names = tuple(f"{prefix}{i}" for i in range(count))
            if len(names) != count:
                raise ValueError(f"{attr} has {len(names)} entries but the system has {count}")
            object.__setattr__(self, attr, names)

    @property
    def n(self) -> int:
        """Number of states."""
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        """Number of inputs."""
        return int(self.B.shape[1])

    @property
    def is_discrete(self) -> bool:
        """True for a sampled (discrete-time) system."""
        return self.dt is not None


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


def discretize(system: LinearSystem, dt: float) -> LinearSystem:
    """Zero-order-hold discretization via the block matrix exponential.

    ``exp([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]``.

    Parameters
    ----------
    system : LinearSystem
        Continuous-time system.
    dt : float
        Sample time [s], positive.

    Returns
    -------
    LinearSystem
        Discrete-time system with ``dt`` set.
    """
    if system.is_discrete:
        raise ValueError("system is already discrete (dt is set); pass a continuous system")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive finite sample time in seconds, got {dt!r}")
    n, m = system.n, system.m
    M = np.zeros((n + m, n + m))
    M[:n, :n] = system.A
    M[:n, n:] = system.B
    E = scipy.linalg.expm(M * dt)
    return LinearSystem(
        E[:n, :n], E[:n, n:], system.C, system.D, float(dt),
        system.state_names, system.input_names, system.output_names,
    )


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


def add_actuator_lag(system: LinearSystem, tau: float, dt: float | None = None) -> LinearSystem:
    """Augment a system with a first-order lag on each input, optionally discretized.

    The applied input ``u_a`` follows the commanded input ``u_c`` as
    ``u̇_a = (u_c − u_a) / τ``, so the augmented system is::

        d/dt [x; u_a] = [[A, B], [0, −I/τ]] [x; u_a] + [0; I/τ] u_c.

    Its state is ``[x; u_a]`` (the applied input is a state), its input (the decision of
    a controller) is ``u_c``. With ``dt`` the augmented system is discretized by ZOH on
    ``u_c`` (block matrix exponential), which is exact for the joint plant and lag: the
    lagged input varies within a sample and that is accounted for. For a scalar
    integrator ``ẋ = u_a`` the result is, with ``a = e^{−dt/τ}``::

        u_a⁺ = a u_a + (1 − a) u_c,  x⁺ = x + τ (1 − a) u_a + (dt − τ (1 − a)) u_c.

    A plant whose rotor *speeds* lag with time constant τ (the simulator's ``motor_tau``)
    has, in the hover linearization, exactly this lag on ``[δft, τx, τy, τz]``: the inputs
    are a fixed linear map of the rotor-speed deviations.

    Parameters
    ----------
    system : LinearSystem
        Continuous-time system (``dt`` unset), ``n`` states, ``m`` inputs.
    tau : float
        Lag time constant [s], positive.
    dt : float, optional
        Sample time [s]; if given the result is discrete.

    Returns
    -------
    LinearSystem
        ``n + m`` states (names: the system's, then ``"<input>_applied"``), ``m`` inputs
        (``"<input>_cmd"``), the same outputs (``C`` padded with zeros; ``D`` zero).

    Raises
    ------
    ValueError
        A discrete ``system`` (the exact joint discretization needs the continuous ``A``),
        or ``tau``/``dt`` not positive and finite.
    """
    if system.is_discrete:
        raise ValueError(
            "system is already discrete; pass the continuous system (e.g. a Subsystem before "
            "discretized()) and dt, so that plant and lag are discretized together exactly"
        )
    if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not (
            np.isfinite(tau) and tau > 0):
        raise ValueError(f"tau must be a positive finite time constant in seconds, got {tau!r}")
    n, m = system.n, system.m
    A = np.zeros((n + m, n + m))
    A[:n, :n] = system.A
    A[:n, n:] = system.B
    A[n:, n:] = -np.eye(m) / tau
    B = np.zeros((n + m, m))
    B[n:, :] = np.eye(m) / tau
    C = np.hstack([system.C, np.zeros((system.C.shape[0], m))])
    if np.any(system.D != 0.0):
        raise ValueError("system has a direct feed-through D; the lagged system would need "
                         "D acting on the applied input, which is not supported")
    lagged = LinearSystem(
        A, B, C, np.zeros_like(system.D), None,
        (*system.state_names, *(f"{u}_applied" for u in system.input_names)),
        tuple(f"{u}_cmd" for u in system.input_names), system.output_names,
    )
    return discretize(lagged, dt) if dt is not None else lagged


@dataclass(frozen=True)
class Scaling:
    """Diagonal change of units ``x = Sx x̃``, ``u = Su ũ`` for well-conditioned problems.

    A 30 g vehicle has input entries of ``B`` around ``1/Ix ≈ 7e4`` and torques of a few
    mN·m; solving the DARE or a QP in scaled units (states and inputs of order one, e.g.
    divided by their bounds) and mapping back gives the same solution with better
    conditioning. In scaled units::

        Ã = Sx⁻¹ A Sx,  B̃ = Sx⁻¹ B Su,  Q̃ = Sx Q Sx,  R̃ = Su R Su,

    and back: ``P = Sx⁻¹ P̃ Sx⁻¹`` (the cost ``xᵀPx`` is unit-free) and ``K = Su K̃ Sx⁻¹``
    (``u = K x`` ⇔ ``ũ = K̃ x̃``).

    Parameters
    ----------
    state : ndarray, shape (n,)
        ``diag(Sx)``: the size of one scaled unit of each state, in its own unit.
    input : ndarray, shape (m,)
        ``diag(Su)``: the same for the inputs.
    """

    state: Array
    input: Array

    def __post_init__(self) -> None:
        for name in ("state", "input"):
            v = np.asarray(getattr(self, name), float).reshape(-1)
            if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"Scaling.{name} must be positive finite numbers, got {v!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def from_bounds(cls, state_bound: ArrayLike, input_bound: ArrayLike,
                    fallback: float = 1.0) -> Scaling:
        """Scales from bounds (e.g. box half-widths); infinite or zero bounds get ``fallback``.

        Parameters
        ----------
        state_bound : array_like, shape (n,)
        input_bound : array_like, shape (m,)
        fallback : float
            Scale for unbounded coordinates (in their unit).
        """
        def pick(v: ArrayLike) -> Array:
            a = np.abs(np.asarray(v, float).reshape(-1))
            return np.where(np.isfinite(a) & (a > 0), a, fallback)
        return cls(pick(state_bound), pick(input_bound))

    def _check(self, n: int, m: int) -> None:
        if self.state.size != n or self.input.size != m:
            raise ValueError(f"Scaling has {self.state.size} state and {self.input.size} input "
                             f"scales but the problem has {n} states and {m} inputs")

    def system(self, A: ArrayLike, B: ArrayLike) -> tuple[Array, Array]:
        """``(Ã, B̃)`` in scaled units."""
        A, B = check_ab(A, B)
        self._check(A.shape[0], B.shape[1])
        sx, su = self.state, self.input
        return A * sx[None, :] / sx[:, None], B * su[None, :] / sx[:, None]

    def weights(self, Q: ArrayLike, R: ArrayLike) -> tuple[Array, Array]:
        """``(Q̃, R̃)`` in scaled units (``Q`` (n, n), ``R`` (m, m))."""
        Q = np.asarray(Q, float)
        R = np.asarray(R, float)
        self._check(Q.shape[0], R.shape[0])
        sx, su = self.state, self.input
        return Q * np.outer(sx, sx), R * np.outer(su, su)

    def unscale_cost(self, P_scaled: ArrayLike) -> Array:
        """``P = Sx⁻¹ P̃ Sx⁻¹`` (n, n)."""
        P = np.asarray(P_scaled, float)
        return P / np.outer(self.state, self.state)

    def unscale_gain(self, K_scaled: ArrayLike) -> Array:
        """``K = Su K̃ Sx⁻¹`` (m, n)."""
        K = np.asarray(K_scaled, float)
        return K * self.input[:, None] / self.state[None, :]
