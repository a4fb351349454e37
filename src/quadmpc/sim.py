"""Closed-loop simulation of a controller against the nonlinear (or linear) plant.

Frame and units: the paper's NED frame (z down), SI units, state and input in the order of
:mod:`quadmpc.model`. Inputs are absolute ``[ft, τx, τy, τz]`` [N, N·m].

The controller runs every ``dt`` seconds and its command is held (zero-order hold). Between
samples the plant is integrated with fixed-step classical RK4 at ``dt / substeps``. A fixed
step keeps runs deterministic and exactly repeatable (sweeps give bit-identical numbers);
within an interval the integrator only sees the open-loop plant under a constant input, which
RK4 at the default 0.01 s resolves to ~1e-7 (see ``docs/simulation.md``).

The run stops early, with an :class:`ExitReason`, when the state becomes non-finite, the tilt
exceeds a limit, the position leaves a bound, or pitch approaches the Euler singularity
(θ = ±90°). It never returns NaN states.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .analysis.metrics import compute_metrics
from .constraints import Box
from .control.base import Controller
from .io import to_jsonable
from .linear import linearize
from .model import NU, NX, PHI, POS, THETA, Quadrotor
from .params import QuadrotorParams
from .references import Reference

__all__ = ["ExitReason", "SimResult", "simulate"]

Array = NDArray[np.float64]
Disturbance = Callable[[float, Array], tuple[ArrayLike, ArrayLike]]
"""``disturbance(t, x) -> (force (3,) [N] inertial NED, torque (3,) [N·m] body)``."""
Measurement = Callable[[float, Array, np.random.Generator], Array]
"""``measurement(t, x, rng) -> x_measured (12,)``: what the controller sees."""


class ExitReason(StrEnum):
    """Why a simulation ended (stored by its string value in results and metrics).

    ``COMPLETED``: ran the full duration. ``NONFINITE_STATE``: the integrated state became
    NaN/inf (the offending sample is dropped). ``TILT_LIMIT``: ``|φ|`` or ``|θ|`` exceeded the
    tilt limit. ``POSITION_BOUND``: a position coordinate left ``±position_bound``.
    ``SINGULARITY``: pitch reached the Euler-angle singularity ``|cos θ| < 1e-3``.
    """

    COMPLETED = "completed"
    NONFINITE_STATE = "non_finite_state"
    TILT_LIMIT = "tilt_limit"
    POSITION_BOUND = "position_bound"
    SINGULARITY = "euler_singularity"


@dataclass
class SimResult:
    """The outcome of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (n + 1,)
        Controller sample times [s] (the last one is the final state's time).
    x : ndarray, shape (n + 1, 12)
        Plant states at those times (NED, SI).
    u_cmd : ndarray, shape (n, 4)
        Commanded absolute inputs ``[ft, τx, τy, τz]``.
    u_applied : ndarray, shape (n, 4)
        Inputs the rotors delivered (after saturation) at the start of each interval
        (with motor lag, the value at the sample instant).
    ref_position : ndarray, shape (n + 1, 3)
        Reference positions [m].
    ref_yaw : ndarray, shape (n + 1,)
        Reference yaw [rad].
    status, fallback : list of str, length n
        Controller step statuses and fallbacks (see :class:`~quadmpc.control.StepInfo`).
    solve_time_s, slack : ndarray, shape (n,)
        Per-step solver time [s] and state-constraint slack.
    exit_reason : ExitReason
    metrics : dict
        See :func:`~quadmpc.analysis.metrics.compute_metrics`, plus solver statistics.
    metadata : dict
        Free-form run description (controller, scenario, params, seed...).
    rotor_speeds : ndarray, shape (n + 1, 4) or None
        Rotor speeds [rad/s] when the motor-lag model is on.
    """

    t: Array
    x: Array
    u_cmd: Array
    u_applied: Array
    ref_position: Array
    ref_yaw: Array
    status: list[str]
    fallback: list[str]
    solve_time_s: Array
    slack: Array
    exit_reason: ExitReason
    metrics: dict[str, Any] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    rotor_speeds: Array | None = None

    @property
    def u(self) -> Array:
        """The inputs the plant received, ``u_applied`` (n, 4) (design §5 name)."""
        return self.u_applied

    @property
    def ref(self) -> Array:
        """Reference positions ``ref_position`` (n + 1, 3) [m] (design §5 name)."""
        return self.ref_position

    def rmse(self) -> dict[str, float]:
        """Per-axis position RMSE ``{"x", "y", "z", "xyz"}`` [m]."""
        return dict(self.metrics["rmse"])

    # ------------------------------------------------------------------ I/O
    def save(self, directory: str | Path) -> Path:
        """Write ``trajectory.csv`` (the series) and ``result.json`` (metadata, metrics).

        Returns
        -------
        Path
            The directory.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        n = self.u_cmd.shape[0]
        pad = np.full((1, NU), np.nan)
        cols = {"t": self.t[:, None], "x": self.x,
                "u_cmd": np.vstack([self.u_cmd, pad]),
                "u_applied": np.vstack([self.u_applied, pad]),
                "ref_position": self.ref_position, "ref_yaw": self.ref_yaw[:, None],
                "solve_time_s": np.append(self.solve_time_s, np.nan)[:, None],
                "slack": np.append(self.slack, np.nan)[:, None]}
        from .model import INPUT_NAMES, STATE_NAMES
        header = (["t"] + list(STATE_NAMES) + [f"cmd_{n_}" for n_ in INPUT_NAMES]
                  + [f"applied_{n_}" for n_ in INPUT_NAMES] + ["ref_x", "ref_y", "ref_z", "ref_yaw",
                                                                "solve_time_s", "slack"])
        table = np.hstack(list(cols.values()))
        if self.rotor_speeds is not None:
            table = np.hstack([table, self.rotor_speeds])
            header += [f"omega_{i + 1}" for i in range(4)]
        np.savetxt(d / "trajectory.csv", table, delimiter=",", header=",".join(header),
                   comments="", fmt="%.10g")
        meta = {"exit_reason": self.exit_reason.value, "metrics": self.metrics,
                "metadata": self.metadata, "status": self.status[:n], "fallback": self.fallback}
        (d / "result.json").write_text(json.dumps(to_jsonable(meta), indent=2))
        return d

    @classmethod
    def load(cls, directory: str | Path) -> SimResult:
        """Read a result written by :meth:`save`."""
        d = Path(directory)
        meta = json.loads((d / "result.json").read_text())
        table = np.loadtxt(d / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
        t = table[:, 0]
        x = table[:, 1:13]
        u_cmd = table[:-1, 13:17]
        u_app = table[:-1, 17:21]
        ref_pos = table[:, 21:24]
        ref_yaw = table[:, 24]
        st = table[:-1, 25]
        sl = table[:-1, 26]
        rot = table[:, 27:31] if table.shape[1] >= 31 else None
        return cls(t, x, u_cmd, u_app, ref_pos, ref_yaw, list(meta["status"]),
                   list(meta["fallback"]), st, sl, ExitReason(meta["exit_reason"]),
                   meta["metrics"], meta["metadata"], rot)


def simulate(
    plant: Quadrotor,
    controller: Controller,
    reference: Reference,
    x0: ArrayLike,
    t_final: float,
    dt: float | None = None,
    *,
    substeps: int = 5,
    rotor_saturation: bool = True,
    motor_tau: float | None = None,
    rotor_effectiveness: ArrayLike | None = None,
    linear: bool = False,
    disturbance: Disturbance | None = None,
    measurement: Measurement | None = None,
    seed: int | np.random.Generator | None = None,
    tilt_limit: float = math.radians(85.0),
    position_bound: float = 1e3,
    state_box: Box | None = None,
    input_box: Box | None = None,
    step_targets: ArrayLike | None = None,
    metadata: dict[str, Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimResult:
    """Run ``controller`` against ``plant`` tracking ``reference`` from ``x0``.

    Parameters
    ----------
    plant : Quadrotor
        The nonlinear plant (its parameters may differ from the controller's model).
    controller : Controller
        Any object with the controller protocol.
    reference : Reference
        Any object with ``sample(t)``.
    x0 : array_like, shape (12,)
        Initial state (NED, SI).
    t_final : float
        Duration [s].
    dt : float, optional
        Controller sample time [s]; default ``controller.dt``.
    substeps : int
        RK4 steps per controller interval (integration step ``dt / substeps``).
    rotor_saturation : bool
        Saturate commands through the rotors (``0 ≤ ω ≤ ω_max``).
    motor_tau : float, optional
        First-order rotor-speed lag [s]; default ``plant.params.motor_tau``.
    rotor_effectiveness : array_like, shape (4,), optional
        Fraction in (0, 1] of its thrust ``b ω²`` and reaction torque ``d ω²`` each rotor
        delivers (a weak motor, :class:`quadmpc.disturbances.WeakMotor`); the allocation
        ``M⁻¹`` does not know. Default: all 1.
    linear : bool
        Integrate the continuous hover linearization instead of the nonlinear model.
    disturbance : callable, optional
        ``(t, x) -> (force (3,) [N] inertial, torque (3,) [N·m] body)``.
    measurement : callable, optional
        ``(t, x, rng) -> x_meas`` (e.g. sensor noise); the controller sees ``x_meas``.
    seed : int or numpy.random.Generator, optional
        Source of randomness for ``measurement``; explicit for reproducibility.
    tilt_limit : float
        Stop when ``|φ|`` or ``|θ|`` exceeds this [rad] (default 85°).
    position_bound : float
        Stop when any position coordinate exceeds this magnitude [m].
    state_box, input_box : Box, optional
        Count violations of these sets in the metrics (input box in deviation form).
    step_targets : array_like, shape (3,), optional
        Constant position target for settling-time/overshoot metrics.
    metadata : dict, optional
        Stored in the result.
    progress : callable, optional
        ``progress(k, n)`` after each controller step.

    Returns
    -------
    SimResult
    """
    x = np.asarray(x0, dtype=float).copy()
    if x.shape != (NX,):
        raise ValueError(f"x0 has shape {x.shape} but should be ({NX},)")
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 must be finite")
    if abs(x[THETA]) >= _SINGULAR_PITCH:
        raise ValueError(f"x0 has pitch {x[THETA]!r} rad at or beyond the Euler-angle "
                         "singularity (|theta| must be below pi/2)")
    dt = float(controller.dt if dt is None else dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive sample time in seconds, got {dt!r}")
    if not (math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive duration in seconds, got {t_final!r}")
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    substeps = int(substeps)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    prm = plant.params
    tau = prm.motor_tau if motor_tau is None else motor_tau
    if tau is not None and not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"motor_tau must be a positive time constant in seconds, got {tau!r}")
    n = round(t_final / dt)
    if n < 1:
        raise ValueError(f"t_final ({t_final} s) must be at least one sample time dt ({dt} s)")
    h = dt / substeps
    M = plant.mixing
    Minv = plant.mixing_inverse
    M_act = M  # what the rotors deliver: M diag(effectiveness)
    if rotor_effectiveness is not None:
        eff = np.asarray(rotor_effectiveness, dtype=float)
        if eff.shape != (NU,) or not np.all(np.isfinite(eff)) or np.any(eff <= 0) \
                or np.any(eff > 1):
            raise ValueError("rotor_effectiveness must be 4 numbers in (0, 1], got "
                             f"{rotor_effectiveness!r}")
        M_act = M * eff[None, :]
    w_max = prm.omega_max**2
    ubar = plant.hover_input()
    I_diag = np.array([prm.Ix, prm.Iy, prm.Iz])
    rhs: Callable[[Array, Array], Array]
    if linear:
        lin = linearize(prm)
        A_c, B_c = lin.A, lin.B

        def rhs_linear(xs: Array, us: Array) -> Array:
            # deviation model around hover at the origin: ẋ = A x + B (u − ū)
            return A_c @ xs + B_c @ (us - ubar)

        rhs = rhs_linear
    else:
        rhs = plant.f
    # scalar fast path: the same arithmetic as Quadrotor.f + _rk4 on Python floats (math
    # module), ~10x faster than numpy on 12-vectors; used unless the plant overrides f
    fast = None if linear or type(plant).f is not Quadrotor.f else _FastRK4(
        prm, h, substeps, disturbance)

    def full_rhs(t: float, xs: Array, us: Array) -> Array:
        dx = rhs(xs, us)
        if disturbance is not None:
            F, T = disturbance(t, xs)
            dx[6:9] += np.asarray(F, float) / prm.m
            dx[3:6] += np.asarray(T, float) / I_diag
        return dx

    ts: Array = np.arange(n + 1, dtype=float) * dt
    X_log = np.zeros((n + 1, NX))
    Ucmd = np.zeros((n, NU))
    Uapp = np.zeros((n, NU))
    status: list[str] = []
    fallback: list[str] = []
    solve_t = np.zeros(n)
    slack = np.zeros(n)
    omega = None
    omega_log = None
    if tau is not None:
        omega = np.full(4, prm.hover_rotor_speed)  # rotors start at hover speed
        omega_log = np.zeros((n + 1, 4))
        omega_log[0] = omega
    observe = getattr(controller, "observe_rotor_speeds", None)
    X_log[0] = x
    controller.reset()
    exit_reason = ExitReason.COMPLETED
    k_done = 0
    for k in range(n):
        t = k * dt
        if measurement is not None:
            x_meas = np.asarray(measurement(t, x.copy(), rng), dtype=float)
            if x_meas.shape != (NX,):
                raise ValueError(f"measurement returned shape {x_meas.shape}; expected ({NX},)")
        else:
            x_meas = x
        if observe is not None and omega is not None:
            observe(omega.copy())
        u = np.asarray(controller.step(t, x_meas.copy(), reference), dtype=float)
        if u.shape != (NU,) or not np.all(np.isfinite(u)):
            raise ValueError(
                f"controller returned an invalid command at t={t:.3f} s: {u!r} "
                "(expected 4 finite numbers)"
            )
        info = controller.info
        status.append(info.status)
        fallback.append(info.fallback)
        solve_t[k] = info.solve_time_s
        slack[k] = info.slack
        Ucmd[k] = u
        if omega is not None and tau is not None:
            w_cmd = Minv @ u
            if rotor_saturation:
                w_cmd = np.clip(w_cmd, 0.0, w_max)
            om_cmd = np.sqrt(np.maximum(w_cmd, 0.0))
            Uapp[k] = M_act @ (omega**2)
            if fast is not None:
                x, omega = fast.advance_motor(t, x, omega, om_cmd, tau, M_act)
            else:
                for _ in range(substeps):
                    x, omega = _rk4_motor(full_rhs, t, x, omega, om_cmd, h, tau, M_act)
                    t += h
            if omega_log is not None:
                omega_log[k + 1] = omega
        else:
            if rotor_saturation:
                ua = M_act @ np.clip(Minv @ u, 0.0, w_max)
            else:
                ua = u if M_act is M else M_act @ (Minv @ u)
            Uapp[k] = ua
            if fast is not None:
                x = fast.advance(t, x, ua)
            else:
                for _ in range(substeps):
                    x = _rk4(full_rhs, t, x, ua, h)
                    t += h
        k_done = k + 1
        X_log[k + 1] = x if np.all(np.isfinite(x)) else np.nan
        reason = _check_state(x, tilt_limit, position_bound)
        if progress is not None:
            progress(k + 1, n)
        if reason is not None:
            exit_reason = reason
            break
    # truncate on early exit; never keep a non-finite state
    m_keep = k_done + 1
    if exit_reason == ExitReason.NONFINITE_STATE:
        m_keep = k_done  # drop the non-finite sample
    ts, X_log = ts[:m_keep], X_log[:m_keep]
    n_u = max(m_keep - 1, 0) if exit_reason == ExitReason.NONFINITE_STATE else k_done
    Ucmd, Uapp = Ucmd[:n_u], Uapp[:n_u]
    status, fallback = status[:n_u], fallback[:n_u]
    solve_t, slack = solve_t[:n_u], slack[:n_u]
    if omega_log is not None:
        omega_log = omega_log[:m_keep]
    ref = reference.sample(ts)
    ref_pos = np.asarray(ref.position, float).reshape(-1, 3)
    ref_yaw = np.asarray(ref.yaw, float).reshape(-1)
    metrics = compute_metrics(
        ts, X_log, ref_pos, Uapp[: max(len(ts) - 1, 0)], ubar, state_box, input_box,
        None if step_targets is None else np.asarray(step_targets, float),
    )
    metrics["exit_reason"] = exit_reason.value
    metrics["t_end"] = float(ts[-1]) if ts.size else 0.0
    metrics["solve_time_us"] = _solve_stats(solve_t)
    metrics["fallbacks"] = int(sum(1 for f in fallback if f != "none"))
    metrics["slack_steps"] = int(np.sum(slack > 1e-9))
    metrics["steps"] = len(status)
    return SimResult(ts, X_log, Ucmd, Uapp, ref_pos, ref_yaw, status, fallback, solve_t, slack,
                     exit_reason, metrics, dict(metadata or {}), omega_log)


def _solve_stats(solve_t: Array) -> dict[str, float]:
    if solve_t.size == 0:
        return {"median": 0.0, "p99": 0.0, "max": 0.0}
    us = solve_t * 1e6
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)),
            "max": float(us.max())}


def _rk4(fn: Callable[[float, Array, Array], Array], t: float, x: Array, u: Array,
         h: float) -> Array:
    k1 = fn(t, x, u)
    k2 = fn(t + h / 2, x + h / 2 * k1, u)
    k3 = fn(t + h / 2, x + h / 2 * k2, u)
    k4 = fn(t + h, x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _rk4_motor(fn: Callable[[float, Array, Array], Array], t: float, x: Array, om: Array,
               om_cmd: Array, h: float, tau: float, M: Array) -> tuple[Array, Array]:
    """RK4 on the joint state (x, ω) with ω̇ = (ω_cmd − ω)/τ and u = M ω²."""

    def g(tt: float, xs: Array, o: Array) -> tuple[Array, Array]:
        return fn(tt, xs, M @ (o * o)), (om_cmd - o) / tau

    k1x, k1o = g(t, x, om)
    k2x, k2o = g(t + h / 2, x + h / 2 * k1x, om + h / 2 * k1o)
    k3x, k3o = g(t + h / 2, x + h / 2 * k2x, om + h / 2 * k2o)
    k4x, k4o = g(t + h, x + h * k3x, om + h * k3o)
    return (x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x),
            om + h / 6 * (k1o + 2 * k2o + 2 * k3o + k4o))


_SINGULAR_PITCH = math.pi / 2 - 1e-3
"""|θ| [rad] at which the ZYX Euler-angle model is treated as singular (cos θ ≈ 1e-3)."""


class _FastRK4:
    """Classical RK4 over one controller interval on Python floats.

    Evaluates exactly the expressions of :meth:`Quadrotor.f` (eqs 3–6), the disturbance
    terms and the RK4 stages of :func:`_rk4` / :func:`_rk4_motor` in the same order, with
    ``math`` instead of numpy, so results agree with the array path to rounding (bit for bit
    where ``math`` and numpy round their sines alike). The per-call overhead of numpy on
    12-element vectors is what this avoids.

    Parameters
    ----------
    prm : QuadrotorParams
    h : float
        Integration step [s].
    substeps : int
        RK4 steps per :meth:`advance`.
    disturbance : callable or None
        As :func:`simulate`; called with a numpy copy of the stage state.
    """

    def __init__(self, prm: QuadrotorParams, h: float, substeps: int,
                 disturbance: Disturbance | None) -> None:
        self.h = h
        self.substeps = substeps
        Ix, Iy, Iz, m, g = prm.Ix, prm.Iy, prm.Iz, prm.m, prm.g
        cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
        cos, sin, tan = math.cos, math.sin, math.tan

        def f(t: float, x: list[float], ft: float, tx: float, ty: float,
              tz: float) -> list[float]:
            phi, theta, psi, p, q, r, vx, vy, vz = x[0], x[1], x[2], x[3], x[4], x[5], \
                x[6], x[7], x[8]
            cf, sf = cos(phi), sin(phi)
            ct, st, tt = cos(theta), sin(theta), tan(theta)
            cp, sp = cos(psi), sin(psi)
            a = ft / m
            dx = [p + r * cf * tt + q * sf * tt, q * cf - r * sf, r * cf / ct + q * sf / ct,
                  cx * r * q + tx / Ix, cy * p * r + ty / Iy, cz * p * q + tz / Iz,
                  -a * (sf * sp + cf * cp * st), -a * (cf * sp * st - cp * sf),
                  g - a * (ct * cf), vx, vy, vz]
            if disturbance is not None:
                F, T = disturbance(t, np.array(x))
                Fa = np.asarray(F, float).reshape(-1).tolist()
                Ta = np.asarray(T, float).reshape(-1).tolist()
                dx[6] += Fa[0] / m
                dx[7] += Fa[1] / m
                dx[8] += Fa[2] / m
                dx[3] += Ta[0] / Ix
                dx[4] += Ta[1] / Iy
                dx[5] += Ta[2] / Iz
            return dx

        self.f = f
        self.disturbance = disturbance

        def d9(phi: float, theta: float, psi: float, p: float, q: float, r: float, ft: float,
               tx: float, ty: float, tz: float) -> tuple[float, ...]:
            # f's first nine components (the last three are the velocities themselves)
            cf, sf = cos(phi), sin(phi)
            ct, st, tt = cos(theta), sin(theta), tan(theta)
            cp, sp = cos(psi), sin(psi)
            a = ft / m
            return (p + r * cf * tt + q * sf * tt, q * cf - r * sf, r * cf / ct + q * sf / ct,
                    cx * r * q + tx / Ix, cy * p * r + ty / Iy, cz * p * q + tz / Iz,
                    -a * (sf * sp + cf * cp * st), -a * (cf * sp * st - cp * sf),
                    g - a * (ct * cf))

        self.d9 = d9

    def advance(self, t: float, x: Array, u: Array) -> Array:
        """State (12,) after ``substeps`` RK4 steps from ``x`` under the held input ``u``."""
        if self.disturbance is not None:
            return self._advance_lists(t, x, u)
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
        return np.array([phi, th, psi, p, q, r, vx, vy, vz, px, py, pz])

    def _advance_lists(self, t: float, x: Array, u: Array) -> Array:
        """:meth:`advance` through :attr:`f` (the general form, with the disturbance)."""
        f, h = self.f, self.h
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
                      M: Array) -> tuple[Array, Array]:
        """Like :meth:`advance` on the joint state ``(x, ω)`` with ``ω̇ = (ω_cmd − ω)/τ`` and
        ``u = M ω²`` (see :func:`_rk4_motor`)."""
        f, h = self.f, self.h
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


def _check_state(x: Array, tilt_limit: float, position_bound: float) -> ExitReason | None:
    # NaN compares false against every limit, so test finiteness first and explicitly.
    if not np.all(np.isfinite(x)):
        return ExitReason.NONFINITE_STATE
    # |theta| test as well as cos: a coarse sample can step over the band around ±90°
    if abs(x[THETA]) >= _SINGULAR_PITCH or abs(math.cos(x[THETA])) < 1e-3:
        return ExitReason.SINGULARITY
    if abs(x[PHI]) > tilt_limit or abs(x[THETA]) > tilt_limit:
        return ExitReason.TILT_LIMIT
    if np.any(np.abs(x[POS]) > position_bound):
        return ExitReason.POSITION_BOUND
    return None


