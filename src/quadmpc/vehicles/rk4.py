"""Classical fixed-step RK4 for the plant: an array form and a scalar (Python-float) form.

:class:`ScalarRK4` evaluates eqs 3–6 through one scalar function (:func:`rigid_body_rates`)
with ``math`` instead of numpy and runs the RK4 stages in exactly the order of
:func:`rk4_array` / :func:`rk4_array_motor`, so the two agree to rounding (bit for bit where
``math`` and numpy round their sines alike). Frame and units: NED, SI.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.vehicles.model import NX
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.rk4_wind import advance_in_wind

__all__ = ["ScalarRK4", "rigid_body_rates", "rk4_array", "rk4_array_motor"]

Array = NDArray[np.float64]
Rhs = Callable[[float, Array, Array], Array]


def rk4_array(fn: Rhs, t: float, x: Array, u: Array, h: float) -> Array:
    """One RK4 step of ``ẋ = fn(t, x, u)`` with ``u`` held; ``x`` (12,), step ``h`` [s]."""
    k1 = fn(t, x, u)
    k2 = fn(t + h / 2, x + h / 2 * k1, u)
    k3 = fn(t + h / 2, x + h / 2 * k2, u)
    k4 = fn(t + h, x + h * k3, u)
    out: Array = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return out


def rk4_array_motor(fn: Rhs, t: float, x: Array, om: Array, om_cmd: Array, h: float,
                    tau: float, M: Array) -> tuple[Array, Array]:
    """One RK4 step on the joint state ``(x, ω)``: ``ω̇ = (ω_cmd − ω)/τ``, ``u = M ω²``."""

    def g(tt: float, xs: Array, o: Array) -> tuple[Array, Array]:
        return fn(tt, xs, M @ (o * o)), (om_cmd - o) / tau

    k1x, k1o = g(t, x, om)
    k2x, k2o = g(t + h / 2, x + h / 2 * k1x, om + h / 2 * k1o)
    k3x, k3o = g(t + h / 2, x + h / 2 * k2x, om + h / 2 * k2o)
    k4x, k4o = g(t + h, x + h * k3x, om + h * k3o)
    return (x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x),
            om + h / 6 * (k1o + 2 * k2o + 2 * k3o + k4o))


def rigid_body_rates(prm: QuadrotorParams) -> Callable[..., tuple[float, ...]]:
    """The scalar form of eqs 4–6 for parameters ``prm``.

    Returns
    -------
    callable
        ``d9(phi, theta, psi, p, q, r, ft, tx, ty, tz) -> 9 floats``: the derivatives of
        ``[φ, θ, ψ, p, q, r, vx, vy, vz]`` (the positions' derivatives are the velocities),
        term for term the expressions of :meth:`quadmpc.vehicles.model.Quadrotor.f`.
    """
    Ix, Iy, Iz, m, g = prm.Ix, prm.Iy, prm.Iz, prm.m, prm.g
    cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    cos, sin, tan = math.cos, math.sin, math.tan

    def d9(phi: float, theta: float, psi: float, p: float, q: float, r: float, ft: float,
           tx: float, ty: float, tz: float) -> tuple[float, ...]:
        cf, sf = cos(phi), sin(phi)
        ct, st, tt = cos(theta), sin(theta), tan(theta)
        cp, sp = cos(psi), sin(psi)
        a = ft / m
        return (p + r * cf * tt + q * sf * tt, q * cf - r * sf, r * cf / ct + q * sf / ct,
                cx * r * q + tx / Ix, cy * p * r + ty / Iy, cz * p * q + tz / Iz,
                -a * (sf * sp + cf * cp * st), -a * (cf * sp * st - cp * sf),
                g - a * (ct * cf))

    return d9


def drag_acceleration(phi: float, theta: float, psi: float, vx: float, vy: float, vz: float,
                      k: tuple[float, ...], m: float) -> tuple[float, float, float]:
    """Inertial acceleration [m/s²] of the body-frame linear drag ``−R diag(k) Rᵀ v / m``."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    r00, r01, r02 = ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp
    r10, r11, r12 = ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp
    r20, r21, r22 = -st, sf * ct, cf * ct
    b0 = k[0] * (r00 * vx + r10 * vy + r20 * vz)
    b1 = k[1] * (r01 * vx + r11 * vy + r21 * vz)
    b2 = k[2] * (r02 * vx + r12 * vy + r22 * vz)
    return (-(r00 * b0 + r01 * b1 + r02 * b2) / m, -(r10 * b0 + r11 * b1 + r12 * b2) / m,
            -(r20 * b0 + r21 * b1 + r22 * b2) / m)


class ScalarRK4:
    """RK4 over one controller interval on Python floats.

    Parameters
    ----------
    prm : QuadrotorParams
    h : float
        Integration step [s].
    substeps : int
        RK4 steps per :meth:`advance`.
    drag : 3 floats or None
        Body-frame linear drag coefficients [N per m/s] (``None``: no drag).
    """

    def __init__(self, prm: QuadrotorParams, h: float, substeps: int,
                 drag: tuple[float, ...] | None = None) -> None:
        self.prm = prm
        self.h = h
        self.substeps = substeps
        self.d9 = rigid_body_rates(prm)
        self.drag = drag
        self._m, self._i = prm.m, (prm.Ix, prm.Iy, prm.Iz)

    def _rhs(self, disturbance: Any) -> Callable[..., list[float]]:
        """The full 12-state scalar right-hand side ``f(t, x, ft, τx, τy, τz)``."""
        d9, drag, m = self.d9, self.drag, self._m
        Ix, Iy, Iz = self._i
        scalar = getattr(disturbance, "scalar", None)

        def f(t: float, x: list[float], ft: float, tx: float, ty: float,
              tz: float) -> list[float]:
            dx = [*d9(x[0], x[1], x[2], x[3], x[4], x[5], ft, tx, ty, tz), x[6], x[7], x[8]]
            if drag is not None:
                ax, ay, az = drag_acceleration(x[0], x[1], x[2], x[6], x[7], x[8], drag, m)
                dx[6] += ax
                dx[7] += ay
                dx[8] += az
            if disturbance is not None:
                if scalar is not None:
                    F0, F1, F2, T0, T1, T2 = scalar(t, x[6], x[7], x[8])
                else:
                    F, T = disturbance(t, np.array(x))
                    F0, F1, F2 = np.asarray(F, float).reshape(-1).tolist()
                    T0, T1, T2 = np.asarray(T, float).reshape(-1).tolist()
                dx[6] += F0 / m
                dx[7] += F1 / m
                dx[8] += F2 / m
                dx[3] += T0 / Ix
                dx[4] += T1 / Iy
                dx[5] += T2 / Iz
            return dx

        return f

    def _stage(self, disturbance: Any) -> Callable[..., tuple[float, ...]]:
        """``g(t, φ, θ, ψ, p, q, r, vx, vy, vz)``: :meth:`_rhs`'s first nine components
        with the forces evaluated through the disturbance's ``scalar`` method."""
        d9, drag, m = self.d9, self.drag, self._m
        Ix, Iy, Iz = self._i
        scalar = None if disturbance is None else disturbance.scalar

        def g(t: float, phi: float, th: float, psi: float, p: float, q: float, r: float,
              vx: float, vy: float, vz: float, ft: float, tx: float, ty: float,
              tz: float) -> tuple[float, ...]:
            a0, a1, a2, a3, a4, a5, a6, a7, a8 = d9(phi, th, psi, p, q, r, ft, tx, ty, tz)
            if drag is not None:
                ax, ay, az = drag_acceleration(phi, th, psi, vx, vy, vz, drag, m)
                a6 += ax
                a7 += ay
                a8 += az
            if scalar is not None:
                F0, F1, F2, T0, T1, T2 = scalar(t, vx, vy, vz)
                a6 += F0 / m
                a7 += F1 / m
                a8 += F2 / m
                a3 += T0 / Ix
                a4 += T1 / Iy
                a5 += T2 / Iz
            return a0, a1, a2, a3, a4, a5, a6, a7, a8

        return g

    def advance(self, t: float, x: Array, u: Array, disturbance: Any = None) -> Array:
        """State (12,) after ``substeps`` RK4 steps from ``x`` at ``t`` under held ``u``."""
        if disturbance is not None or self.drag is not None:
            wind = getattr(disturbance, "relative_wind", None)
            if wind is not None and self.drag is None:
                out = advance_in_wind(self.prm, self.h, self.substeps, t, x.tolist(),
                                      u.tolist(), wind)
                return np.full(NX, np.nan) if out is None else np.array(out, dtype=float)
            if disturbance is None or hasattr(disturbance, "scalar"):
                return self._advance_forced(t, x, u, disturbance)
            return self._advance_lists(t, x, u, disturbance)
        d, h = self.d9, self.h
        h2, h6 = h / 2, h / 6
        phi, th, psi, p, q, r, vx, vy, vz, px, py, pz = x.tolist()
        ft, tx, ty, tz = u.tolist()
        try:
            for _ in range(self.substeps):
                a0, a1, a2, a3, a4, a5, a6, a7, a8 = d(phi, th, psi, p, q, r, ft, tx, ty, tz)
                b0, b1, b2, b3, b4, b5, b6, b7, b8 = d(
                    phi + h2 * a0, th + h2 * a1, psi + h2 * a2, p + h2 * a3, q + h2 * a4,
                    r + h2 * a5, ft, tx, ty, tz)
                c0, c1, c2, c3, c4, c5, c6, c7, c8 = d(
                    phi + h2 * b0, th + h2 * b1, psi + h2 * b2, p + h2 * b3, q + h2 * b4,
                    r + h2 * b5, ft, tx, ty, tz)
                e0, e1, e2, e3, e4, e5, e6, e7, e8 = d(
                    phi + h * c0, th + h * c1, psi + h * c2, p + h * c3, q + h * c4,
                    r + h * c5, ft, tx, ty, tz)
                # positions: their stage derivatives are the stage velocities
                px = px + h6 * (vx + 2 * (vx + h2 * a6) + 2 * (vx + h2 * b6) + (vx + h * c6))
                py = py + h6 * (vy + 2 * (vy + h2 * a7) + 2 * (vy + h2 * b7) + (vy + h * c7))
                pz = pz + h6 * (vz + 2 * (vz + h2 * a8) + 2 * (vz + h2 * b8) + (vz + h * c8))
                phi = phi + h6 * (a0 + 2 * b0 + 2 * c0 + e0)
                th = th + h6 * (a1 + 2 * b1 + 2 * c1 + e1)
                psi = psi + h6 * (a2 + 2 * b2 + 2 * c2 + e2)
                p = p + h6 * (a3 + 2 * b3 + 2 * c3 + e3)
                q = q + h6 * (a4 + 2 * b4 + 2 * c4 + e4)
                r = r + h6 * (a5 + 2 * b5 + 2 * c5 + e5)
                vx = vx + h6 * (a6 + 2 * b6 + 2 * c6 + e6)
                vy = vy + h6 * (a7 + 2 * b7 + 2 * c7 + e7)
                vz = vz + h6 * (a8 + 2 * b8 + 2 * c8 + e8)
        except (ValueError, OverflowError):  # math.cos(inf) and the like: the state blew up
            return np.full(NX, np.nan)
        return np.array([phi, th, psi, p, q, r, vx, vy, vz, px, py, pz], dtype=float)

    def _advance_forced(self, t: float, x: Array, u: Array, disturbance: Any) -> Array:
        """:meth:`advance` with drag and/or a disturbance that has a ``scalar`` method: the
        stages of :meth:`_advance_lists`, written out on floats."""
        g, h = self._stage(disturbance), self.h
        h2, h6 = h / 2, h / 6
        phi, th, psi, p, q, r, vx, vy, vz, px, py, pz = x.tolist()
        ft, tx, ty, tz = u.tolist()
        try:
            for _ in range(self.substeps):
                a0, a1, a2, a3, a4, a5, a6, a7, a8 = g(t, phi, th, psi, p, q, r, vx, vy, vz,
                                                       ft, tx, ty, tz)
                bvx, bvy, bvz = vx + h2 * a6, vy + h2 * a7, vz + h2 * a8
                b0, b1, b2, b3, b4, b5, b6, b7, b8 = g(
                    t + h2, phi + h2 * a0, th + h2 * a1, psi + h2 * a2, p + h2 * a3,
                    q + h2 * a4, r + h2 * a5, bvx, bvy, bvz, ft, tx, ty, tz)
                cvx, cvy, cvz = vx + h2 * b6, vy + h2 * b7, vz + h2 * b8
                c0, c1, c2, c3, c4, c5, c6, c7, c8 = g(
                    t + h2, phi + h2 * b0, th + h2 * b1, psi + h2 * b2, p + h2 * b3,
                    q + h2 * b4, r + h2 * b5, cvx, cvy, cvz, ft, tx, ty, tz)
                evx, evy, evz = vx + h * c6, vy + h * c7, vz + h * c8
                e0, e1, e2, e3, e4, e5, e6, e7, e8 = g(
                    t + h, phi + h * c0, th + h * c1, psi + h * c2, p + h * c3, q + h * c4,
                    r + h * c5, evx, evy, evz, ft, tx, ty, tz)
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
                t += h
        except (ValueError, OverflowError):
            return np.full(NX, np.nan)
        return np.array([phi, th, psi, p, q, r, vx, vy, vz, px, py, pz], dtype=float)

    def _advance_lists(self, t: float, x: Array, u: Array, disturbance: Any) -> Array:
        f, h = self._rhs(disturbance), self.h
        h2, h6 = h / 2, h / 6
        xs: list[float] = x.tolist()
        ft, tx, ty, tz = u.tolist()
        try:
            for _ in range(self.substeps):
                k1 = f(t, xs, ft, tx, ty, tz)
                k2 = f(t + h2, [a + h2 * b for a, b in zip(xs, k1, strict=True)], ft, tx, ty, tz)
                k3 = f(t + h2, [a + h2 * b for a, b in zip(xs, k2, strict=True)], ft, tx, ty, tz)
                k4 = f(t + h, [a + h * b for a, b in zip(xs, k3, strict=True)], ft, tx, ty, tz)
                xs = [a + h6 * (b1 + 2 * b2 + 2 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(xs, k1, k2, k3, k4, strict=True)]
                t += h
        except (ValueError, OverflowError):
            return np.full(NX, np.nan)
        return np.array(xs)

    def advance_motor(self, t: float, x: Array, om: Array, om_cmd: Array, tau: float,
                      M: Array, disturbance: Any = None) -> tuple[Array, Array]:
        """Like :meth:`advance` on the joint state ``(x, ω)`` with ``ω̇ = (ω_cmd − ω)/τ`` and
        ``u = M ω²`` (see :func:`rk4_array_motor`)."""
        f, h = self._rhs(disturbance), self.h
        h2, h6 = h / 2, h / 6
        Mr = M.tolist()
        xs: list[float] = x.tolist()
        os_: list[float] = om.tolist()
        oc = om_cmd.tolist()

        def g(tt: float, xv: list[float], o: list[float]) -> tuple[list[float], list[float]]:
            w = [v * v for v in o]
            u = [r[0] * w[0] + r[1] * w[1] + r[2] * w[2] + r[3] * w[3] for r in Mr]
            return f(tt, xv, u[0], u[1], u[2], u[3]), [(c - v) / tau for c, v in
                                                       zip(oc, o, strict=True)]

        def stage(v: list[float], k: list[float], c: float) -> list[float]:
            return [a + c * b for a, b in zip(v, k, strict=True)]

        try:
            for _ in range(self.substeps):
                k1x, k1o = g(t, xs, os_)
                k2x, k2o = g(t + h2, stage(xs, k1x, h2), stage(os_, k1o, h2))
                k3x, k3o = g(t + h2, stage(xs, k2x, h2), stage(os_, k2o, h2))
                k4x, k4o = g(t + h, stage(xs, k3x, h), stage(os_, k3o, h))
                xs = [a + h6 * (b1 + 2 * b2 + 2 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(xs, k1x, k2x, k3x, k4x, strict=True)]
                os_ = [a + h6 * (b1 + 2 * b2 + 2 * b3 + b4)
                       for a, b1, b2, b3, b4 in zip(os_, k1o, k2o, k3o, k4o, strict=True)]
                t += h
        except (ValueError, OverflowError):
            return np.full(NX, np.nan), np.full(4, np.nan)
        return np.array(xs), np.array(os_)
