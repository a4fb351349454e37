"""The simulated vehicle: the quadrotor model, its actuators and the integrator.

A :class:`Plant` is a :class:`~quadmpc.vehicles.model.Quadrotor` (eqs 1–7) plus :class:`Actuators`
(rotor-speed limits, per-rotor effectiveness, first-order motor lag), an optional linear
body-frame rotor drag, and fixed-step classical RK4. :meth:`Plant.advance` holds a command
for one interval and returns the next state with the input the rotors delivered. Frame and
units: NED (z down), SI; inputs absolute ``[ft, τx, τy, τz]`` [N, N·m].

Every plant steps through the one integrator, :func:`~quadmpc.vehicles.rk4.rk4`. The
nonlinear model is evaluated on Python floats through
:func:`~quadmpc.vehicles.dynamics.equations_of_motion` (numpy's per-call overhead would
dominate on 12-element vectors), with the rotor drag and the world's forces as terms; the
linear model and plants whose ``Quadrotor.f`` is overridden are evaluated on arrays through
:meth:`Plant.f`. ``tests/test_sim.py`` checks the two agree to 1e-12 on random states and
inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.vehicles.dynamics import (
    Rhs,
    RigidBody,
    Term,
    body_drag_force,
    sum_terms,
    vehicle_rhs,
)
from quadmpc.vehicles.model import NU, NX, Quadrotor
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.rk4 import ExtraRate, rk4

__all__ = ["Actuators", "Disturbance", "Plant", "disturbance_term"]

Array = NDArray[np.float64]
Disturbance = Callable[[float, Array], tuple[ArrayLike, ArrayLike]]
"""``disturbance(t, x) -> (force (3,) [N] inertial NED, torque (3,) [N·m] body)``.

An object that also has a ``term`` attribute (a :data:`~quadmpc.vehicles.dynamics.Term`) or a
``scalar(t, vx, vy, vz) -> (Fx, Fy, Fz, Tx, Ty, Tz)`` method (the same numbers on floats, see
:mod:`quadmpc.world`) is evaluated through it (see :func:`disturbance_term`)."""


@dataclass(frozen=True)
class Actuators:
    """What the rotors can deliver of a command.

    Parameters
    ----------
    saturation : bool
        Clip each commanded squared rotor speed ``M⁻¹ u`` to ``[0, ω_max²]``.
    effectiveness : 4 floats, optional
        Fraction in (0, 1] of its thrust ``b ω²`` and reaction torque ``d ω²`` each rotor
        delivers (a weak motor); the allocation ``M⁻¹`` does not know. Default: all 1.
    motor_tau : float, optional
        First-order rotor-speed lag ``ω̇ = (ω_cmd − ω)/τ`` [s]; ``None``: rotors follow the
        command instantly.
    """

    saturation: bool = True
    effectiveness: tuple[float, float, float, float] | None = None
    motor_tau: float | None = None

    def __post_init__(self) -> None:
        if self.effectiveness is not None:
            eff = np.asarray(self.effectiveness, dtype=float)
            if eff.shape != (NU,) or not np.all(np.isfinite(eff)) or np.any(eff <= 0) \
                    or np.any(eff > 1):
                raise ValueError("rotor_effectiveness must be 4 numbers in (0, 1], got "
                                 f"{self.effectiveness!r}")
            object.__setattr__(self, "effectiveness", tuple(float(v) for v in eff))
        tau = self.motor_tau
        if tau is not None and not (isinstance(tau, (int, float)) and math.isfinite(tau)
                                    and tau > 0):
            raise ValueError(f"motor_tau must be a positive time constant in seconds, got "
                             f"{tau!r}")


class Plant:
    """Quadrotor + actuators + RK4: the vehicle :func:`~quadmpc.sim.simulate` flies.

    Parameters
    ----------
    quadrotor : Quadrotor or QuadrotorParams, optional
        The rigid-body model (default: the Bresciani parameters).
    actuators : Actuators, optional
        Rotor limits, effectiveness and lag (default: saturating, ideal, no lag).
    linear : bool
        Integrate the continuous hover linearization ``ẋ = A x + B (u − ū)`` (about hover at
        the origin, yaw 0) instead of the nonlinear model.
    substeps : int
        RK4 steps per :meth:`advance` (integration step ``dt / substeps``).
    drag : 3 floats, optional
        Linear rotor drag ``F_body = −diag(kx, ky, kz) · v_body`` [N per m/s], ``v_body =
        Rᵀ v``; default ``params.drag`` when the parameters carry it, else zero. In the
        linear model it enters as ``−diag(k) v / m`` (its linearization at hover, yaw 0).

    Attributes
    ----------
    rotor_speeds : ndarray, shape (4,) or None
        Rotor speeds [rad/s] with the motor-lag model (after :meth:`reset`: hover speed).
    """

    def __init__(self, quadrotor: Quadrotor | QuadrotorParams | None = None,
                 actuators: Actuators | None = None, *, linear: bool = False,
                 substeps: int = 5, drag: ArrayLike | None = None) -> None:
        if quadrotor is None:
            quadrotor = Quadrotor()
        elif isinstance(quadrotor, QuadrotorParams):
            quadrotor = Quadrotor(quadrotor)
        if not isinstance(quadrotor, Quadrotor):
            raise TypeError(f"quadrotor must be a Quadrotor or QuadrotorParams, got "
                            f"{type(quadrotor).__name__}")
        if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.quadrotor = quadrotor
        self.params: QuadrotorParams = quadrotor.params
        self.actuators = Actuators() if actuators is None else actuators
        self.linear = bool(linear)
        self.substeps = int(substeps)
        k = getattr(self.params, "drag", (0.0, 0.0, 0.0)) if drag is None else drag
        kd = np.asarray(k, dtype=float)
        if kd.shape != (3,) or not np.all(np.isfinite(kd)) or np.any(kd < 0):
            raise ValueError(f"drag must be 3 finite numbers >= 0 [N per m/s], got {k!r}")
        self.drag: Array = kd
        prm = self.params
        self.mixing: Array = quadrotor.mixing
        self.mixing_inverse: Array = quadrotor.mixing_inverse
        eff = self.actuators.effectiveness
        self._m_act = self.mixing if eff is None else self.mixing * np.asarray(eff)[None, :]
        self._w_max = prm.omega_max**2
        # the clip's bounds as arrays (a ufunc with a Python float operand costs more)
        self._w_lo, self._w_hi = np.zeros(4), np.full(4, self._w_max)
        self.u_hover: Array = quadrotor.hover_input()
        self._i_diag = np.array([prm.Ix, prm.Iy, prm.Iz])
        self._has_drag = bool(np.any(kd != 0))
        self._lin: tuple[Array, Array] | None = None
        if self.linear:
            from quadmpc.linear.hover import linearize

            lin = linearize(prm)
            self._lin = (lin.A, lin.B)
        # on floats: the model's own equations, unless linear or a subclass overrides f
        self._body: RigidBody | None = (
            RigidBody.of(prm) if not self.linear and type(quadrotor).f is Quadrotor.f
            else None)
        self.rotor_speeds: Array | None = None
        self.reset()

    # ----------------------------------------------------------------- model
    @property
    def motor_tau(self) -> float | None:
        """First-order rotor lag [s] (``None``: none)."""
        return self.actuators.motor_tau

    def reset(self) -> None:
        """Put the rotors back at hover speed (motor-lag model); call before each run."""
        if self.actuators.motor_tau is not None:
            self.rotor_speeds = np.full(4, self.params.hover_rotor_speed)
        else:
            self.rotor_speeds = None

    def f(self, x: Array, u: Array) -> Array:
        """Continuous right-hand side ``ẋ`` (12,) of the plant without the world: the model
        (nonlinear or linear) plus rotor drag, at state ``x`` (12,) and input ``u`` (4,)."""
        if self._lin is not None:
            A_c, B_c = self._lin
            dx: Array = A_c @ x + B_c @ (u - self.u_hover)
            if self._has_drag:
                dx[6:9] -= self.drag * x[6:9] / self.params.m
            return dx
        dx = self.quadrotor.f(x, u)
        if self._has_drag:
            F = body_drag_force(self.drag, x[0], x[1], x[2], x[6], x[7], x[8], np)
            dx[6:9] += np.array(F) / self.params.m
        return dx

    def applied(self, u_cmd: Array) -> Array:
        """The input (4,) the rotors deliver for command ``u_cmd`` (4,) without lag."""
        # ndarray.dot is numpy's matrix-vector product (the same numbers as ``@``, less
        # call overhead)
        if self.actuators.saturation:
            w = self.mixing_inverse.dot(u_cmd)  # clip, as min/max (the same numbers, faster)
            ua: Array = self._m_act.dot(np.minimum(np.maximum(w, self._w_lo), self._w_hi))
            return ua
        if self.actuators.effectiveness is None:
            return u_cmd
        out: Array = self._m_act.dot(self.mixing_inverse.dot(u_cmd))
        return out

    # ----------------------------------------------------------------- step
    def advance(self, x: Array, u_cmd: Array, dt: float, *, t: float = 0.0,
                disturbance: Disturbance | None = None) -> tuple[Array, Array]:
        """Hold ``u_cmd`` for ``dt`` seconds from state ``x`` at time ``t``.

        Parameters
        ----------
        x : ndarray, shape (12,)
            State at ``t`` (NED, SI).
        u_cmd : ndarray, shape (4,)
            Commanded absolute input [N, N·m].
        dt : float
            Interval [s], integrated in ``substeps`` RK4 steps.
        t : float
            Start time [s] (seen by time-varying disturbances).
        disturbance : callable, optional
            External ``(t, x) -> (force, torque)`` (see :data:`Disturbance`).

        Returns
        -------
        x_next : ndarray, shape (12,)
            State at ``t + dt``; all NaN when the integration overflowed.
        u_applied : ndarray, shape (4,)
            What the rotors delivered at ``t`` (with motor lag: ``M_act ω(t)²``).
        """
        h = dt / self.substeps
        tau = self.actuators.motor_tau
        term = self._term(disturbance)
        if tau is not None and self.rotor_speeds is not None:
            omega = self.rotor_speeds
            w_cmd = self.mixing_inverse @ u_cmd
            if self.actuators.saturation:
                w_cmd = np.clip(w_cmd, 0.0, self._w_max)
            om_cmd = np.sqrt(np.maximum(w_cmd, 0.0))
            ua: Array = self._m_act @ (omega**2)
            c0, c1, c2, c3 = om_cmd.tolist()

            def lag(t: float, o: list[float]) -> tuple[float, ...]:
                return (c0 - o[0]) / tau, (c1 - o[1]) / tau, (c2 - o[2]) / tau, \
                    (c3 - o[3]) / tau

            out = self._integrate(self._lag_rhs(term), t, x.tolist(), h, lag,
                                  omega.tolist())
            if out is None:
                self.rotor_speeds = np.full(4, np.nan)
                return np.full(NX, np.nan), ua
            self.rotor_speeds = np.array(out[1], dtype=float)
            return np.array(out[0], dtype=float), ua
        ua = self.applied(u_cmd)
        if self._body is not None:
            f = vehicle_rhs(self._body, ua.tolist(), term)
        else:
            f = self._array_rhs(ua, term)
        out = self._integrate(f, t, x.tolist(), h)
        return (np.full(NX, np.nan) if out is None else np.array(out[0], dtype=float)), ua

    def _integrate(self, f: Rhs, t: float, x: list[float], h: float,
                   rate: ExtraRate | None = None, y: list[float] | None = None,
                   ) -> tuple[list[Any], list[float] | None] | None:
        """:func:`~quadmpc.vehicles.rk4.rk4` over one interval; ``None`` when it blew up."""
        try:
            return rk4(f, t, x, h, self.substeps, rate, y)
        except (ValueError, OverflowError, ZeroDivisionError):  # math.cos(inf) and the like
            return None

    def _term(self, disturbance: Disturbance | None) -> Term | None:
        """The plant's rotor drag and the disturbance as one force/torque term on floats
        (the array path adds the drag in :meth:`f`, so it gets the disturbance only)."""
        if disturbance is None and not self._has_drag:
            return None
        terms: list[Term] = []
        if self._has_drag and self._body is not None:
            k = tuple(self.drag.tolist())

            def drag(t: float, phi: float, th: float, psi: float, p: float, q: float,
                     r: float, vx: float, vy: float, vz: float, px: float, py: float,
                     pz: float) -> tuple[float, ...]:
                return (*body_drag_force(k, phi, th, psi, vx, vy, vz), 0.0, 0.0, 0.0)

            terms.append(drag)
        if disturbance is not None:
            terms.append(disturbance_term(disturbance))
        return sum_terms(terms)

    def _array_rhs(self, u: Array, term: Term | None) -> Rhs:
        """The right-hand side through :meth:`f` on arrays (the linear model, or a
        ``Quadrotor`` whose ``f`` is overridden) under the held input ``u`` (4,)."""

        def rhs(t: float, *s: Any) -> Array:
            return self._array_derivative(t, s[:NX], u, term)

        return rhs

    def _array_derivative(self, t: float, s: Sequence[float], u: Array,
                          term: Term | None) -> Array:
        """:meth:`f` (12,) at the state ``s`` (12 floats) plus the term's force and torque."""
        dx = self.f(np.array(s, dtype=float), u)
        if term is not None:
            F0, F1, F2, T0, T1, T2 = term(t, *s)
            dx[6:9] += np.array([F0, F1, F2]) / self.params.m
            dx[3:6] += np.array([T0, T1, T2]) / self._i_diag
        return dx

    def _lag_rhs(self, term: Term | None) -> Rhs:
        """The right-hand side with the rotor speeds ``ω`` (the further states of
        :func:`~quadmpc.vehicles.rk4.rk4`) delivering ``u = M_act ω²`` at every stage."""
        body = self._body
        if body is None:
            M = self._m_act

            def array_rhs(t: float, *s: Any) -> Array:
                o = np.array(s[NX])
                return self._array_derivative(t, s[:NX], M @ (o * o), term)

            return array_rhs
        (m00, m01, m02, m03), (m10, m11, m12, m13), (m20, m21, m22, m23), \
            (m30, m31, m32, m33) = self._m_act.tolist()
        eom, m, Ix, Iy, Iz = body.eom, body.m, body.Ix, body.Iy, body.Iz

        def rhs(t: float, phi: float, th: float, psi: float, p: float, q: float, r: float,
                vx: float, vy: float, vz: float, px: float, py: float, pz: float,
                o: list[float]) -> tuple[float, ...]:
            o0, o1, o2, o3 = o
            w0, w1, w2, w3 = o0 * o0, o1 * o1, o2 * o2, o3 * o3
            fx, fy, fz, mx, my, mz = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0) if term is None else \
                term(t, phi, th, psi, p, q, r, vx, vy, vz, px, py, pz)
            return eom(phi, th, psi, p, q, r, vx, vy, vz,
                       (m00 * w0 + m01 * w1 + m02 * w2 + m03 * w3) / m,
                       (m10 * w0 + m11 * w1 + m12 * w2 + m13 * w3) / Ix,
                       (m20 * w0 + m21 * w1 + m22 * w2 + m23 * w3) / Iy,
                       (m30 * w0 + m31 * w1 + m32 * w2 + m33 * w3) / Iz,
                       fx / m, fy / m, fz / m, mx / Ix, my / Iy, mz / Iz)

        return rhs

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly description (for run metadata)."""
        return {"linear": self.linear, "substeps": self.substeps,
                "rotor_saturation": self.actuators.saturation,
                "rotor_effectiveness": (None if self.actuators.effectiveness is None
                                        else list(self.actuators.effectiveness)),
                "motor_tau": self.actuators.motor_tau, "drag": self.drag.tolist()}


def disturbance_term(disturbance: Disturbance) -> Term:
    """A :data:`Disturbance` as a force/torque term on floats (see
    :data:`~quadmpc.vehicles.dynamics.Term`): its ``term`` attribute where it has one (a
    :class:`~quadmpc.world.StageForcing`), else through its ``scalar(t, vx, vy, vz)`` method,
    else called on the stage state as an array (12,)."""
    term: Term | None = getattr(disturbance, "term", None)
    if term is not None:
        return term
    scalar = getattr(disturbance, "scalar", None)
    if scalar is not None:
        def fast(t: float, phi: float, th: float, psi: float, p: float, q: float, r: float,
                 vx: float, vy: float, vz: float, px: float, py: float, pz: float
                 ) -> tuple[float, ...]:
            out: tuple[float, ...] = scalar(t, vx, vy, vz)
            return out

        return fast

    def called(t: float, *s: float) -> tuple[float, ...]:
        F, T = disturbance(t, np.array(s, dtype=float))
        F0, F1, F2 = np.asarray(F, float).reshape(-1).tolist()
        T0, T1, T2 = np.asarray(T, float).reshape(-1).tolist()
        return F0, F1, F2, T0, T1, T2

    return called


def check_state_shape(x: Array) -> None:
    """Raise ``ValueError`` unless ``x`` is a finite (12,) state."""
    if x.shape != (NX,):
        raise ValueError(f"x0 has shape {x.shape} but should be ({NX},)")
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 must be finite")
