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

from ..argcheck import bounded_float
from ..model import Quadrotor
from ..params import QuadrotorParams
from ..references import Reference
from .base import StepInfo, check_step_args
from .pid_gains import PRESETS, LoopGains, PIDSettings, preset_gains

__all__ = ["MAX_REFERENCE", "PRESETS", "SATURATION_KINDS", "CascadedPID", "LoopGains",
           "PIDSettings", "preset_gains"]

Array = NDArray[np.float64]

MAX_REFERENCE = 1e6
"""Largest reference position [m], velocity [m/s] or acceleration [m/s²] accepted: larger
finite values (1e308) would overflow the loops into NaN."""

SATURATION_KINDS = ("tilt", "thrust", "torque", "rotor", "motor")
"""Saturation events counted in ``StepInfo.extra["saturation_counts"]``."""


def _filter_coefficient(tf: float, dt: float) -> float:
    """Coefficient β of the discrete first-order low-pass ``y += β (x − y)`` (backward Euler)."""
    return 1.0 if tf <= 0 else dt / (tf + dt)


class CascadedPID:
    """Cascaded position → attitude → motor PID controller.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Model parameters (mass, inertia, rotor coefficients, ω_max).
    dt : float
        Sample time [s].
    settings : PIDSettings, optional
        Gains and options; default Table III (see :mod:`quadmpc.control.pid_gains`).

    Notes
    -----
    ``step`` returns the absolute input ``[ft, τx, τy, τz]`` [N, N·m]. The controller keeps
    state between steps (integrators, filtered derivatives, the latest rotor speeds), so a
    run must start with :meth:`reset` (the simulator calls it).
    """

    def __init__(self, params: QuadrotorParams | None = None, dt: float = 0.05,
                 settings: PIDSettings | None = None) -> None:
        if params is not None and not isinstance(params, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams, got {type(params).__name__}")
        if settings is not None and not isinstance(settings, PIDSettings):
            raise TypeError(f"settings must be a PIDSettings, got {type(settings).__name__}")
        self.params = params or QuadrotorParams()
        self.dt = bounded_float("dt", dt, 0.0, 10.0, lo_open=True)
        self.settings = settings or PIDSettings()
        prm = self.params
        quad = Quadrotor(prm)
        self._M = quad.mixing
        self._Minv = quad.mixing_inverse
        self._inertia = (prm.Ix, prm.Iy, prm.Iz)
        s = self.settings
        self._ft_min = max(0.0, prm.hover_thrust - s.thrust_delta_max)
        self._ft_max = min(prm.hover_thrust + s.thrust_delta_max, 4 * prm.b * prm.omega_max**2)
        self._tau_max = tuple(float(v) for v in s.torque_max)
        self._beta = _filter_coefficient(s.derivative_filter, self.dt)
        self.reset()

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
        self._info = StepInfo()

    @property
    def info(self) -> StepInfo:
        """Info of the last step."""
        return self._info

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
    # matrix products stay numpy's, so the numbers are those of the array formulation.
    def _lowpass(self, prev: list[float] | None, new: list[float]) -> list[float]:
        if prev is None:
            return new
        b = self._beta
        return [p + b * (n - p) for p, n in zip(prev, new, strict=True)]

    def _integrate(self, integ: list[float], err: list[float], ki: Array,
                   excess: list[float], limit: float) -> list[float]:
        """Conditional integration: skip axes whose output is saturated in the error's direction.

        ``excess`` = unsaturated − saturated output (0 where not saturated). Also bounds the
        contribution ``|KI ∫e|`` by ``limit``.
        """
        dt = self.dt
        new = [i + dt * e for i, e in zip(integ, err, strict=True)]
        if self.settings.anti_windup == "clamping":
            new = [i if abs(x) > 1e-12 and x * e > 0 else n
                   for i, n, x, e in zip(integ, new, excess, err, strict=True)]
        if math.isfinite(limit):
            out = []
            for n, k in zip(new, ki.tolist(), strict=True):
                cap = limit / k if k > 0 else math.inf
                out.append(min(max(n, -cap), cap))
            new = out
        return new

    def _yaw_priority(self, u: list[float]) -> bool:
        """Give the yaw torque the lowest priority in the rotor allocation (in place).

        The yaw torque comes from small drag differences (at most ``2 d ω_max²``), so a large
        yaw error would otherwise push rotors into their limits and the rotor saturation
        would take roll/pitch authority away. Here ``τz`` is clipped to the interval that
        keeps every rotor in ``[0, ω_max²]`` given the thrust and roll/pitch torques (when
        those alone are feasible), as flight stacks do. Returns True if ``τz`` was reduced.
        """
        w0 = self._Minv[:, :3].dot(np.array(u[:3])).tolist()
        c = self._Minv[:, 3].tolist()
        w_max2 = self.params.omega_max**2
        if any(w < 0.0 or w > w_max2 for w in w0):
            return False  # thrust/roll/pitch already saturate: leave it to the rotor limits
        lo = max(-w / ci if ci > 0 else (w_max2 - w) / ci for w, ci in zip(w0, c, strict=True))
        hi = min((w_max2 - w) / ci if ci > 0 else -w / ci for w, ci in zip(w0, c, strict=True))
        tz = min(max(u[3], lo), hi)
        if tz != u[3]:
            u[3] = tz
            return True
        return False

    # ------------------------------------------------------------------ loops
    def _position_loop(self, x: list[float], pos_r: list[float], vel_r: list[float],
                       acc_r: list[float]) -> tuple[list[float], list[float]]:
        """Desired acceleration (unsaturated) and the position error, both (3,) NED."""
        g = self.settings.position
        e = [pos_r[0] - x[9], pos_r[1] - x[10], pos_r[2] - x[11]]
        d = self._d_pos = self._lowpass(self._d_pos, [vel_r[0] - x[6], vel_r[1] - x[7],
                                                      vel_r[2] - x[8]])
        i = self._int_pos
        a = [kp * ei + ki * ii + kd * di for kp, ki, kd, ei, ii, di in
             zip(g.kp.tolist(), g.ki.tolist(), g.kd.tolist(), e, i, d, strict=True)]
        if self.settings.feedforward:
            a = [ai + ar for ai, ar in zip(a, acc_r, strict=True)]
        return a, e

    def _thrust_vector(self, x: list[float], a: list[float], yaw: float,
                       ) -> tuple[float, float, float, list[float], set[str]]:
        """Map desired acceleration to (ft, φ_d, θ_d), the acceleration actually demanded."""
        s = self.settings
        prm = self.params
        m, g = prm.m, prm.g
        sat: set[str] = set()
        cpsi, spsi = math.cos(yaw), math.sin(yaw)
        if s.thrust_mapping == "hover":
            ft = m * (g - a[2])
            a_fwd = cpsi * a[0] + spsi * a[1]
            a_right = -spsi * a[0] + cpsi * a[1]
            theta_d, phi_d = -a_fwd / g, a_right / g
            tilt = math.hypot(theta_d, phi_d)
            if tilt > s.tilt_max:
                theta_d, phi_d = theta_d * s.tilt_max / tilt, phi_d * s.tilt_max / tilt
                sat.add("tilt")
            if not self._ft_min <= ft <= self._ft_max:
                sat.add("thrust")
                ft = min(max(ft, self._ft_min), self._ft_max)
            a_fwd, a_right = -g * theta_d, g * phi_d
            return ft, phi_d, theta_d, [cpsi * a_fwd - spsi * a_right,
                                        spsi * a_fwd + cpsi * a_right, g - ft / m], sat
        # exact thrust-vector inversion: the force the rotors must give (NED)
        f0, f1, f2 = m * (0.0 - a[0]), m * (0.0 - a[1]), m * (g - a[2])
        fz_min = max(0.1 * m * g, self._ft_min)
        if f2 < fz_min:
            f2 = fz_min
            sat.add("thrust")
        fh = math.hypot(f0, f1)
        fh_max = f2 * math.tan(s.tilt_max)
        if fh > fh_max:
            c = fh_max / fh
            f0, f1 = f0 * c, f1 * c
            sat.add("tilt")
        f = np.array([f0, f1, f2])
        norm = math.sqrt(f.dot(f))  # numpy's vector norm, as its own reduction
        if norm > self._ft_max:
            c = self._ft_max / norm
            f0, f1, f2 = f0 * c, f1 * c, f2 * c
            f = np.array([f0, f1, f2])
            norm = self._ft_max
            sat.add("thrust")
        # desired body z axis (thrust direction) in the yaw frame: [cφ sθ, −sφ, cφ cθ]
        bx = (cpsi * f0 + spsi * f1) / norm
        by = (-spsi * f0 + cpsi * f1) / norm
        bz = f2 / norm
        phi_d = math.asin(max(-1.0, min(1.0, -by)))
        theta_d = math.atan2(bx, bz)
        # thrust: projection of f on the current body thrust axis R e3
        phi, theta, psi = x[0], x[1], x[2]
        b3 = np.array([
            math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
            math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
            math.cos(phi) * math.cos(theta)])
        ft = float(f.dot(b3))
        if ft < self._ft_min:
            ft = self._ft_min
        return ft, phi_d, theta_d, [0.0 - f0 / m, 0.0 - f1 / m, g - f2 / m], sat

    def _attitude_loop(self, x: list[float], eta_d: list[float], yaw_rate_ff: float,
                       ) -> tuple[list[float], list[float], list[float]]:
        """Torques (unsaturated) (3,), angle error (3,), and ∂τ/∂(∫e) sign helper (3,)."""
        s = self.settings
        g = s.angle
        phi, theta = x[0], x[1]
        e = [eta_d[0] - x[0], eta_d[1] - x[1], _wrap(eta_d[2] - x[2])]
        w = self._d_ang = self._lowpass(self._d_ang, [x[3], x[4], x[5]])
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        # body rates from Euler rates: inverse of eq. 2's T
        Tinv = np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
        kp, ki, kd = g.kp.tolist(), g.ki.tolist(), g.kd.tolist()
        sp = [p * ei + i * ii for p, i, ei, ii in zip(kp, ki, e, self._int_ang, strict=True)]
        if s.angle_form == "cascade":
            if s.feedforward:
                sp[2] += yaw_rate_ff
            body = Tinv.dot(np.array(sp)).tolist()
            alpha = [d * (b - wi) for d, b, wi in zip(kd, body, w, strict=True)]
            gain_i = [d * i for d, i in zip(kd, ki, strict=True)]  # torque grows through KD·KI
        else:
            body = Tinv.dot(np.array(sp)).tolist()
            alpha = [b - d * wi for b, d, wi in zip(body, kd, w, strict=True)]
            gain_i = ki
        return [self._inertia[0] * alpha[0], self._inertia[1] * alpha[1],
                self._inertia[2] * alpha[2]], e, gain_i

    def _motor_loop(self, u: list[float]) -> tuple[list[float], bool, bool]:
        """Rotor-speed PI: returns (u to send, motor-loop saturated, rotor-limit saturated)."""
        prm = self.params
        w2 = self._Minv.dot(np.array(u)).tolist()
        w_max2 = prm.omega_max**2
        w_hi = w_max2 * (1 + 1e-12)
        rotor_sat = any(w < -1e-9 or w > w_hi for w in w2)
        if self._omega is None:
            return u, False, rotor_sat
        gm = self.settings.motor
        om_d = [math.sqrt(min(max(w, 0.0), w_max2)) for w in w2]
        err = [o - m for o, m in zip(om_d, self._omega, strict=True)]
        cmd = [o + kp * e + ki * i for o, kp, ki, e, i in
               zip(om_d, gm.kp.tolist(), gm.ki.tolist(), err, self._int_mot, strict=True)]
        cmd_sat = [min(max(c, 0.0), prm.omega_max) for c in cmd]
        motor_sat = cmd_sat != cmd
        self._int_mot = self._integrate(self._int_mot, err, gm.ki,
                                        [c - cs for c, cs in zip(cmd, cmd_sat, strict=True)],
                                        self.settings.integrator_limit[2])
        self._omega = None
        out: list[float] = self._M.dot(np.array([c * c for c in cmd_sat])).tolist()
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
        xl = check_step_args(t, x).tolist()
        smp = reference.sample(t)
        pos_r = np.asarray(smp.position, float).reshape(3).tolist()
        vel_r = np.asarray(smp.velocity, float).reshape(3).tolist()
        acc_r = np.asarray(smp.acceleration, float).reshape(3).tolist()
        yaw_r = float(np.asarray(smp.yaw))
        yaw_rate_r = float(np.asarray(smp.yaw_rate))
        ref9 = pos_r + vel_r + acc_r
        if not (all(map(math.isfinite, ref9)) and math.isfinite(yaw_r)):
            raise ValueError(f"reference at t={t} is not finite")
        big = max(map(abs, ref9))
        if big > MAX_REFERENCE:
            raise ValueError(f"reference at t={t} has an entry of magnitude {big:.3g}; at most "
                             f"{MAX_REFERENCE:g} (m, m/s, m/s²) is accepted")
        s = self.settings
        tm = self._tau_max

        # 1. position loop → desired acceleration
        a, e_pos = self._position_loop(xl, pos_r, vel_r, acc_r)
        # 2. thrust vector → ft, roll/pitch set points
        ft, phi_d, theta_d, a_dem, sat_events = self._thrust_vector(xl, a, yaw_r)
        self._int_pos = self._integrate(self._int_pos, e_pos, s.position.ki,
                                        [ai - di for ai, di in zip(a, a_dem, strict=True)],
                                        s.integrator_limit[0])
        # 3. attitude loop → torques
        tau, e_ang, gain_i = self._attitude_loop(xl, [phi_d, theta_d, yaw_r], yaw_rate_r)
        tau_sat = [min(max(v, -c), c) for v, c in zip(tau, tm, strict=True)]
        if tau_sat != tau:
            sat_events.add("torque")
        excess = [v - vs if gi > 0 else 0.0 for v, vs, gi in
                  zip(tau, tau_sat, gain_i, strict=True)]
        self._int_ang = self._integrate(self._int_ang, e_ang, s.angle.ki, excess,
                                        s.integrator_limit[1])
        u = [ft, *tau_sat]
        if self._yaw_priority(u):
            sat_events.add("rotor")
        # 4. motor loop (or pass-through), its output kept inside the input box
        u_out, motor_sat, rotor_sat = self._motor_loop(u)
        u_box = [min(max(u_out[0], self._ft_min), self._ft_max),
                 *(min(max(v, -c), c) for v, c in zip(u_out[1:], tm, strict=True))]
        if u_box != u_out:
            motor_sat, u_out = True, u_box
        if motor_sat:
            sat_events.add("motor")
        if rotor_sat:
            sat_events.add("rotor")
        for k in sat_events:
            self._counts[k] += 1
        self._info = StepInfo(
            status="ok", step_time_s=time.perf_counter() - t0, saturated=bool(sat_events),
            extra={"saturation": sorted(sat_events), "saturation_counts": dict(self._counts),
                   "attitude_setpoint": [phi_d, theta_d, yaw_r]},
        )
        return np.array(u_out)


def _wrap(a: float) -> float:
    """:func:`~quadmpc.model.wrap_angle` on one float (the same arithmetic)."""
    w = (a + math.pi) % (2 * math.pi) - math.pi
    return math.pi if w == -math.pi else w
