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
from ..model import FT, NU, PHI, POS, PSI, THETA, VEL, Quadrotor, wrap_angle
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
        self._inertia = np.array([prm.Ix, prm.Iy, prm.Iz])
        s = self.settings
        self._ft_min = max(0.0, prm.hover_thrust - s.thrust_delta_max)
        self._ft_max = min(prm.hover_thrust + s.thrust_delta_max, 4 * prm.b * prm.omega_max**2)
        self._tau_max = np.asarray(s.torque_max, float)
        self._beta = _filter_coefficient(s.derivative_filter, self.dt)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Clear integrators, derivative filters, rotor-speed reports and counters."""
        self._int_pos = np.zeros(3)   # ∫ position error dt [m·s]
        self._int_ang = np.zeros(3)   # ∫ angle error dt [rad·s]
        self._int_mot = np.zeros(4)   # ∫ rotor-speed error dt [rad]
        self._d_pos: Array | None = None   # filtered velocity error [m/s]
        self._d_ang: Array | None = None   # filtered body rates [rad/s]
        self._omega: Array | None = None   # rotor speeds reported for the coming step
        self._counts = dict.fromkeys(SATURATION_KINDS, 0)
        self._info = StepInfo()

    @property
    def info(self) -> StepInfo:
        """Info of the last step."""
        return self._info

    @property
    def integrators(self) -> dict[str, Array]:
        """Copies of the integrator states: position [m·s], angle [rad·s], motor [rad]."""
        return {"position": self._int_pos.copy(), "angle": self._int_ang.copy(),
                "motor": self._int_mot.copy()}

    def _yaw_priority(self, u: Array) -> bool:
        """Give the yaw torque the lowest priority in the rotor allocation (in place).

        The yaw torque comes from small drag differences (at most ``2 d ω_max²``), so a large
        yaw error would otherwise push rotors into their limits and the rotor saturation
        would take roll/pitch authority away. Here ``τz`` is clipped to the interval that
        keeps every rotor in ``[0, ω_max²]`` given the thrust and roll/pitch torques (when
        those alone are feasible), as flight stacks do. Returns True if ``τz`` was reduced.
        """
        w0 = self._Minv[:, :3] @ u[:3]
        c = self._Minv[:, 3]
        w_max2 = self.params.omega_max**2
        if np.any(w0 < 0.0) or np.any(w0 > w_max2):
            return False  # thrust/roll/pitch already saturate: leave it to the rotor limits
        lo_i = np.where(c > 0, -w0 / c, (w_max2 - w0) / c)
        hi_i = np.where(c > 0, (w_max2 - w0) / c, -w0 / c)
        lo, hi = float(lo_i.max()), float(hi_i.min())
        tz = min(max(float(u[3]), lo), hi)
        if tz != u[3]:
            u[3] = tz
            return True
        return False

    def observe_rotor_speeds(self, omega: Array) -> None:
        """Receive the measured rotor speeds ω (4,) [rad/s] for the next :meth:`step`.

        The simulator calls this before each step only when its motor-lag model is on; the
        motor loop runs in the step that follows a report and passes through otherwise.
        """
        w = np.asarray(omega, dtype=float)
        if w.shape != (4,) or not np.all(np.isfinite(w)):
            raise ValueError(f"rotor speeds must be 4 finite numbers [rad/s], got {omega!r}")
        self._omega = w.copy()

    # ---------------------------------------------------------------- helpers
    def _lowpass(self, prev: Array | None, new: Array) -> Array:
        return new.copy() if prev is None else prev + self._beta * (new - prev)

    def _integrate(self, integ: Array, err: Array, ki: Array, excess: Array, limit: float,
                   ) -> Array:
        """Conditional integration: skip axes whose output is saturated in the error's direction.

        ``excess`` = unsaturated − saturated output (0 where not saturated). Also bounds the
        contribution ``|KI ∫e|`` by ``limit``.
        """
        new = integ + self.dt * err
        if self.settings.anti_windup == "clamping":
            winding = (np.abs(excess) > 1e-12) & (excess * err > 0)
            new = np.where(winding, integ, new)
        if math.isfinite(limit):
            safe = np.where(ki > 0, ki, 1.0)
            cap = np.where(ki > 0, limit / safe, np.inf)
            new = np.clip(new, -cap, cap)
        return new

    # ------------------------------------------------------------------ loops
    def _position_loop(self, x: Array, pos_r: Array, vel_r: Array, acc_r: Array,
                       ) -> tuple[Array, Array]:
        """Desired acceleration (unsaturated) and the position error, both (3,) NED."""
        g = self.settings.position
        e = pos_r - x[POS]
        self._d_pos = self._lowpass(self._d_pos, vel_r - x[VEL])
        a = g.kp * e + g.ki * self._int_pos + g.kd * self._d_pos
        if self.settings.feedforward:
            a = a + acc_r
        return a, e

    def _thrust_vector(self, x: Array, a: Array, yaw: float,
                       ) -> tuple[float, float, float, Array, set[str]]:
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
            a_dem = np.array([cpsi * a_fwd - spsi * a_right, spsi * a_fwd + cpsi * a_right,
                              g - ft / m])
            return ft, phi_d, theta_d, a_dem, sat
        # exact thrust-vector inversion
        f = m * (np.array([0.0, 0.0, g]) - a)       # force the rotors must give (NED)
        fz_min = max(0.1 * m * g, self._ft_min)
        if f[2] < fz_min:
            f[2] = fz_min
            sat.add("thrust")
        fh = math.hypot(f[0], f[1])
        fh_max = f[2] * math.tan(s.tilt_max)
        if fh > fh_max:
            f[:2] *= fh_max / fh
            sat.add("tilt")
        norm = float(np.linalg.norm(f))
        if norm > self._ft_max:
            f *= self._ft_max / norm
            norm = self._ft_max
            sat.add("thrust")
        # desired body z axis (thrust direction) in the yaw frame: [cφ sθ, −sφ, cφ cθ]
        bx = (cpsi * f[0] + spsi * f[1]) / norm
        by = (-spsi * f[0] + cpsi * f[1]) / norm
        bz = f[2] / norm
        phi_d = math.asin(max(-1.0, min(1.0, -by)))
        theta_d = math.atan2(bx, bz)
        # thrust: projection of f on the current body thrust axis R e3
        phi, theta, psi = x[PHI], x[THETA], x[PSI]
        b3 = np.array([
            math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
            math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
            math.cos(phi) * math.cos(theta)])
        ft = float(f @ b3)
        if ft < self._ft_min:
            ft = self._ft_min
        a_dem = np.array([0.0, 0.0, g]) - f / m
        return ft, phi_d, theta_d, a_dem, sat

    def _attitude_loop(self, x: Array, eta_d: Array, yaw_rate_ff: float,
                       ) -> tuple[Array, Array, Array]:
        """Torques (unsaturated) (3,), angle error (3,), and ∂τ/∂(∫e) sign helper (3,)."""
        s = self.settings
        g = s.angle
        phi, theta = x[PHI], x[THETA]
        e = eta_d - x[PHI:PSI + 1]
        e[2] = float(wrap_angle(e[2]))
        self._d_ang = self._lowpass(self._d_ang, x[3:6])
        w = self._d_ang
        cf, sf = math.cos(phi), math.sin(phi)
        ct, st = math.cos(theta), math.sin(theta)
        # body rates from Euler rates: inverse of eq. 2's T
        Tinv = np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
        if s.angle_form == "cascade":
            eta_rate_sp = g.kp * e + g.ki * self._int_ang
            if s.feedforward:
                eta_rate_sp[2] += yaw_rate_ff
            alpha = g.kd * (Tinv @ eta_rate_sp - w)
            gain_i = g.kd * g.ki  # torque grows with the integral through KD·KI
        else:
            alpha = Tinv @ (g.kp * e + g.ki * self._int_ang) - g.kd * w
            gain_i = g.ki
        return self._inertia * alpha, e, gain_i

    def _motor_loop(self, u: Array) -> tuple[Array, bool, bool]:
        """Rotor-speed PI: returns (u to send, motor-loop saturated, rotor-limit saturated)."""
        prm = self.params
        w2 = self._Minv @ u
        w_max2 = prm.omega_max**2
        rotor_sat = bool(np.any(w2 < -1e-9) or np.any(w2 > w_max2 * (1 + 1e-12)))
        if self._omega is None:
            return u, False, rotor_sat
        gm = self.settings.motor
        om_d = np.sqrt(np.clip(w2, 0.0, w_max2))
        err = om_d - self._omega
        cmd = om_d + gm.kp * err + gm.ki * self._int_mot
        cmd_sat = np.clip(cmd, 0.0, prm.omega_max)
        motor_sat = bool(np.any(cmd_sat != cmd))
        self._int_mot = self._integrate(self._int_mot, err, gm.ki, cmd - cmd_sat,
                                        self.settings.integrator_limit[2])
        self._omega = None
        return self._M @ (cmd_sat**2), motor_sat, rotor_sat

    # ------------------------------------------------------------------- step
    def step(self, t: float, x: Array, reference: Reference) -> Array:
        """Absolute input ``u = [ft, τx, τy, τz]`` (4,) for state ``x`` (12,) at time ``t`` [s].

        Raises
        ------
        ValueError
            Non-finite time, state or reference.
        """
        t0 = time.perf_counter()
        xa = check_step_args(t, x)
        smp = reference.sample(t)
        pos_r = np.asarray(smp.position, float).reshape(3)
        vel_r = np.asarray(smp.velocity, float).reshape(3)
        acc_r = np.asarray(smp.acceleration, float).reshape(3)
        yaw_r = float(np.asarray(smp.yaw))
        yaw_rate_r = float(np.asarray(smp.yaw_rate))
        if not (np.all(np.isfinite(pos_r)) and np.all(np.isfinite(vel_r))
                and np.all(np.isfinite(acc_r)) and math.isfinite(yaw_r)):
            raise ValueError(f"reference at t={t} is not finite")
        big = max(float(np.max(np.abs(v))) for v in (pos_r, vel_r, acc_r))
        if big > MAX_REFERENCE:
            raise ValueError(f"reference at t={t} has an entry of magnitude {big:.3g}; at most "
                             f"{MAX_REFERENCE:g} (m, m/s, m/s²) is accepted")
        s = self.settings
        sat_events: set[str] = set()

        # 1. position loop → desired acceleration
        a, e_pos = self._position_loop(xa, pos_r, vel_r, acc_r)
        # 2. thrust vector → ft, roll/pitch set points
        ft, phi_d, theta_d, a_dem, sat = self._thrust_vector(xa, a, yaw_r)
        sat_events |= sat
        self._int_pos = self._integrate(self._int_pos, e_pos, s.position.ki, a - a_dem,
                                        s.integrator_limit[0])
        # 3. attitude loop → torques
        tau, e_ang, gain_i = self._attitude_loop(xa, np.array([phi_d, theta_d, yaw_r]),
                                                 yaw_rate_r)
        tau_sat = np.clip(tau, -self._tau_max, self._tau_max)
        if np.any(tau_sat != tau):
            sat_events.add("torque")
        excess = np.where(gain_i > 0, tau - tau_sat, 0.0)
        self._int_ang = self._integrate(self._int_ang, e_ang, s.angle.ki, excess,
                                        s.integrator_limit[1])
        u = np.empty(NU)
        u[FT] = ft
        u[1:] = tau_sat
        if self._yaw_priority(u):
            sat_events.add("rotor")
        # 4. motor loop (or pass-through), its output kept inside the input box
        u_out, motor_sat, rotor_sat = self._motor_loop(u)
        u_box = np.concatenate(([min(max(u_out[FT], self._ft_min), self._ft_max)],
                                np.clip(u_out[1:], -self._tau_max, self._tau_max)))
        if np.any(u_box != u_out):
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
        return u_out
