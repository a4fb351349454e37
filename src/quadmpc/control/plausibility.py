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

from quadmpc.vehicles.model import NU, NX, POS, PSI, THETA, VEL
from quadmpc.vehicles.params import QuadrotorParams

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
    ``u`` (4,): ``substeps`` classical RK4 steps of :meth:`quadmpc.vehicles.model.Quadrotor.f`.

    The same equations as :meth:`~quadmpc.vehicles.model.Quadrotor.f` on Python floats (about ten
    times faster than numpy on one 12-vector). A state that overflows gives NaN entries.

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


def predict_floats(params: QuadrotorParams, x: list[float], u: list[float], dt: float,
                   substeps: int = 2) -> list[float] | None:
    """:func:`predict_state` on Python floats: ``x`` 12 floats, ``u`` 4 floats in, the 12
    floats of the predicted state out, or ``None`` when the state overflowed.

    The RK4 stages are written out on scalars in exactly the order of a list-based RK4 of
    :meth:`~quadmpc.vehicles.model.Quadrotor.f` (so the result is bit for bit that of the classical
    scheme on these equations); a position's stage derivative is the stage velocity.
    """
    Ix, Iy, Iz, m, g = params.Ix, params.Iy, params.Iz, params.m, params.g
    cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    ft, tx, ty, tz = u
    ap, aq, ar, a = tx / Ix, ty / Iy, tz / Iz, ft / m
    na = -a
    cos, sin, tan = math.cos, math.sin, math.tan
    h = dt / substeps
    h2, h6 = h / 2, h / 6
    phi, th, psi, p, q, r, vx, vy, vz, px, py, pz = x
    # each stage: eqs 4-6 at the stage state (s0..s5 angles and rates, its velocity)
    try:
        for _ in range(substeps):
            cf, sf, ct, st, tt, cp, sp = (cos(phi), sin(phi), cos(th), sin(th), tan(th),
                                          cos(psi), sin(psi))
            a0 = p + r * cf * tt + q * sf * tt
            a1 = q * cf - r * sf
            a2 = r * cf / ct + q * sf / ct
            a3, a4, a5 = cx * r * q + ap, cy * p * r + aq, cz * p * q + ar
            a6 = na * (sf * sp + cf * cp * st)
            a7 = na * (cf * sp * st - cp * sf)
            a8 = g - a * (ct * cf)
            bvx, bvy, bvz = vx + h2 * a6, vy + h2 * a7, vz + h2 * a8
            s0, s1, s2 = phi + h2 * a0, th + h2 * a1, psi + h2 * a2
            s3, s4, s5 = p + h2 * a3, q + h2 * a4, r + h2 * a5
            cf, sf, ct, st, tt, cp, sp = (cos(s0), sin(s0), cos(s1), sin(s1), tan(s1),
                                          cos(s2), sin(s2))
            b0 = s3 + s5 * cf * tt + s4 * sf * tt
            b1 = s4 * cf - s5 * sf
            b2 = s5 * cf / ct + s4 * sf / ct
            b3, b4, b5 = cx * s5 * s4 + ap, cy * s3 * s5 + aq, cz * s3 * s4 + ar
            b6 = na * (sf * sp + cf * cp * st)
            b7 = na * (cf * sp * st - cp * sf)
            b8 = g - a * (ct * cf)
            cvx, cvy, cvz = vx + h2 * b6, vy + h2 * b7, vz + h2 * b8
            s0, s1, s2 = phi + h2 * b0, th + h2 * b1, psi + h2 * b2
            s3, s4, s5 = p + h2 * b3, q + h2 * b4, r + h2 * b5
            cf, sf, ct, st, tt, cp, sp = (cos(s0), sin(s0), cos(s1), sin(s1), tan(s1),
                                          cos(s2), sin(s2))
            c0 = s3 + s5 * cf * tt + s4 * sf * tt
            c1 = s4 * cf - s5 * sf
            c2 = s5 * cf / ct + s4 * sf / ct
            c3, c4, c5 = cx * s5 * s4 + ap, cy * s3 * s5 + aq, cz * s3 * s4 + ar
            c6 = na * (sf * sp + cf * cp * st)
            c7 = na * (cf * sp * st - cp * sf)
            c8 = g - a * (ct * cf)
            evx, evy, evz = vx + h * c6, vy + h * c7, vz + h * c8
            s0, s1, s2 = phi + h * c0, th + h * c1, psi + h * c2
            s3, s4, s5 = p + h * c3, q + h * c4, r + h * c5
            cf, sf, ct, st, tt, cp, sp = (cos(s0), sin(s0), cos(s1), sin(s1), tan(s1),
                                          cos(s2), sin(s2))
            e0 = s3 + s5 * cf * tt + s4 * sf * tt
            e1 = s4 * cf - s5 * sf
            e2 = s5 * cf / ct + s4 * sf / ct
            e3, e4, e5 = cx * s5 * s4 + ap, cy * s3 * s5 + aq, cz * s3 * s4 + ar
            e6 = na * (sf * sp + cf * cp * st)
            e7 = na * (cf * sp * st - cp * sf)
            e8 = g - a * (ct * cf)
            px = px + h6 * (vx + 2 * bvx + 2 * cvx + evx)
            py = py + h6 * (vy + 2 * bvy + 2 * cvy + evy)
            pz = pz + h6 * (vz + 2 * bvz + 2 * cvz + evz)
            phi = phi + h6 * (a0 + 2 * b0 + 2 * c0 + e0)
            th = th + h6 * (a1 + 2 * b1 + 2 * c1 + e1)
            psi = psi + h6 * (a2 + 2 * b2 + 2 * c2 + e2)
            p = p + h6 * (a3 + 2 * b3 + 2 * c3 + e3)
            q = q + h6 * (a4 + 2 * b4 + 2 * c4 + e4)
            r = r + h6 * (a5 + 2 * b5 + 2 * c5 + e5)
            vx = vx + h6 * (a6 + 2 * b6 + 2 * c6 + e6)
            vy = vy + h6 * (a7 + 2 * b7 + 2 * c7 + e7)
            vz = vz + h6 * (a8 + 2 * b8 + 2 * c8 + e8)
    except (ValueError, OverflowError, ZeroDivisionError):  # math.cos(inf) and the like
        return None
    return [phi, th, psi, p, q, r, vx, vy, vz, px, py, pz]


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
    Ix, Iy, Iz, m, g = params.Ix, params.Iy, params.Iz, params.m, params.g
    c = max(abs((Iy - Iz) / Ix), abs((Iz - Ix) / Iy), abs((Ix - Iy) / Iz))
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
        Ix, Iy, Iz = params.Ix, params.Iy, params.Iz
        self._consts = (Ix, Iy, Iz, params.m, params.g,
                        max(abs((Iy - Iz) / Ix), abs((Iz - Ix) / Iy), abs((Ix - Iy) / Iz)))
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
