"""RK4 of the rigid-body model in air-relative wind, written out on Python floats.

The fast path of :class:`~quadmpc.rk4.ScalarRK4` for the most common perturbed plant (a
Monte-Carlo draw): the force of one :class:`~quadmpc.forces.Wind` with ``air_relative=True``,
``F = c ⊙ (w(t) − v)`` [N] inertial NED, no torque, no rotor drag, the wind velocity ``w``
looked up in a table of the run's stage times (:class:`~quadmpc.world.StageForcing`). Every
stage evaluates eqs 3–6 and the force inline (no function call per stage), in exactly the
order of the general scalar integrator, so the two give the same numbers bit for bit
(``tests/test_sim.py`` checks this on random states, inputs and winds).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from .params import QuadrotorParams

__all__ = ["WindTable", "advance_in_wind"]

WindTable = tuple[dict[float, list[float]], Callable[[float], list[float]],
                  tuple[float, float, float]]
"""``(table, wind_at, c)``: wind velocity [m/s] (3 floats) by stage time [s], the wind at a
time missing from the table, and the drag coefficients ``c`` [N·s/m] per inertial axis."""


def advance_in_wind(prm: QuadrotorParams, h: float, substeps: int, t: float,
                    x: list[float], u: list[float], wind: WindTable) -> list[float] | None:
    """State after ``substeps`` RK4 steps of ``h`` seconds from ``x`` at time ``t`` [s].

    Parameters
    ----------
    prm : QuadrotorParams
        The plant's parameters.
    h : float
        Integration step [s].
    substeps : int
        RK4 steps.
    t : float
        Start time [s].
    x : list of 12 floats
        State (NED, SI).
    u : list of 4 floats
        Held input ``[ft, τx, τy, τz]`` [N, N·m] (as the rotors deliver it).
    wind : WindTable
        The wind (see :data:`WindTable`).

    Returns
    -------
    list of 12 floats or None
        The state, or ``None`` when a ``math`` function overflowed (the state blew up).
    """
    Ix, Iy, Iz, m, g = prm.Ix, prm.Iy, prm.Iz, prm.m, prm.g
    cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    table, wind_at, (k0, k1, k2) = wind
    get = table.get
    cos, sin, tan = math.cos, math.sin, math.tan
    h2, h6 = h / 2, h / 6
    phi, th, psi, p, q, r, vx, vy, vz, px, py, pz = x
    ft, tx, ty, tz = u
    a = ft / m
    na = -a
    ap, aq, ar = tx / Ix, ty / Iy, tz / Iz
    try:
        for _ in range(substeps):
            # stage 1: (t, x)
            w = get(t)
            if w is None:
                w = wind_at(t)
            cf, sf, ct, st, tt, cp, sp = (cos(phi), sin(phi), cos(th), sin(th), tan(th),
                                          cos(psi), sin(psi))
            a0 = p + r * cf * tt + q * sf * tt
            a1 = q * cf - r * sf
            a2 = r * cf / ct + q * sf / ct
            a3 = cx * r * q + ap + 0.0
            a4 = cy * p * r + aq + 0.0
            a5 = cz * p * q + ar + 0.0
            a6 = na * (sf * sp + cf * cp * st) + k0 * (w[0] - vx) / m
            a7 = na * (cf * sp * st - cp * sf) + k1 * (w[1] - vy) / m
            a8 = g - a * (ct * cf) + k2 * (w[2] - vz) / m
            # stage 2: (t + h/2, x + h/2 k1)
            tm = t + h2
            w = get(tm)
            if w is None:
                w = wind_at(tm)
            bvx, bvy, bvz = vx + h2 * a6, vy + h2 * a7, vz + h2 * a8
            s0, s1, s2 = phi + h2 * a0, th + h2 * a1, psi + h2 * a2
            s3, s4, s5 = p + h2 * a3, q + h2 * a4, r + h2 * a5
            cf, sf, ct, st, tt, cp, sp = (cos(s0), sin(s0), cos(s1), sin(s1), tan(s1),
                                          cos(s2), sin(s2))
            b0 = s3 + s5 * cf * tt + s4 * sf * tt
            b1 = s4 * cf - s5 * sf
            b2 = s5 * cf / ct + s4 * sf / ct
            b3 = cx * s5 * s4 + ap + 0.0
            b4 = cy * s3 * s5 + aq + 0.0
            b5 = cz * s3 * s4 + ar + 0.0
            b6 = na * (sf * sp + cf * cp * st) + k0 * (w[0] - bvx) / m
            b7 = na * (cf * sp * st - cp * sf) + k1 * (w[1] - bvy) / m
            b8 = g - a * (ct * cf) + k2 * (w[2] - bvz) / m
            # stage 3: (t + h/2, x + h/2 k2), the same wind
            cvx, cvy, cvz = vx + h2 * b6, vy + h2 * b7, vz + h2 * b8
            s0, s1, s2 = phi + h2 * b0, th + h2 * b1, psi + h2 * b2
            s3, s4, s5 = p + h2 * b3, q + h2 * b4, r + h2 * b5
            cf, sf, ct, st, tt, cp, sp = (cos(s0), sin(s0), cos(s1), sin(s1), tan(s1),
                                          cos(s2), sin(s2))
            c0 = s3 + s5 * cf * tt + s4 * sf * tt
            c1 = s4 * cf - s5 * sf
            c2 = s5 * cf / ct + s4 * sf / ct
            c3 = cx * s5 * s4 + ap + 0.0
            c4 = cy * s3 * s5 + aq + 0.0
            c5 = cz * s3 * s4 + ar + 0.0
            c6 = na * (sf * sp + cf * cp * st) + k0 * (w[0] - cvx) / m
            c7 = na * (cf * sp * st - cp * sf) + k1 * (w[1] - cvy) / m
            c8 = g - a * (ct * cf) + k2 * (w[2] - cvz) / m
            # stage 4: (t + h, x + h k3)
            te = t + h
            w = get(te)
            if w is None:
                w = wind_at(te)
            evx, evy, evz = vx + h * c6, vy + h * c7, vz + h * c8
            s0, s1, s2 = phi + h * c0, th + h * c1, psi + h * c2
            s3, s4, s5 = p + h * c3, q + h * c4, r + h * c5
            cf, sf, ct, st, tt, cp, sp = (cos(s0), sin(s0), cos(s1), sin(s1), tan(s1),
                                          cos(s2), sin(s2))
            e0 = s3 + s5 * cf * tt + s4 * sf * tt
            e1 = s4 * cf - s5 * sf
            e2 = s5 * cf / ct + s4 * sf / ct
            e3 = cx * s5 * s4 + ap + 0.0
            e4 = cy * s3 * s5 + aq + 0.0
            e5 = cz * s3 * s4 + ar + 0.0
            e6 = na * (sf * sp + cf * cp * st) + k0 * (w[0] - evx) / m
            e7 = na * (cf * sp * st - cp * sf) + k1 * (w[1] - evy) / m
            e8 = g - a * (ct * cf) + k2 * (w[2] - evz) / m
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
    except (ValueError, OverflowError):  # math.cos(inf) and the like: the state blew up
        return None
    return [phi, th, psi, p, q, r, vx, vy, vz, px, py, pz]
