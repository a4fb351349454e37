"""Default weights that scale with the vehicle: Bryson's rule from its limits, with a bandwidth cap.

The paper's weights ``Q = I``, ``R = I`` (:func:`paper_weights`) mix units: on a 30 g
vehicle a unit torque weight on N·m makes control nearly free and the loop very fast.
:func:`vehicle_weights` is the default design for any vehicle:

1. **Characteristic values** (:func:`characteristic_values`): every state and input gets
   the size of a "large" value in its own unit — tilt, body rates and speeds from the
   vehicle's state box (:func:`quadmpc.constraints.vehicle_state_box`), the inputs' half
   ranges from its input box (:func:`quadmpc.constraints.vehicle_input_box`), and two
   characteristic lengths that no box gives: a position error ``length`` (0.3 m) and a
   heading error ``heading`` (0.5 rad).
2. **Bryson's rule** (:func:`bryson_weights`): ``Q = diag(1/x_c²)``, ``R = diag(1/u_c²)``
   per subsystem, so every term of the cost is unit-free and of order one at the limits.
3. **Bandwidth cap**: in each subsystem, if the fastest closed-loop pole of the LQR at the
   sample time (continuous equivalent ``|ln z| / Ts``) exceeds ``max_bandwidth``, ``R`` is
   multiplied by the factor (found by bisection) that brings it to the cap. The default cap
   is ``1 / (2 (τ_m + Ts))``, with ``τ_m`` the motor lag (0 without one): the loop's delay
   (the lag, plus half a sample of hold and up to half a sample of computation) then costs
   at most about 30° of phase at the fastest pole. This is what keeps the Crazyflie's 72 ms
   motor lag flyable with a lag-blind controller.

On the presets (``docs/parameters.md``) this gives translation loops whose slowest pole
lies between 2.5 and 6 rad/s and damping ratios of at least 0.6 on every pole, for a
30 g and a 1 kg vehicle alike (``tests/test_weights.py`` checks the band).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, vehicle_input_box, vehicle_state_box
from quadmpc.control.lqr import dlqr, validate_weights
from quadmpc.linear.hover import SUBSYSTEM_NAMES, subsystems
from quadmpc.linear.lti import Scaling, check_ab
from quadmpc.vehicles.model import NU, NX, PSI, X, Y, Z
from quadmpc.vehicles.params import QuadrotorParams

__all__ = [
    "Weights",
    "bryson_weights",
    "characteristic_values",
    "closed_loop_poles",
    "paper_weights",
    "scaled_dlqr",
    "vehicle_weights",
]

Array = NDArray[np.float64]

_SUBS = subsystems()  # the layout (state and input indices) does not depend on the vehicle


@dataclass(frozen=True)
class Weights:
    """Per-subsystem LQR/MPC weights, as :class:`~quadmpc.control.lqr.LQRController` and the
    MPCs take them (``Q=weights.Q, R=weights.R``).

    Parameters
    ----------
    Q : dict of str to ndarray
        ``{"x": (4, 4), "y": (4, 4), "z": (2, 2), "yaw": (2, 2)}``, in the subsystem's
        state order (see :mod:`quadmpc.linear`), symmetric positive semidefinite.
    R : dict of str to ndarray
        ``{"x": (1, 1), ...}``: weight on the subsystem's input, positive.
    """

    Q: dict[str, Array]
    R: dict[str, Array]

    def __post_init__(self) -> None:
        for label, W in (("Q", self.Q), ("R", self.R)):
            if not isinstance(W, dict) or set(W) != set(SUBSYSTEM_NAMES):
                raise ValueError(f"Weights.{label} must be a dict with the keys "
                                 f"{list(SUBSYSTEM_NAMES)}")
        q: dict[str, Array] = {}
        r: dict[str, Array] = {}
        for name in SUBSYSTEM_NAMES:
            q[name], r[name] = validate_weights(self.Q[name], self.R[name],
                                                len(_SUBS[name].state_indices), 1)
        object.__setattr__(self, "Q", q)
        object.__setattr__(self, "R", r)

    def full(self) -> tuple[Array, Array]:
        """The same weights on the full model: ``Q`` (12, 12), ``R`` (4, 4), block diagonal."""
        Q = np.zeros((NX, NX))
        R = np.zeros((NU, NU))
        for name, sub in _SUBS.items():
            idx = list(sub.state_indices)
            Q[np.ix_(idx, idx)] = self.Q[name]
            R[sub.input_index, sub.input_index] = self.R[name][0, 0]
        return Q, R


def paper_weights() -> Weights:
    """The paper's preset ``Q = I``, ``R = I`` on every subsystem."""
    return Weights({n: np.eye(len(s.state_indices)) for n, s in _SUBS.items()},
                   {n: np.eye(1) for n in _SUBS})


def _positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def characteristic_values(
    params: QuadrotorParams,
    *,
    state_box: Box | None = None,
    input_box: Box | None = None,
    length: float = 0.3,
    heading: float = 0.5,
) -> tuple[Array, Array]:
    """Characteristic size of every state and input of a vehicle (the scales of Bryson's rule).

    Parameters
    ----------
    params : QuadrotorParams
    state_box : Box, optional
        12-state box; default :func:`~quadmpc.constraints.vehicle_state_box`.
    input_box : Box, optional
        Deviation input box; default :func:`~quadmpc.constraints.vehicle_input_box`.
    length : float
        Characteristic position error [m] (for x, y, z; positions have no box).
    heading : float
        Characteristic heading error [rad] (ψ has no box).

    Returns
    -------
    x_char : ndarray, shape (12,)
        ``min(|lower|, upper)`` of the state box, with ``length`` for the positions and
        ``heading`` for ψ; any other state the box leaves unbounded also gets ``length``
        [SI units of each state].
    u_char : ndarray, shape (4,)
        ``min(|lower|, upper)`` of the input box [N, N·m].
    """
    length = _positive("length", length)
    heading = _positive("heading", heading)
    ub = vehicle_input_box(params) if input_box is None else input_box
    sb = vehicle_state_box(params, ub) if state_box is None else state_box
    if sb.dim != NX or ub.dim != NU:
        raise ValueError(f"state_box must have {NX} states and input_box {NU} inputs, "
                         f"got {sb.dim} and {ub.dim}")
    x_c = np.minimum(-sb.lower, sb.upper)
    u_c = np.minimum(-ub.lower, ub.upper)
    if np.any(x_c <= 0) or np.any(u_c <= 0) or not np.all(np.isfinite(u_c)):
        raise ValueError("the boxes must contain the hover point strictly and bound every input")
    x_c[[X, Y, Z]] = length
    x_c[PSI] = heading
    x_c = np.where(np.isfinite(x_c), x_c, length)
    return x_c, u_c


def bryson_weights(x_char: ArrayLike, u_char: ArrayLike) -> Weights:
    """Bryson's rule ``Q = diag(1/x_c²)``, ``R = diag(1/u_c²)``, split into the subsystems.

    Parameters
    ----------
    x_char : array_like, shape (12,)
        Characteristic state sizes (positive, finite) [SI].
    u_char : array_like, shape (4,)
        Characteristic input sizes on ``[δft, τx, τy, τz]`` [N, N·m].
    """
    xc = np.asarray(x_char, float).reshape(-1)
    uc = np.asarray(u_char, float).reshape(-1)
    if xc.shape != (NX,) or uc.shape != (NU,):
        raise ValueError(f"x_char must have {NX} and u_char {NU} entries, got {xc.size} and "
                         f"{uc.size}")
    if not (np.all(np.isfinite(xc)) and np.all(np.isfinite(uc)) and np.all(xc > 0)
            and np.all(uc > 0)):
        raise ValueError("characteristic values must be positive and finite")
    Q = {n: np.diag(1.0 / xc[list(s.state_indices)] ** 2) for n, s in _SUBS.items()}
    R = {n: np.array([[1.0 / uc[s.input_index] ** 2]]) for n, s in _SUBS.items()}
    return Weights(Q, R)


def scaled_dlqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike,
                scaling: Scaling) -> tuple[Array, Array]:
    """:func:`~quadmpc.control.lqr.dlqr` solved in scaled units and mapped back.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like, shape (n, n)
    R : array_like, shape (m, m)
    scaling : Scaling
        Units for the solve (e.g. :meth:`Scaling.from_bounds` of the characteristic values).

    Returns
    -------
    K : ndarray, shape (m, n)
        Gain in the original units, ``u = K x``.
    P : ndarray, shape (n, n)
        DARE solution in the original units.
    """
    A, B = check_ab(A, B)
    Qm, Rm = validate_weights(Q, R, A.shape[0], B.shape[1])
    As, Bs = scaling.system(A, B)
    Qs, Rs = scaling.weights(Qm, Rm)
    Ks, Ps = dlqr(As, Bs, Qs, Rs)
    return scaling.unscale_gain(Ks), scaling.unscale_cost(Ps)


def closed_loop_poles(params: QuadrotorParams, dt: float,
                      weights: Weights) -> dict[str, Array]:
    """Continuous-equivalent closed-loop poles ``ln(z) / dt`` of each subsystem's LQR.

    Parameters
    ----------
    params : QuadrotorParams
    dt : float
        Sample time [s].
    weights : Weights

    Returns
    -------
    dict of str to ndarray
        ``{"x": (4,) complex, ...}`` [rad/s]; ``abs`` is the natural frequency,
        ``−real/abs`` the damping ratio.
    """
    dt = _positive("dt", dt)
    out: dict[str, Array] = {}
    for name, sub in subsystems(params, dt).items():
        A, B = sub.system.A, sub.system.B
        q = np.diag(weights.Q[name])
        scale = Scaling.from_bounds(np.where(q > 0, 1.0 / np.sqrt(np.where(q > 0, q, 1.0)), 1.0),
                                    1.0 / np.sqrt(np.diag(weights.R[name])))
        K, _ = scaled_dlqr(A, B, weights.Q[name], weights.R[name], scale)
        out[name] = np.log(np.linalg.eigvals(A + B @ K).astype(complex)) / dt
    return out


def _fastest(A: Array, B: Array, Q: Array, R: Array, dt: float, scale: Scaling) -> float:
    K, _ = scaled_dlqr(A, B, Q, R, scale)
    z = np.linalg.eigvals(A + B @ K).astype(complex)
    return float(np.max(np.abs(np.log(z)))) / dt


def vehicle_weights(
    params: QuadrotorParams,
    dt: float,
    *,
    state_box: Box | None = None,
    input_box: Box | None = None,
    length: float = 0.3,
    heading: float = 0.5,
    max_bandwidth: float | None = None,
) -> Weights:
    """The default weight design for a vehicle at sample time ``dt`` (see the module docstring).

    Parameters
    ----------
    params : QuadrotorParams
    dt : float
        Controller sample time [s].
    state_box, input_box : Box, optional
        Boxes that give the characteristic values (default: the vehicle's own).
    length, heading : float
        Characteristic position error [m] and heading error [rad].
    max_bandwidth : float, optional
        Cap on every closed-loop pole's natural frequency [rad/s]; default
        ``1 / (2 (motor_tau + dt))`` (``motor_tau`` counted as 0 when ``None``).

    Returns
    -------
    Weights
        Bryson weights with ``R`` raised per subsystem where the cap requires it.
    """
    dt = _positive("dt", dt)
    if max_bandwidth is None:
        cap = 1.0 / (2.0 * ((params.motor_tau or 0.0) + dt))
    else:
        cap = _positive("max_bandwidth", max_bandwidth)
    x_c, u_c = characteristic_values(params, state_box=state_box, input_box=input_box,
                                     length=length, heading=heading)
    base = bryson_weights(x_c, u_c)
    R: dict[str, Array] = {}
    for name, sub in subsystems(params, dt).items():
        A, B = sub.system.A, sub.system.B
        Q, R0 = base.Q[name], base.R[name]
        scale = Scaling.from_bounds(x_c[list(sub.state_indices)], u_c[[sub.input_index]])
        if _fastest(A, B, Q, R0, dt, scale) <= cap:
            R[name] = R0
            continue
        lo, hi = 0.0, 1.0  # log10 of the factor on R: find hi with the fastest pole <= cap
        while _fastest(A, B, Q, R0 * 10.0**hi, dt, scale) > cap:
            lo, hi = hi, 2.0 * hi
            if hi > 64:
                raise ValueError(f"subsystem {name!r}: no input weight brings the fastest "
                                 f"closed-loop pole below max_bandwidth = {cap:.4g} rad/s")
        for _ in range(24):  # log10 of the factor to within hi / 2**24
            mid = 0.5 * (lo + hi)
            if _fastest(A, B, Q, R0 * 10.0**mid, dt, scale) > cap:
                lo = mid
            else:
                hi = mid
        R[name] = R0 * 10.0**hi
    return Weights(base.Q, R)
