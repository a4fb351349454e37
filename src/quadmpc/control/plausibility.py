"""The plausibility bounds and the one-sample model prediction used by
:class:`quadmpc.control.faults.MeasurementGuard` (the rule itself is documented there)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model import NU, NX, POS, VEL
from ..params import QuadrotorParams

__all__ = ["PlausibilityBounds", "predict_state"]

Array = NDArray[np.float64]

_ANGLES = slice(0, 3)
_RATES = slice(3, 6)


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
    ``u`` (4,): ``substeps`` classical RK4 steps of :meth:`quadmpc.model.Quadrotor.f`.

    The same equations as :meth:`~quadmpc.model.Quadrotor.f` on Python floats (about ten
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
    Ix, Iy, Iz, m, g = params.Ix, params.Iy, params.Iz, params.m, params.g
    cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    ft, tx, ty, tz = (float(v) for v in np.asarray(u, dtype=float).reshape(NU))
    a_p, a_q, a_r, a_t = tx / Ix, ty / Iy, tz / Iz, ft / m
    cos, sin, tan = math.cos, math.sin, math.tan

    def f(s: list[float]) -> list[float]:
        phi, th, psi, p, q, r, vx, vy, vz = s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], \
            s[8]
        cf, sf = cos(phi), sin(phi)
        ct, st, tt = cos(th), sin(th), tan(th)
        cp, sp = cos(psi), sin(psi)
        return [p + r * cf * tt + q * sf * tt, q * cf - r * sf, r * cf / ct + q * sf / ct,
                cx * r * q + a_p, cy * p * r + a_q, cz * p * q + a_r,
                -a_t * (sf * sp + cf * cp * st), -a_t * (cf * sp * st - cp * sf),
                g - a_t * (ct * cf), vx, vy, vz]

    h = dt / substeps
    xs: list[float] = np.asarray(x, dtype=float).reshape(NX).tolist()
    try:
        for _ in range(substeps):
            k1 = f(xs)
            k2 = f([a + h / 2 * b for a, b in zip(xs, k1, strict=True)])
            k3 = f([a + h / 2 * b for a, b in zip(xs, k2, strict=True)])
            k4 = f([a + h * b for a, b in zip(xs, k3, strict=True)])
            xs = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
                  for a, b1, b2, b3, b4 in zip(xs, k1, k2, k3, k4, strict=True)]
    except (ValueError, OverflowError, ZeroDivisionError):  # math.cos(inf) and the like
        return np.full(NX, np.nan)
    return np.array(xs)
