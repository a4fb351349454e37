"""Cascaded PID baseline (paper §V-E, Table III, after Bresciani 2008): position → angle → motor.

Structure (NED frame, SI units; one call of :meth:`CascadedPID.step` per sample ``dt``)

1. **Position loop** (x, y, z). ``e = p_ref − p``; the desired acceleration is
   ``a = KP e + KI ∫e dt + KD (v_ref − v)`` [m/s²] (eq. 37 with the derivative of the error
   taken from the measured and reference velocities, so a set-point step does not kick).
   With ``feedforward`` the reference acceleration is added.
2. **Thrust-vector mapping.** ``exact`` (default): the force the rotors must produce is
   ``f = m (g e₃ − a)``; it is limited to ``f_z ≥ 0.1 m g``, to a tilt of at most
   ``tilt_max`` from the vertical and to the thrust bounds, and inverted exactly into
   roll/pitch set points at the reference yaw (ZYX Euler angles, eq. 1). The collective
   thrust is the projection of ``f`` on the current body axis, ``ft = f · R e₃``, the thrust
   closest to ``f`` the vehicle can give in its present attitude. ``hover``: the hover
   linearization ``ft = m (g − a_z)``, ``θ = −a_fwd/g``, ``φ = a_right/g``.
3. **Attitude loop** (roll, pitch, yaw; yaw error wrapped to (−π, π]). With
   ``angle_form="cascade"`` (default) the Angle gains are read as a P-angle/P-rate cascade on
   an inertia-normalized command: the rate set point is ``KP e + KI ∫e`` (Euler rates,
   converted to body rates), and ``τ = I · KD (ω_sp − ω)`` with ω the *measured* body rate.
   Table III (5/0/10) then gives ``φ̈ = 50 e − 10 p``: ωn = 7.07 rad/s, ζ = 0.707.
   ``angle_form="parallel"`` reads them as ``τ = I (KP e + KI ∫e − KD ω)`` (see docs/pid.md:
   with 5/0/10 it has a 0.53 rad/s pole and the cascade oscillates).
4. **Motor loop.** When the simulator reports rotor speeds (``observe_rotor_speeds``,
   called only when its first-order motor-lag model is on), each rotor's desired speed
   ``ω_d = sqrt(M⁻¹ u)`` is fed forward and corrected by a PI on the speed error,
   ``ω_cmd = ω_d + KP (ω_d − ω) + KI ∫(ω_d − ω) dt``, clipped to ``[0, ω_max]``; the command
   is returned as ``u = M ω_cmd²`` (the simulator's ``sqrt(M⁻¹ u)`` recovers ``ω_cmd``
   exactly). Without rotor-speed reports the loop passes ``u`` through unchanged. The speed
   correction can ask for more than the thrust and torque limits allow (a lagging rotor);
   the command is then clipped to ``[hover − thrust_delta_max, hover + thrust_delta_max]``
   and ``±torque_max`` (the Table I input box by default; a ``"motor"`` saturation event),
   so the PID never commands outside its input box.

Every loop has output saturation, conditional-integration anti-windup (``"clamping"``) and a
first-order low-pass on its derivative signal; :meth:`CascadedPID.reset` clears integrators
and filters. Saturation events are recorded in :class:`~quadmpc.control.StepInfo`.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import MAX_REFERENCE, StepInfo, check_reference_range, check_step_args
from quadmpc.control.pid_mapping import ThrustMap, YawPriority, clip, items
from quadmpc.control.pid_sampling import ReferenceRows
from quadmpc.defaults import DT, check_dt, check_params
from quadmpc.pid_gains import PIDSettings
from quadmpc.references.sample import Reference
from quadmpc.vehicles.model import Quadrotor, wrap_angle
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["SATURATION_KINDS", "CascadedPID"]

Array = NDArray[np.float64]


SATURATION_KINDS = ("tilt", "thrust", "torque", "rotor", "motor")
"""Saturation events counted in ``StepInfo.extra["saturation_counts"]``."""

_FLOAT64 = np.dtype(np.float64)


def _filter_coefficient(tf: float, dt: float) -> float:
    """Coefficient β of the discrete first-order low-pass ``y += β (x − y)`` (backward Euler)."""
    return 1.0 if tf <= 0 else dt / (tf + dt)


def _caps(limit: float, ki: list[float]) -> list[float] | None:
    """Per-axis bounds on an integrator state from a bound on ``|KI ∫e|`` (None: no bound)."""
    if not math.isfinite(limit):
        return None
    return [limit / k if k > 0 else math.inf for k in ki]


class CascadedPID:
    """Cascaded position → attitude → motor PID controller.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Model parameters (mass, inertia, rotor coefficients, ω_max).
    dt : float
        Sample time [s].
    settings : PIDSettings, optional
        Gains and options; default Table III (see :mod:`quadmpc.pid_gains`).

    Notes
    -----
    ``step`` returns the absolute input ``[ft, τx, τy, τz]`` [N, N·m]. The controller keeps
    state between steps (integrators, filtered derivatives, the latest rotor speeds), so a
    run must start with :meth:`reset` (the simulator calls it). The reference is sampled
    as :class:`~quadmpc.control.pid_sampling.ReferenceRows` does (a built-in one several
    steps ahead on the grid ``k dt``; the numbers of ``sample(t)``); like the MPC, the PID
    must then not share one reference object with another thread stepping at the same time.
    Replacing ``params``, ``settings`` or ``dt`` takes effect at the next step.
    """

    def __init__(self, params: QuadrotorParams | None = None, dt: float = DT,
                 settings: PIDSettings | None = None) -> None:
        self.params = check_params(params)
        self.dt = check_dt(dt)
        if settings is not None and not isinstance(settings, PIDSettings):
            raise TypeError(f"settings must be a PIDSettings, got {type(settings).__name__}")
        self.settings = settings or PIDSettings()
        self._sample = ReferenceRows()
        self._prepare()
        self.reset()

    def _prepare(self) -> None:
        """The per-step constants of ``params``, ``settings`` and ``dt`` as Python floats
        (again when one of them is replaced)."""
        prm, s, dt = self.params, self.settings, self.dt
        quad = Quadrotor(prm)
        self._M = quad.mixing
        self._Minv = quad.mixing_inverse
        self._inertia = (prm.Ix, prm.Iy, prm.Iz)
        self._w_max2 = prm.omega_max**2
        self._ft_min = max(0.0, prm.hover_thrust - s.thrust_delta_max)
        self._ft_max = min(prm.hover_thrust + s.thrust_delta_max, 4 * prm.b * prm.omega_max**2)
        self._thrust = ThrustMap(prm, s, self._ft_min, self._ft_max)
        self._yaw_priority = YawPriority(prm)
        self._tau_max = tuple(float(v) for v in s.torque_max)
        self._beta = _filter_coefficient(s.derivative_filter, dt)
        self._gains = tuple(tuple(getattr(g, k).tolist() for k in ("kp", "ki", "kd"))
                            for g in (s.position, s.angle, s.motor))
        ka = self._gains[1]
        self._gain_i = ([d * i for d, i in zip(ka[2], ka[1], strict=True)]   # KD·KI
                        if s.angle_form == "cascade" else ka[1])
        self._caps = tuple(_caps(lim, g[1]) for lim, g in
                           zip(s.integrator_limit, self._gains, strict=True))
        self._clamping = s.anti_windup == "clamping"
        self._cascade = s.angle_form == "cascade"
        self._prepared = (prm, s, dt)
        # work vectors of the numpy products (their bits are pinned), written item by item
        self._sp, self._u4, self._w2 = np.zeros(3), np.zeros(4), np.zeros(4)
        self._Tinv = np.zeros((3, 3))
        self._Tinv[0, 0] = 1.0
        self._spv, self._u4v, self._w2v, self._Tv = (
            items(v) for v in (self._sp, self._u4, self._w2, self._Tinv))

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Clear integrators, derivative filters, rotor-speed reports and counters."""
        self._int_pos = [0.0, 0.0, 0.0]   # ∫ position error dt [m·s]
        self._int_ang = [0.0, 0.0, 0.0]   # ∫ angle error dt [rad·s]
        self._int_mot = [0.0, 0.0, 0.0, 0.0]   # ∫ rotor-speed error dt [rad]
        self._d_pos: list[float] | None = None   # filtered velocity error [m/s]
        self._d_ang: list[float] | None = None   # filtered body rates [rad/s]
        self._omega: list[float] | None = None   # rotor speeds reported for the coming step
        self._counts = dict.fromkeys(SATURATION_KINDS, 0)
        self._info: StepInfo | None = StepInfo()
        self._last: tuple[float, set[str], float, float, float, list[float]] | None = None
        self._sample.clear()

    @property
    def info(self) -> StepInfo:
        """Info of the last step (built when first asked for)."""
        info = self._info
        if info is None:
            assert self._last is not None  # set with _info = None by every step
            elapsed, sat, phi_d, theta_d, yaw_r, u = self._last
            info = self._info = StepInfo(
                "ok", elapsed, saturated=bool(sat),
                extra={"saturation": sorted(sat) if sat else [],
                       "saturation_counts": dict(self._counts),
                       "attitude_setpoint": [phi_d, theta_d, yaw_r]},
                command=np.array(u))
        return info

    @property
    def integrators(self) -> dict[str, Array]:
        """Copies of the integrator states: position [m·s], angle [rad·s], motor [rad]."""
        return {"position": np.array(self._int_pos), "angle": np.array(self._int_ang),
                "motor": np.array(self._int_mot)}

    def observe_rotor_speeds(self, omega: Array) -> None:
        """Receive the measured rotor speeds ω (4,) [rad/s] for the next :meth:`step`.

        The simulator calls this before each step only when its motor-lag model is on; the
        motor loop runs in the step that follows a report and passes through otherwise.
        """
        w = np.asarray(omega, dtype=float)
        if w.shape != (4,) or not np.all(np.isfinite(w)):
            raise ValueError(f"rotor speeds must be 4 finite numbers [rad/s], got {omega!r}")
        self._omega = w.tolist()

    # ---------------------------------------------------------------- helpers
    # The loops run on Python floats (numpy's per-call cost dominates on 3-vectors); the
    # matrix and dot products stay numpy's (BLAS, with its own summation order and fused
    # multiply-adds), on preallocated work vectors, so the numbers are those of the array
    # formulation exactly.
    def _integrate(self, integ: list[float], err: list[float], excess: list[float],
                   caps: list[float] | None) -> list[float]:
        """Conditional integration: skip axes whose output is saturated in the error's direction.

        ``excess`` = unsaturated − saturated output (0 where not saturated); ``caps`` bound
        each state so that the contribution ``|KI ∫e|`` stays within the loop's limit.
        """
        dt = self.dt
        if self._clamping:
            new = [i if (x > 1e-12 or x < -1e-12) and x * e > 0 else i + dt * e
                   for i, e, x in zip(integ, err, excess, strict=True)]
        else:
            new = [i + dt * e for i, e in zip(integ, err, strict=True)]
        if caps is not None:
            new = [min(max(n, -c), c) for n, c in zip(new, caps, strict=True)]
        return new

    def _integrate3(self, integ: list[float], err: list[float], excess: list[float],
                    caps: list[float] | None) -> list[float]:
        """:meth:`_integrate` for three axes, written out (the same arithmetic)."""
        dt = self.dt
        i0, i1, i2 = integ
        e0, e1, e2 = err
        n0, n1, n2 = i0 + dt * e0, i1 + dt * e1, i2 + dt * e2
        if self._clamping:
            x0, x1, x2 = excess
            if (x0 > 1e-12 or x0 < -1e-12) and x0 * e0 > 0:
                n0 = i0
            if (x1 > 1e-12 or x1 < -1e-12) and x1 * e1 > 0:
                n1 = i1
            if (x2 > 1e-12 or x2 < -1e-12) and x2 * e2 > 0:
                n2 = i2
        if caps is not None:
            n0, n1, n2 = clip(n0, -caps[0], caps[0]), clip(n1, -caps[1], caps[1]), \
                clip(n2, -caps[2], caps[2])
        return [n0, n1, n2]

    # ------------------------------------------------------------------ loops
    def _attitude_loop(self, x: list[float], trig: tuple[float, float, float, float],
                       phi_d: float, theta_d: float, yaw_d: float, yaw_rate_ff: float,
                       ) -> tuple[list[float], list[float]]:
        """Torques (unsaturated) (3,) and the angle error (3,); ``trig`` as in
        :class:`~quadmpc.control.pid_mapping.ThrustMap`."""
        kp, ki, kd = self._gains[1]
        phi, theta = x[0], x[1]
        e = [phi_d - phi, theta_d - theta, float(wrap_angle(float(yaw_d - x[2])))]
        w = self._d_ang = self._lowpass(self._d_ang, [x[3], x[4], x[5]])
        cf, sf, ct, st = trig
        # body rates from Euler rates: inverse of eq. 2's T, [[1, 0, −sθ], [0, cφ, sφ cθ],
        # [0, −sφ, cφ cθ]] (the constant entries are set once)
        T = self._Tv
        T[2], T[4], T[5], T[7], T[8] = -st, cf, sf * ct, -sf, cf * ct
        ia = self._int_ang
        sp = self._spv
        sp[0], sp[1] = kp[0] * e[0] + ki[0] * ia[0], kp[1] * e[1] + ki[1] * ia[1]
        sp2 = kp[2] * e[2] + ki[2] * ia[2]
        if self._cascade:
            if self.settings.feedforward:
                sp2 += yaw_rate_ff
            sp[2] = sp2
            b0, b1, b2 = self._Tinv.dot(self._sp).tolist()
            alpha = [kd[0] * (b0 - w[0]), kd[1] * (b1 - w[1]), kd[2] * (b2 - w[2])]
        else:
            sp[2] = sp2
            b0, b1, b2 = self._Tinv.dot(self._sp).tolist()
            alpha = [b0 - kd[0] * w[0], b1 - kd[1] * w[1], b2 - kd[2] * w[2]]
        inertia = self._inertia
        return [inertia[0] * alpha[0], inertia[1] * alpha[1], inertia[2] * alpha[2]], e

    def _lowpass(self, prev: list[float] | None, new: list[float]) -> list[float]:
        """``prev + β (new − prev)`` (3,); ``new`` on the first step."""
        if prev is None:
            return new
        b = self._beta
        return [prev[0] + b * (new[0] - prev[0]), prev[1] + b * (new[1] - prev[1]),
                prev[2] + b * (new[2] - prev[2])]

    def _rotor_squares(self, u: list[float]) -> list[float]:
        """``M⁻¹ u`` (4,): the squared rotor speeds [rad²/s²] of the input ``u`` (4,)."""
        u4 = self._u4v
        u4[0], u4[1], u4[2], u4[3] = u
        return self._Minv.dot(self._u4).tolist()

    def _motor_loop(self, u: list[float], w2: list[float]) -> tuple[list[float], bool, bool]:
        """Rotor-speed PI on ``u`` (4,) with ``w2 = M⁻¹ u``: returns (u to send, motor-loop
        saturated, rotor-limit saturated)."""
        w_max2 = self._w_max2
        w_hi = w_max2 * (1 + 1e-12)
        rotor_sat = not (-1e-9 <= w2[0] <= w_hi and -1e-9 <= w2[1] <= w_hi
                         and -1e-9 <= w2[2] <= w_hi and -1e-9 <= w2[3] <= w_hi)
        if self._omega is None:
            return u, False, rotor_sat
        omega_max = self.params.omega_max
        kp, ki, _ = self._gains[2]
        om_d = [math.sqrt(min(max(w, 0.0), w_max2)) for w in w2]
        err = [o - m for o, m in zip(om_d, self._omega, strict=True)]
        cmd = [o + p * e + i * s for o, p, i, e, s in
               zip(om_d, kp, ki, err, self._int_mot, strict=True)]
        cmd_sat = [min(max(c, 0.0), omega_max) for c in cmd]
        motor_sat = cmd_sat != cmd
        self._int_mot = self._integrate(self._int_mot, err,
                                        [c - cs for c, cs in zip(cmd, cmd_sat, strict=True)],
                                        self._caps[2])
        self._omega = None
        sq = self._w2v
        sq[0], sq[1], sq[2], sq[3] = (c * c for c in cmd_sat)
        out: list[float] = self._M.dot(self._w2).tolist()
        return out, motor_sat, rotor_sat

    # ------------------------------------------------------------------- step
    def step(self, t: float, x: Array, reference: Reference) -> Array:
        """Absolute input ``u = [ft, τx, τy, τz]`` (4,) for state ``x`` (12,) at time ``t`` [s].

        Raises
        ------
        ValueError
            Non-finite time, state or reference.
        """
        t0 = time.perf_counter()
        if (type(x) is np.ndarray and x.dtype is _FLOAT64 and x.shape == (12,)
                and type(t) is float and math.isfinite(t)):
            xl = x.tolist()
            if not all(map(math.isfinite, xl)):
                xl = check_step_args(t, x).tolist()  # raises, naming the entries
        else:
            xl = check_step_args(t, x).tolist()
        ref = self._sample(t, reference, self.dt)
        yaw_r, yaw_rate_r = ref[9], ref[10]
        # a sum within the bound has every entry finite and within it (NaN fails the test)
        if not (sum(map(abs, ref[:9])) <= MAX_REFERENCE and math.isfinite(yaw_r)):
            check_reference_range(t, ref[:9])  # positions, velocities, accelerations
            if not math.isfinite(yaw_r):
                raise ValueError(f"reference at t={t} is not finite")
        s = self.settings
        if self._prepared[0] is not self.params or self._prepared[1] is not s \
                or self._prepared[2] != self.dt:
            self._prepare()
        tm = self._tau_max
        sat_events: set[str] = set()

        # 1. position loop → desired acceleration a = KP e + KI ∫e + KD (v_ref − v)
        kp, ki, kd = self._gains[0]
        e_pos = [ref[0] - xl[9], ref[1] - xl[10], ref[2] - xl[11]]
        d = self._d_pos = self._lowpass(self._d_pos, [ref[3] - xl[6], ref[4] - xl[7],
                                                      ref[5] - xl[8]])
        ip = self._int_pos
        a = [kp[0] * e_pos[0] + ki[0] * ip[0] + kd[0] * d[0],
             kp[1] * e_pos[1] + ki[1] * ip[1] + kd[1] * d[1],
             kp[2] * e_pos[2] + ki[2] * ip[2] + kd[2] * d[2]]
        if s.feedforward:
            a = [a[0] + ref[6], a[1] + ref[7], a[2] + ref[8]]
        # 2. thrust vector → ft, roll/pitch set points
        trig = (math.cos(xl[0]), math.sin(xl[0]), math.cos(xl[1]), math.sin(xl[1]))
        ft, phi_d, theta_d, a_dem = self._thrust(xl, trig, a, yaw_r, sat_events)
        self._int_pos = self._integrate3(ip, e_pos, [a[0] - a_dem[0], a[1] - a_dem[1],
                                                    a[2] - a_dem[2]], self._caps[0])
        # 3. attitude loop → torques
        tau, e_ang = self._attitude_loop(xl, trig, phi_d, theta_d, yaw_r, yaw_rate_r)
        t0_, t1_, t2_ = tau
        tau_sat = [t0_ if -tm[0] <= t0_ <= tm[0] else clip(t0_, -tm[0], tm[0]),
                   t1_ if -tm[1] <= t1_ <= tm[1] else clip(t1_, -tm[1], tm[1]),
                   t2_ if -tm[2] <= t2_ <= tm[2] else clip(t2_, -tm[2], tm[2])]
        if tau_sat != tau:
            sat_events.add("torque")
            excess = [v - vs if gi > 0 else 0.0 for v, vs, gi in
                      zip(tau, tau_sat, self._gain_i, strict=True)]
        else:
            excess = [0.0, 0.0, 0.0]
        self._int_ang = self._integrate3(self._int_ang, e_ang, excess, self._caps[1])
        u = [ft, *tau_sat]
        w2 = self._rotor_squares(u)
        if not self._yaw_priority.clear(w2) and self._yaw_priority(u):
            sat_events.add("rotor")
            w2 = self._rotor_squares(u)
        # 4. motor loop (or pass-through), its output kept inside the input box
        u_out, motor_sat, rotor_sat = self._motor_loop(u, w2)
        f_, t0_, t1_, t2_ = u_out
        u_box = [f_ if self._ft_min <= f_ <= self._ft_max else clip(f_, self._ft_min,
                                                                    self._ft_max),
                 t0_ if -tm[0] <= t0_ <= tm[0] else clip(t0_, -tm[0], tm[0]),
                 t1_ if -tm[1] <= t1_ <= tm[1] else clip(t1_, -tm[1], tm[1]),
                 t2_ if -tm[2] <= t2_ <= tm[2] else clip(t2_, -tm[2], tm[2])]
        if u_box != u_out:
            motor_sat, u_out = True, u_box
        if motor_sat:
            sat_events.add("motor")
        if rotor_sat:
            sat_events.add("rotor")
        if sat_events:
            for k in sat_events:
                self._counts[k] += 1
        self._info = None
        self._last = (time.perf_counter() - t0, sat_events, phi_d, theta_d, yaw_r, u_out)
        return np.array(u_out)

