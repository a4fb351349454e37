"""The cascaded PID's maps from loop outputs to vehicle commands (one object per map).

:class:`ThrustMap` turns the position loop's desired acceleration into the collective thrust
and roll/pitch set points (exact thrust-vector inversion or the hover linearization, see
:mod:`quadmpc.control.pid`); :class:`YawPriority` clips the yaw torque to what the rotors
can give on top of thrust and roll/pitch. Both run on Python floats; their dot and
matrix–vector products stay numpy's (BLAS, with its own summation order and fused
multiply-adds) on preallocated work vectors, so the numbers are those of the array
formulation exactly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.pid_gains import PIDSettings
from quadmpc.vehicles.model import Quadrotor
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["CLEAR_MARGIN", "ThrustMap", "YawPriority", "clip", "items"]

Array = NDArray[np.float64]


CLEAR_MARGIN = 1e-6
"""Relative margin inside ``[0, ω_max²]`` within which :class:`YawPriority` is skipped."""


def items(a: Array) -> Any:
    """A flat float memoryview of the contiguous array ``a``: item writes at a third of
    numpy's per-item cost."""
    return memoryview(a).cast("B").cast("d")  # type: ignore[arg-type]


def clip(v: float, lo: float, hi: float) -> float:
    """``min(max(v, lo), hi)`` (the same float, NaN included)."""
    v = lo if lo > v else v
    return hi if hi < v else v


class ThrustMap:
    """Desired acceleration (3,) [m/s², NED] → thrust [N] and roll/pitch set points [rad].

    Parameters
    ----------
    params : QuadrotorParams
        Mass and gravity.
    settings : PIDSettings
        ``thrust_mapping``, ``tilt_max`` and the thrust bounds.
    ft_min, ft_max : float
        Collective thrust bounds [N].
    """

    def __init__(self, params: QuadrotorParams, settings: PIDSettings, ft_min: float,
                 ft_max: float) -> None:
        self._m, self._g, self._tilt_max = params.m, params.g, settings.tilt_max
        self._exact = settings.thrust_mapping == "exact"
        self._ft_min, self._ft_max = ft_min, ft_max
        self._fz_min = max(0.1 * params.m * params.g, ft_min)
        self._tan_tilt = math.tan(settings.tilt_max)
        self._f, self._b3 = np.zeros(3), np.zeros(3)  # force and body axis, for numpy's dots
        self._fv, self._b3v = items(self._f), items(self._b3)

    def __call__(self, x: list[float], trig: tuple[float, float, float, float],
                 a: list[float], yaw: float, sat: set[str],
                 ) -> tuple[float, float, float, list[float]]:
        """(ft, φ_d, θ_d) and the acceleration actually demanded (3,) for the desired ``a`` (3,);
        ``trig`` = (cos φ, sin φ, cos θ, sin θ) of the state; saturation events are added
        to ``sat``."""
        m, g, tilt_max = self._m, self._g, self._tilt_max
        cpsi, spsi = math.cos(yaw), math.sin(yaw)
        if not self._exact:
            ft = m * (g - a[2])
            a_fwd = cpsi * a[0] + spsi * a[1]
            a_right = -spsi * a[0] + cpsi * a[1]
            theta_d, phi_d = -a_fwd / g, a_right / g
            tilt = math.hypot(theta_d, phi_d)
            if tilt > tilt_max:
                theta_d, phi_d = theta_d * tilt_max / tilt, phi_d * tilt_max / tilt
                sat.add("tilt")
            if not self._ft_min <= ft <= self._ft_max:
                sat.add("thrust")
                ft = min(max(ft, self._ft_min), self._ft_max)
            a_fwd, a_right = -g * theta_d, g * phi_d
            return ft, phi_d, theta_d, [cpsi * a_fwd - spsi * a_right,
                                        spsi * a_fwd + cpsi * a_right, g - ft / m]
        # exact thrust-vector inversion: the force the rotors must give (NED)
        f0, f1, f2 = m * (0.0 - a[0]), m * (0.0 - a[1]), m * (g - a[2])
        if f2 < self._fz_min:
            f2 = self._fz_min
            sat.add("thrust")
        fh = math.hypot(f0, f1)
        fh_max = f2 * self._tan_tilt
        if fh > fh_max:
            c = fh_max / fh
            f0, f1 = f0 * c, f1 * c
            sat.add("tilt")
        f, fv = self._f, self._fv
        fv[0], fv[1], fv[2] = f0, f1, f2
        norm = math.sqrt(f.dot(f))  # numpy's vector norm, as its own reduction
        if norm > self._ft_max:
            c = self._ft_max / norm
            f0, f1, f2 = f0 * c, f1 * c, f2 * c
            fv[0], fv[1], fv[2] = f0, f1, f2
            norm = self._ft_max
            sat.add("thrust")
        # desired body z axis (thrust direction) in the yaw frame: [cφ sθ, −sφ, cφ cθ]
        bx = (cpsi * f0 + spsi * f1) / norm
        by = (-spsi * f0 + cpsi * f1) / norm
        bz = f2 / norm
        phi_d = math.asin(max(-1.0, min(1.0, -by)))
        theta_d = math.atan2(bx, bz)
        # thrust: projection of f on the current body thrust axis R e3
        cf, sf, ct, st = trig
        cp, sp = math.cos(x[2]), math.sin(x[2])
        b3 = self._b3v
        b3[0] = cf * st * cp + sf * sp
        b3[1] = cf * st * sp - sf * cp
        b3[2] = cf * ct
        ft = float(f.dot(self._b3))
        if ft < self._ft_min:
            ft = self._ft_min
        return ft, phi_d, theta_d, [0.0 - f0 / m, 0.0 - f1 / m, g - f2 / m]


class YawPriority:
    """The yaw torque clip of the rotor allocation (see :meth:`__call__`).

    Parameters
    ----------
    params : QuadrotorParams
        Mixing matrix and ω_max.
    """

    def __init__(self, params: QuadrotorParams) -> None:
        Minv = Quadrotor(params).mixing_inverse
        self._Minv3 = Minv[:, :3]   # the (4, 3) view of M⁻¹ multiplied with (ft, τx, τy)
        self._yaw_col = Minv[:, 3].tolist()
        self._w_max2 = params.omega_max**2
        self._inner = (CLEAR_MARGIN * self._w_max2, (1.0 - CLEAR_MARGIN) * self._w_max2)
        self._u3 = np.zeros(3)
        self._u3v = items(self._u3)

    def clear(self, w2: list[float]) -> bool:
        """True when the rotors' squared speeds ``w2 = M⁻¹ u`` (4,) [rad²/s²] all lie inside
        ``[0, ω_max²]`` by :data:`CLEAR_MARGIN` of ``ω_max²``: :meth:`__call__` would then
        leave ``u`` as it is (the interval it clips ``τz`` to contains ``τz`` with that
        margin, far beyond rounding), so it need not run."""
        lo, hi = self._inner
        return (lo <= w2[0] <= hi and lo <= w2[1] <= hi and lo <= w2[2] <= hi
                and lo <= w2[3] <= hi)

    def __call__(self, u: list[float]) -> bool:
        """Give the yaw torque the lowest priority in the rotor allocation (in place).

        The yaw torque comes from small drag differences (at most ``2 d ω_max²``), so a large
        yaw error would otherwise push rotors into their limits and the rotor saturation
        would take roll/pitch authority away. Here ``τz`` is clipped to the interval that
        keeps every rotor in ``[0, ω_max²]`` given the thrust and roll/pitch torques (when
        those alone are feasible), as flight stacks do. Returns True if ``τz`` was reduced.
        """
        u3 = self._u3v
        u3[0], u3[1], u3[2] = u[0], u[1], u[2]
        w0 = self._Minv3.dot(self._u3).tolist()
        c = self._yaw_col
        w_max2 = self._w_max2
        if not (0.0 <= w0[0] <= w_max2 and 0.0 <= w0[1] <= w_max2 and 0.0 <= w0[2] <= w_max2
                and 0.0 <= w0[3] <= w_max2):
            return False  # thrust/roll/pitch already saturate: leave it to the rotor limits
        lo = hi = math.nan   # max and min over the rotors of the bounds on τz
        for k, (w, ci) in enumerate(zip(w0, c, strict=True)):
            a, b = (-w / ci, (w_max2 - w) / ci) if ci > 0 else ((w_max2 - w) / ci, -w / ci)
            if k == 0 or a > lo:
                lo = a
            if k == 0 or b < hi:
                hi = b
        tz = u[3]
        tz = lo if lo > tz else tz
        tz = hi if hi < tz else tz  # min(max(τz, lo), hi)
        if tz != u[3]:
            u[3] = tz
            return True
        return False
