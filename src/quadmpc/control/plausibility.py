"""The pieces of :class:`quadmpc.control.faults.MeasurementGuard`'s plausibility rule (the
rule itself is documented there): its bounds, the one-sample model prediction (on Python
floats), a rigorous bound on how far that prediction can move each component (so a
measurement well inside the allowance is accepted without computing it), and the rule's full
diagnosis (which test failed first, on which component)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.vehicles.dynamics import RigidBody, vehicle_rhs
from quadmpc.vehicles.model import NU, NX, POS, PSI, THETA, VEL
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.rk4 import rk4

__all__ = ["PlausibilityBounds", "ReachTest", "diagnose", "predict_floats", "predict_state",
           "prediction_reach", "surely_within"]

Array = NDArray[np.float64]

_ANGLES = slice(0, 3)
_RATES = slice(3, 6)
_SINGULAR_PITCH = math.pi / 2 - 1e-3


@dataclass(frozen=True)
class PlausibilityBounds:
    """Bounds of the plausibility rule (see :mod:`quadmpc.control.faults`).

    Parameters
    ----------
    max_speed : float
        Largest speed per axis [m/s]; also the largest rate of change of a position.
    max_accel : float
        Largest rate of change of a velocity component [m/s²].
    max_rate : float
        Largest body rate per axis [rad/s] (35 rad/s ≈ 2000 °/s, a common gyro range).
    max_angular_accel : float
        Largest rate of change of a body rate [rad/s²].
    max_position : float
        Largest position magnitude per axis [m].
    position_noise, velocity_noise, angle_noise, rate_noise : float
        Allowance for sensor noise on top of the dynamic bound [m, m/s, rad, rad/s].
    """

    max_speed: float = 20.0
    max_accel: float = 60.0
    max_rate: float = 35.0
    max_angular_accel: float = 600.0
    max_position: float = 1e4
    position_noise: float = 0.3
    velocity_noise: float = 0.5
    angle_noise: float = 0.1
    rate_noise: float = 0.5

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ValueError(f"PlausibilityBounds.{f.name} must be a finite positive "
                                 f"number, got {v!r}")

    @classmethod
    def for_vehicle(cls, params: QuadrotorParams, margin: float = 2.0,
                    **overrides: float) -> PlausibilityBounds:
        """Bounds with the accelerations the rotors allow, times ``margin``.

        ``max_accel = margin (4 b ω_max² / m + g)``; ``max_angular_accel = margin ·
        max(b L ω_max² / Ix, b L ω_max² / Iy, 2 d ω_max² / Iz)``; other fields default
        unless given in ``overrides``.
        """
        if not isinstance(params, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
        w2 = params.omega_max**2
        acc = margin * (4 * params.b * w2 / params.m + params.g)
        ang = margin * max(params.b * params.L * w2 / params.Ix,
                           params.b * params.L * w2 / params.Iy, 2 * params.d * w2 / params.Iz)
        kw: dict[str, float] = {"max_accel": acc, "max_angular_accel": ang}
        kw.update(overrides)
        return cls(**kw)

    def allowance(self, elapsed: float, theta: float) -> Array:
        """Largest plausible deviation from the prediction (12,), ``elapsed`` seconds after the
        last accepted measurement, at pitch ``theta`` [rad]."""
        a = np.empty(NX)
        euler = self.max_rate * (1.0 + 2.0 / max(abs(math.cos(theta)), 1e-3))
        a[_ANGLES] = euler * elapsed + self.angle_noise
        a[_RATES] = self.max_angular_accel * elapsed + self.rate_noise
        a[VEL] = self.max_accel * elapsed + self.velocity_noise
        a[POS] = self.max_speed * elapsed + self.position_noise
        return a


def predict_state(params: QuadrotorParams, x: ArrayLike, u: ArrayLike, dt: float,
                  substeps: int = 2) -> Array:
    """State (12,) after ``dt`` seconds of the nonlinear model from ``x`` under the held input
    ``u`` (4,): ``substeps`` classical RK4 steps of the equations of
    :meth:`quadmpc.vehicles.model.Quadrotor.f`, evaluated on Python floats (about ten times
    faster than numpy on one 12-vector). A state that overflows gives NaN entries.

    Parameters
    ----------
    params : QuadrotorParams
    x : array_like, shape (12,)
        Initial state (NED, SI).
    u : array_like, shape (4,)
        Absolute input ``[ft, τx, τy, τz]`` [N, N·m] (not saturated here).
    dt : float
        Prediction time [s].
    substeps : int
        RK4 steps.
    """
    xs = np.asarray(x, dtype=float).reshape(NX).tolist()
    uf = np.asarray(u, dtype=float).reshape(NU).tolist()
    out = predict_floats(params, xs, uf, dt, substeps)
    return np.full(NX, np.nan) if out is None else np.array(out, dtype=float)


def predict_floats(params: QuadrotorParams | RigidBody, x: list[float], u: list[float],
                   dt: float, substeps: int = 2) -> list[float] | None:
    """:func:`predict_state` on Python floats: ``x`` 12 floats, ``u`` 4 floats in, the 12
    floats of the predicted state out, or ``None`` when the state overflowed. ``params`` may
    also be the vehicle's :class:`~quadmpc.vehicles.dynamics.RigidBody` (built once by a
    caller that predicts every step).

    ``substeps`` steps of the vehicle's integrator (:func:`quadmpc.vehicles.rk4.rk4`) on
    :func:`~quadmpc.vehicles.dynamics.vehicle_rhs` without external forces.
    """
    try:
        body = params if isinstance(params, RigidBody) else RigidBody.of(params)
        return rk4(vehicle_rhs(body, u), 0.0, x, dt / substeps, substeps)[0]
    except (ValueError, OverflowError, ZeroDivisionError):  # math.cos(inf) and the like
        return None


def prediction_reach(params: QuadrotorParams, x: list[float], u: list[float],
                     dt: float) -> list[float] | None:
    """Upper bounds (12 floats) on ``|predict_state(params, x, u, dt, n) − x|`` per
    component, for any number ``n`` of RK4 steps, or ``None`` where no bound is found.

    Every RK4 stage state lies within ``dt · K`` of ``x``, ``K`` a bound on the derivative
    over that box, and the step moves each component by at most ``dt · K``. The bounds hold
    for every state in the box: ``|v̇x|, |v̇y| ≤ 2 |ft|/m``, ``|v̇z| ≤ g + |ft|/m`` (products of
    sines and cosines); the body rates stay within ``ρ = 2 |ω|∞ + 2 dt τ`` when ``|ω|∞ + dt
    (c ρ² + τ) ≤ ρ`` (``c`` the largest gyroscopic coefficient, ``τ`` the largest torque
    acceleration) — else ``None``; the pitch stays within ``Θ = |θ| + 2 dt ρ``, which must be
    below 1.5 rad (else ``None``), so ``|tan θ| ≤ tan Θ`` and ``1/|cos θ| ≤ 1/cos Θ`` bound
    the Euler rates. A relative margin of 1e-6 (plus 1e-9 absolute per unit of magnitude)
    covers the rounding of the integration. This lets the measurement guard accept a
    measurement well inside its allowance without computing the prediction.

    Parameters
    ----------
    params : QuadrotorParams
    x : list of 12 floats
        Initial state (NED, SI).
    u : list of 4 floats
        Held input ``[ft, τx, τy, τz]`` [N, N·m].
    dt : float
        Prediction time [s].
    """
    rb = RigidBody.of(params)
    Ix, Iy, Iz, m, g, c = rb.Ix, rb.Iy, rb.Iz, rb.m, rb.g, rb.gyroscopic_bound
    ft, tx, ty, tz = u
    tau = max(abs(tx / Ix), abs(ty / Iy), abs(tz / Iz))
    at = abs(ft / m)
    _phi, th, _psi, p, q, r, vx, vy, vz = x[:9]
    w0 = max(abs(p), abs(q), abs(r))
    rho = 2 * w0 + 2 * dt * tau
    rate_step = dt * (c * rho * rho + tau)
    theta_max = abs(th) + 2 * dt * rho
    if not (w0 + rate_step <= rho and theta_max < 1.5):  # also False for NaN
        return None
    tan_max, sec_max = math.tan(theta_max), 1.0 / math.cos(theta_max)
    dv_xy, dv_z = dt * 2 * at, dt * (g + at)
    reach = [dt * (rho + 2 * rho * tan_max), dt * 2 * rho, dt * 2 * rho * sec_max,
             rate_step, rate_step, rate_step, dv_xy, dv_xy, dv_z,
             dt * (abs(vx) + dv_xy), dt * (abs(vy) + dv_xy), dt * (abs(vz) + dv_z)]
    return [b * (1 + 1e-6) + 1e-9 * (1.0 + abs(v) + b) for b, v in zip(reach, x, strict=True)]


def surely_within(bounds: PlausibilityBounds, params: QuadrotorParams, x_meas: list[float],
                  x: list[float], u: list[float], dt: float, elapsed: float) -> bool:
    """True when the measurement ``x_meas`` (12 floats) passes the jump test against the
    prediction from ``x`` under ``u`` over ``dt`` wherever that prediction lands:
    ``|x_meas − x| + reach ≤ allowance`` per component, with ``reach`` from
    :func:`prediction_reach` and the smallest angle allowance (the one at θ = 0) shrunk by a
    relative 1e-9, ``elapsed`` seconds after the last accepted measurement. False means:
    compute the prediction and test it. (:class:`ReachTest` with the constants of
    ``bounds``, ``params`` and ``dt`` computed once, as a measurement guard calls it.)"""
    return ReachTest(bounds, params, dt).surely_within(x_meas, x, u, elapsed)


class ReachTest:
    """:func:`surely_within` for fixed ``bounds``, ``params`` and ``dt`` [s]: what depends
    only on those computed once, and the reach of :func:`prediction_reach` (the same float
    operations in the same order) compared component by component as it is formed (no
    lists). A measurement guard calls it every step.

    Parameters
    ----------
    bounds : PlausibilityBounds
    params : QuadrotorParams
        The prediction's model.
    dt : float
        Prediction time [s].
    """

    def __init__(self, bounds: PlausibilityBounds, params: QuadrotorParams, dt: float) -> None:
        self.bounds, self.params, self.dt = bounds, params, float(dt)
        rb = RigidBody.of(params)
        self._consts = (rb.Ix, rb.Iy, rb.Iz, rb.m, rb.g, rb.gyroscopic_bound)
        self._elapsed = math.nan
        self._allow = (0.0, 0.0, 0.0, 0.0)

    def allowances(self, elapsed: float) -> tuple[float, float, float, float]:
        """The angle, rate, velocity and position allowances of :func:`surely_within`
        ``elapsed`` seconds after the last accepted measurement (the last one is kept)."""
        if elapsed != self._elapsed:
            b, lim = self.bounds, 1 - 1e-9
            self._allow = ((b.max_rate * 3.0 * elapsed + b.angle_noise) * lim,
                           (b.max_angular_accel * elapsed + b.rate_noise) * lim,
                           (b.max_accel * elapsed + b.velocity_noise) * lim,
                           (b.max_speed * elapsed + b.position_noise) * lim)
            self._elapsed = elapsed
        return self._allow

    def surely_within(self, x_meas: list[float], x: list[float], u: list[float],
                      elapsed: float) -> bool:
        """:func:`surely_within` for ``x_meas``, ``x``, ``u`` (12, 12 and 4 floats) and
        ``elapsed`` [s]."""
        Ix, Iy, Iz, m, g, c = self._consts
        dt = self.dt
        ft, tx, ty, tz = u
        tau = max(abs(tx / Ix), abs(ty / Iy), abs(tz / Iz))
        at = abs(ft / m)
        x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = x
        w0 = max(abs(x3), abs(x4), abs(x5))
        rho = 2 * w0 + 2 * dt * tau
        rate_step = dt * (c * rho * rho + tau)
        theta_max = abs(x1) + 2 * dt * rho
        if not (w0 + rate_step <= rho and theta_max < 1.5):  # also False for NaN
            return False
        aa, ar, av, ap = self.allowances(elapsed)
        m0, m1, m2, m3, m4, m5, m6, m7, m8, m9, m10, m11 = x_meas
        # prediction_reach's margin b (1 + 1e-6) + 1e-9 (1 + |x| + b), component by component
        b = dt * (rho + 2 * rho * math.tan(theta_max))
        if not abs(m0 - x0) + (b * (1 + 1e-6) + 1e-9 * (1.0 + abs(x0) + b)) <= aa:
            return False
        b = dt * 2 * rho
        if not abs(m1 - x1) + (b * (1 + 1e-6) + 1e-9 * (1.0 + abs(x1) + b)) <= aa:
            return False
        b = dt * 2 * rho * (1.0 / math.cos(theta_max))
        if not abs(m2 - x2) + (b * (1 + 1e-6) + 1e-9 * (1.0 + abs(x2) + b)) <= aa:
            return False
        b, k = rate_step, rate_step * (1 + 1e-6)
        if not (abs(m3 - x3) + (k + 1e-9 * (1.0 + abs(x3) + b)) <= ar
                and abs(m4 - x4) + (k + 1e-9 * (1.0 + abs(x4) + b)) <= ar
                and abs(m5 - x5) + (k + 1e-9 * (1.0 + abs(x5) + b)) <= ar):
            return False
        dv_xy, dv_z = dt * 2 * at, dt * (g + at)
        b, k = dv_xy, dv_xy * (1 + 1e-6)
        if not (abs(m6 - x6) + (k + 1e-9 * (1.0 + abs(x6) + b)) <= av
                and abs(m7 - x7) + (k + 1e-9 * (1.0 + abs(x7) + b)) <= av):
            return False
        b = dv_z
        if not abs(m8 - x8) + (b * (1 + 1e-6) + 1e-9 * (1.0 + abs(x8) + b)) <= av:
            return False
        b = dt * (abs(x6) + dv_xy)
        if not abs(m9 - x9) + (b * (1 + 1e-6) + 1e-9 * (1.0 + abs(x9) + b)) <= ap:
            return False
        b = dt * (abs(x7) + dv_xy)
        if not abs(m10 - x10) + (b * (1 + 1e-6) + 1e-9 * (1.0 + abs(x10) + b)) <= ap:
            return False
        b = dt * (abs(x8) + dv_z)
        return abs(m11 - x11) + (b * (1 + 1e-6) + 1e-9 * (1.0 + abs(x11) + b)) <= ap


def diagnose(bounds: PlausibilityBounds, raw: NDArray[Any],
             prediction: Callable[[], Array | None], elapsed: float,
             ) -> tuple[str | None, int | None, Array]:
    """The plausibility rule of :mod:`quadmpc.control.faults` on the measurement ``raw``
    (12,): ``(reason, component, x)`` with the first failing test's reason and component,
    or ``(None, None, x)`` for a plausible one (``x`` as floats).

    ``prediction()`` gives the predicted state (12,) for the jump test, or ``None`` when
    there is none (it is called only when the range tests pass); ``elapsed`` [s] is the time
    since the last accepted measurement.
    """
    if np.iscomplexobj(raw):
        if np.any(np.imag(raw) != 0):
            return "complex", None, np.zeros(NX)
        raw = np.real(raw)
    try:
        xm = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError):
        return "non_finite", None, np.zeros(NX)
    if not np.all(np.isfinite(xm)):
        return "non_finite", int(np.flatnonzero(~np.isfinite(xm))[0]), xm
    b = bounds
    limit = np.empty(NX)
    limit[_ANGLES] = np.inf
    limit[THETA] = _SINGULAR_PITCH
    limit[_RATES] = b.max_rate
    limit[VEL] = b.max_speed
    limit[POS] = b.max_position
    over = np.abs(xm) > limit
    over[THETA] = abs(xm[THETA]) >= _SINGULAR_PITCH
    if np.any(over):
        return "out_of_range", int(np.flatnonzero(over)[0]), xm
    pred = prediction()
    if pred is None:
        return None, None, xm
    dev = np.abs(xm - pred)
    dev[PSI] = abs(math.remainder(float(xm[PSI] - pred[PSI]), 2 * math.pi))
    allow = b.allowance(elapsed, float(pred[THETA]))
    bad = dev > allow
    if np.any(bad):
        return "jump", int(np.flatnonzero(bad)[0]), xm
    return None, None, xm
