"""Linear time-invariant systems: the state-space type, ZOH discretization, actuator lag, scaling.

Generic tools, independent of the quadrotor: :class:`LinearSystem` (continuous or discrete),
:func:`discretize` (zero-order hold), :func:`add_actuator_lag` (first-order input lag as
extra states) and :class:`Scaling` (diagonal change of units for well-conditioned DAREs
and QPs). :mod:`quadmpc.linear` builds the quadrotor's hover model with them and
re-exports them, so ``from quadmpc.linear import LinearSystem`` keeps working.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

__all__ = ["LinearSystem", "Scaling", "add_actuator_lag", "check_ab", "discretize"]

Array = NDArray[np.float64]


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
