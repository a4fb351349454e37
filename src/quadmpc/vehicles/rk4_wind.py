"""RK4 of the rigid-body model in air-relative wind, written out on Python floats.

The fast path of :class:`~quadmpc.vehicles.rk4.ScalarRK4` for the most common perturbed plant (a
Monte-Carlo draw): the force of one :class:`~quadmpc.world.forces.Wind` with ``air_relative=True``,
``F = c ⊙ (w(t) − v)`` [N] inertial NED, no torque, no rotor drag, the wind velocity ``w``
read from a :class:`WindTable` of the run's stage times (built by
:class:`~quadmpc.world.environment.StageForcing`). Every stage evaluates eqs 3–6 and the force
inline (no function call per stage), in exactly the order of the general scalar integrator, so the
two give the same numbers bit for bit (``tests/test_sim.py`` checks this on random states,
inputs and winds).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["WindTable", "advance_in_wind"]


class WindTable:
    """The wind velocity [m/s] of one run at its RK4 stage times, two ways.

    Parameters
    ----------
    steps : dict
        Interval start time [s] → the wind at that interval's ``2 substeps + 1`` stage times
        in integration order (``t``, ``t + h/2``, ``t + h``, ``t + h + h/2``, ...), flattened
        to ``3 (2 substeps + 1)`` floats: what :func:`advance_in_wind` reads, one dictionary
        look-up per interval.
    h : float
        Integration step [s] of ``steps``.
    substeps : int
        RK4 steps per interval of ``steps``.
    build_table : callable
        ``build_table() -> {stage time [s]: wind (3 floats)}`` over every distinct stage
        time, called once when :attr:`table` is first needed.
    wind_at : callable
        The wind (3 floats) at a time missing from the table.
    drag : 3 floats
        Drag coefficients ``c`` [N·s/m] per inertial axis.
    """

    def __init__(self, steps: dict[float, list[float]], h: float, substeps: int,
                 build_table: Callable[[], dict[float, list[float]]],
                 wind_at: Callable[[float], list[float]],
                 drag: tuple[float, float, float]) -> None:
        self.steps, self.h, self.substeps = steps, h, substeps
        self._build = build_table
        self._table: dict[float, list[float]] | None = None
        self.wind_at, self.drag = wind_at, drag

    @property
    def table(self) -> dict[float, list[float]]:
        """Stage time [s] → wind velocity (3 floats), built on first use."""
        if self._table is None:
            self._table = self._build()
        return self._table

    def at(self, t: float) -> list[float]:
        """The wind velocity (3 floats) [m/s] at time ``t`` [s]: the table's where it has
        ``t``, else :attr:`wind_at`."""
        w = self.table.get(t)
        return self.wind_at(t) if w is None else w

    def interval(self, t: float, h: float, substeps: int) -> list[float]:
        """The ``3 (2 substeps + 1)`` wind floats of the interval starting at ``t`` [s] in
        ``substeps`` steps of ``h`` [s] (the stage times formed as the integrator forms
        them): from :attr:`steps` when it holds it, else time by time through :meth:`at`."""
        if h == self.h and substeps == self.substeps:
            w = self.steps.get(t)
            if w is not None:
                return w
        at, h2 = self.at, h / 2
        out: list[float] = []
        for _ in range(substeps):
            out += at(t)
            out += at(t + h2)
            te = t + h
            t += h
        out += at(te)
        return out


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
        The wind and its drag coefficients.

    Returns
    -------
    list of 12 floats or None
        The state, or ``None`` when a ``math`` function overflowed (the state blew up).
    """
    Ix, Iy, Iz, m, g = prm.Ix, prm.Iy, prm.Iz, prm.m, prm.g
    cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    k0, k1, k2 = wind.drag
    W = wind.interval(t, h, substeps)  # the wind at t, t + h/2, t + h, ... (3 floats each)
    cos, sin, tan = math.cos, math.sin, math.tan
    h2, h6 = h / 2, h / 6
    phi, th, psi, p, q, r, vx, vy, vz, px, py, pz = x
    ft, tx, ty, tz = u
    a = ft / m
    na = -a
    ap, aq, ar = tx / Ix, ty / Iy, tz / Iz
    i = 0
    wx, wy, wz = W[0], W[1], W[2]
    # The stage expressions are those of the general scalar path term for term; r cos φ and
    # q sin φ are formed once per stage (Python evaluates r * cf * tt as (r * cf) * tt).
    try:
        for _ in range(substeps):
            # stage 1: (t, x)
            cf = cos(phi)
            sf = sin(phi)
            ct = cos(th)
            st = sin(th)
            tt = tan(th)
            cp = cos(psi)
            sp = sin(psi)
            rc = r * cf
            qs = q * sf
            a0 = p + rc * tt + qs * tt
            a1 = q * cf - r * sf
            a2 = rc / ct + qs / ct
            a3 = cx * r * q + ap + 0.0
            a4 = cy * p * r + aq + 0.0
            a5 = cz * p * q + ar + 0.0
            a6 = na * (sf * sp + cf * cp * st) + k0 * (wx - vx) / m
            a7 = na * (cf * sp * st - cp * sf) + k1 * (wy - vy) / m
            a8 = g - a * (ct * cf) + k2 * (wz - vz) / m
            # stage 2: (t + h/2, x + h/2 k1)
            wx = W[i + 3]
            wy = W[i + 4]
            wz = W[i + 5]
            bvx = vx + h2 * a6
            bvy = vy + h2 * a7
            bvz = vz + h2 * a8
            s0 = phi + h2 * a0
            s1 = th + h2 * a1
            s2 = psi + h2 * a2
            s3 = p + h2 * a3
            s4 = q + h2 * a4
            s5 = r + h2 * a5
            cf = cos(s0)
            sf = sin(s0)
            ct = cos(s1)
            st = sin(s1)
            tt = tan(s1)
            cp = cos(s2)
            sp = sin(s2)
            rc = s5 * cf
            qs = s4 * sf
            b0 = s3 + rc * tt + qs * tt
            b1 = s4 * cf - s5 * sf
            b2 = rc / ct + qs / ct
            b3 = cx * s5 * s4 + ap + 0.0
            b4 = cy * s3 * s5 + aq + 0.0
            b5 = cz * s3 * s4 + ar + 0.0
            b6 = na * (sf * sp + cf * cp * st) + k0 * (wx - bvx) / m
            b7 = na * (cf * sp * st - cp * sf) + k1 * (wy - bvy) / m
            b8 = g - a * (ct * cf) + k2 * (wz - bvz) / m
            # stage 3: (t + h/2, x + h/2 k2), the same wind
            cvx = vx + h2 * b6
            cvy = vy + h2 * b7
            cvz = vz + h2 * b8
            s0 = phi + h2 * b0
            s1 = th + h2 * b1
            s2 = psi + h2 * b2
            s3 = p + h2 * b3
            s4 = q + h2 * b4
            s5 = r + h2 * b5
            cf = cos(s0)
            sf = sin(s0)
            ct = cos(s1)
            st = sin(s1)
            tt = tan(s1)
            cp = cos(s2)
            sp = sin(s2)
            rc = s5 * cf
            qs = s4 * sf
            c0 = s3 + rc * tt + qs * tt
            c1 = s4 * cf - s5 * sf
            c2 = rc / ct + qs / ct
            c3 = cx * s5 * s4 + ap + 0.0
            c4 = cy * s3 * s5 + aq + 0.0
            c5 = cz * s3 * s4 + ar + 0.0
            c6 = na * (sf * sp + cf * cp * st) + k0 * (wx - cvx) / m
            c7 = na * (cf * sp * st - cp * sf) + k1 * (wy - cvy) / m
            c8 = g - a * (ct * cf) + k2 * (wz - cvz) / m
            # stage 4: (t + h, x + h k3); its wind is the next step's first
            i += 6
            wx = W[i]
            wy = W[i + 1]
            wz = W[i + 2]
            evx = vx + h * c6
            evy = vy + h * c7
            evz = vz + h * c8
            s0 = phi + h * c0
            s1 = th + h * c1
            s2 = psi + h * c2
            s3 = p + h * c3
            s4 = q + h * c4
            s5 = r + h * c5
            cf = cos(s0)
            sf = sin(s0)
            ct = cos(s1)
            st = sin(s1)
            tt = tan(s1)
            cp = cos(s2)
            sp = sin(s2)
            rc = s5 * cf
            qs = s4 * sf
            e0 = s3 + rc * tt + qs * tt
            e1 = s4 * cf - s5 * sf
            e2 = rc / ct + qs / ct
            e3 = cx * s5 * s4 + ap + 0.0
            e4 = cy * s3 * s5 + aq + 0.0
            e5 = cz * s3 * s4 + ar + 0.0
            e6 = na * (sf * sp + cf * cp * st) + k0 * (wx - evx) / m
            e7 = na * (cf * sp * st - cp * sf) + k1 * (wy - evy) / m
            e8 = g - a * (ct * cf) + k2 * (wz - evz) / m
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
    except (ValueError, OverflowError):  # math.cos(inf) and the like: the state blew up
        return None
    return [phi, th, psi, p, q, r, vx, vy, vz, px, py, pz]
