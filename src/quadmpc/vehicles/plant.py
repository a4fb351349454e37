"""The simulated vehicle: the quadrotor model, its actuators and the integrator.

A :class:`Plant` is a :class:`~quadmpc.vehicles.model.Quadrotor` (eqs 1–7) plus :class:`Actuators`
(rotor-speed limits, per-rotor effectiveness, first-order motor lag), an optional linear
body-frame rotor drag, and fixed-step classical RK4. :meth:`Plant.advance` holds a command
for one interval and returns the next state with the input the rotors delivered. Frame and
units: NED (z down), SI; inputs absolute ``[ft, τx, τy, τz]`` [N, N·m].

Two integrators give the same numbers: a scalar one on Python floats (``math``; numpy's
per-call overhead dominates on 12-element vectors) used for the nonlinear model, and an array
one through :meth:`Plant.f` used for the linear model and for plants whose ``Quadrotor.f`` is
overridden. Both evaluate the same RK4 stages in the same order; ``tests/test_sim.py`` checks
they agree to 1e-12 on random states and inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.vehicles.model import NU, NX, Quadrotor
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.rk4 import ScalarRK4, rk4_array, rk4_array_motor

__all__ = ["Actuators", "Disturbance", "Plant"]

Array = NDArray[np.float64]
Disturbance = Callable[[float, Array], tuple[ArrayLike, ArrayLike]]
"""``disturbance(t, x) -> (force (3,) [N] inertial NED, torque (3,) [N·m] body)``.

An object that also has a ``scalar(t, vx, vy, vz) -> (Fx, Fy, Fz, Tx, Ty, Tz)`` method (the
same numbers on floats, see :mod:`quadmpc.world`) is evaluated through it on the fast path."""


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
        # scalar path: the model's own equations, unless a subclass overrides f
        self._scalar_ok = not self.linear and type(quadrotor).f is Quadrotor.f
        self._fast: dict[float, ScalarRK4] = {}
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
            from quadmpc.vehicles.model import rotation_matrix

            Rm = rotation_matrix(x[0], x[1], x[2])
            dx[6:9] -= Rm @ (self.drag * (Rm.T @ x[6:9])) / self.params.m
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
        fast = self._scalar(h) if self._scalar_ok else None
        tau = self.actuators.motor_tau
        if tau is not None and self.rotor_speeds is not None:
            omega = self.rotor_speeds
            w_cmd = self.mixing_inverse @ u_cmd
            if self.actuators.saturation:
                w_cmd = np.clip(w_cmd, 0.0, self._w_max)
            om_cmd = np.sqrt(np.maximum(w_cmd, 0.0))
            ua: Array = self._m_act @ (omega**2)
            if fast is not None:
                x, omega = fast.advance_motor(t, x, omega, om_cmd, tau, self._m_act,
                                              disturbance)
            else:
                rhs = self._full_rhs(disturbance)
                for _ in range(self.substeps):
                    x, omega = rk4_array_motor(rhs, t, x, omega, om_cmd, h, tau, self._m_act)
                    t += h
            self.rotor_speeds = omega
            return x, ua
        ua = self.applied(u_cmd)
        if fast is not None:
            return fast.advance(t, x, ua, disturbance), ua
        rhs = self._full_rhs(disturbance)
        for _ in range(self.substeps):
            x = rk4_array(rhs, t, x, ua, h)
            t += h
        return x, ua

    def _scalar(self, h: float) -> ScalarRK4:
        fast = self._fast.get(h)
        if fast is None:
            fast = ScalarRK4(self.params, h, self.substeps,
                             tuple(self.drag.tolist()) if self._has_drag else None)
            self._fast[h] = fast
        return fast

    def _full_rhs(self, disturbance: Disturbance | None
                  ) -> Callable[[float, Array, Array], Array]:
        m, i_diag, f = self.params.m, self._i_diag, self.f

        def rhs(t: float, xs: Array, us: Array) -> Array:
            dx = f(xs, us)
            if disturbance is not None:
                F, T = disturbance(t, xs)
                dx[6:9] += np.asarray(F, float) / m
                dx[3:6] += np.asarray(T, float) / i_diag
            return dx

        return rhs

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly description (for run metadata)."""
        return {"linear": self.linear, "substeps": self.substeps,
                "rotor_saturation": self.actuators.saturation,
                "rotor_effectiveness": (None if self.actuators.effectiveness is None
                                        else list(self.actuators.effectiveness)),
                "motor_tau": self.actuators.motor_tau, "drag": self.drag.tolist()}


def check_state_shape(x: Array) -> None:
    """Raise ``ValueError`` unless ``x`` is a finite (12,) state."""
    if x.shape != (NX,):
        raise ValueError(f"x0 has shape {x.shape} but should be ({NX},)")
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 must be finite")
