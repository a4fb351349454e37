"""Closed-loop flights in RotorPy's ``Multirotor``, returned as the package's :class:`SimResult`.

:func:`simulate_rotorpy` flies any quadmpc controller (through
:class:`~quadmpc.integrations.rotorpy.controller.RotorPyController`) and
:func:`simulate_se3` flies RotorPy's geometric ``SE3Control`` on the same case, so the two
results are directly comparable and comparable with :func:`quadmpc.sim.simulate`'s: the same
fields, the same metrics (:func:`quadmpc.sim.metrics.compute_metrics`, plus
``rmse_steady``), states in NED.

The plant advances in steps of ``1 / plant_rate`` with RotorPy's own integrator (its
``Multirotor.step``: ``scipy.integrate.solve_ivp``, RK45 by default), motor dynamics and, with
``aero=True``, its parasitic and rotor drag. Wind is evaluated before every plant step, as
RotorPy's own ``simulate`` does. The run stops, with an :class:`~quadmpc.sim.ExitReason`, at
the first plant step whose state is non-finite (that state is dropped), tilted past
``tilt_limit``, beyond ``position_bound`` or at the Euler singularity.
"""

from __future__ import annotations

import copy
import math
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box
from quadmpc.control.base import Controller
from quadmpc.defaults import DURATION, POSITION_BOUND, TILT_LIMIT
from quadmpc.integrations.rotorpy.controller import RotorPyController
from quadmpc.integrations.rotorpy.conventions import (
    inputs_from_rotorpy,
    state_from_rotorpy,
    state_to_rotorpy,
)
from quadmpc.integrations.rotorpy.references import as_reference, as_trajectory
from quadmpc.integrations.rotorpy.safety import divergence_reason
from quadmpc.integrations.rotorpy.vehicles import (
    inputs_to_rotor_speeds,
    rotor_order,
    rotor_speeds_to_inputs,
    rotorpy_vehicle,
)
from quadmpc.references.sample import Reference
from quadmpc.sim.metrics import compute_metrics
from quadmpc.sim.result import ExitReason, SimResult
from quadmpc.vehicles.model import NX, POS, PSI, ned_to_enu

__all__ = ["resolve_vehicle", "simulate_rotorpy", "simulate_se3", "steady_rmse",
           "trimmed_state"]

Array = NDArray[np.float64]
# one policy call per plant step: (t, state) -> (control dict, quadmpc input (4,))
_Policy = Callable[[float, dict[str, Any]], tuple[dict[str, Any], Array]]

STEADY_FROM_S = 5.0
"""Start of the window of ``rmse_steady`` [s]."""


def resolve_vehicle(vehicle: str | dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """``(name, quad_params)`` for a vehicle name (:func:`~.vehicles.vehicle_names`) or a dict."""
    if isinstance(vehicle, str):
        return vehicle, rotorpy_vehicle(vehicle)
    if isinstance(vehicle, dict):
        return str(vehicle.get("name", "custom")), copy.deepcopy(vehicle)
    raise TypeError(f"vehicle must be a RotorPy vehicle name or a quad_params dict, got "
                    f"{type(vehicle).__name__}")


def trimmed_state(reference: Reference, t: float = 0.0, g: float = 9.81) -> Array:
    """The state (12,) that flies the reference at time ``t``: on it, at its velocity, tilted.

    Position, velocity and yaw ψ from the reference; roll and pitch (ZYX, at that ψ) put the
    thrust along ``g e_z − a`` (NED), the direction that produces the reference acceleration
    ``a`` (exactly, not linearized); body rates zero.
    """
    ref = as_reference(reference, "reference")
    s = ref.sample(float(t))
    a = np.asarray(s.acceleration, dtype=float)
    psi = float(s.yaw)
    zb = np.array([0.0, 0.0, g]) - a  # body z (down) must point along g e_z - a
    c, sn = math.cos(psi), math.sin(psi)
    v = np.array([c * zb[0] + sn * zb[1], -sn * zb[0] + c * zb[1], zb[2]]) / np.linalg.norm(zb)
    # Ry(θ) Rx(φ) e_z = (cos φ sin θ, −sin φ, cos φ cos θ) = Rz(−ψ) z_b
    x = np.zeros(NX)
    x[0] = -math.asin(max(-1.0, min(1.0, float(v[1]))))
    x[1] = math.atan2(float(v[0]), float(v[2]))
    x[PSI] = psi
    x[6:9] = np.asarray(s.velocity, dtype=float)
    x[POS] = np.asarray(s.position, dtype=float)
    return x


def steady_rmse(t: Array, x: Array, ref_position: Array,
                t_from: float = STEADY_FROM_S) -> dict[str, float | None]:
    """Position RMSE [m] per axis and 3-D (``xyz``) over the samples with ``t ≥ t_from``.

    ``None`` entries when no sample lies in the window (a run that ended earlier).
    """
    keep = np.asarray(t, dtype=float) >= t_from - 1e-9
    if not np.any(keep):
        return {"x": None, "y": None, "z": None, "xyz": None}
    err = np.asarray(x, dtype=float)[keep][:, POS] - np.asarray(ref_position, dtype=float)[keep]
    out: dict[str, float | None] = {a: float(v) for a, v in
                                    zip("xyz", np.sqrt(np.mean(err**2, axis=0)), strict=True)}
    out["xyz"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    return out


def _wind(wind: Any) -> Any:
    """A RotorPy wind object: ``None`` → none, 3 numbers → constant wind given in NED [m/s]."""
    from rotorpy.wind.default_winds import ConstantWind, NoWind

    if wind is None:
        return NoWind()
    if callable(getattr(wind, "update", None)):
        return wind
    w = np.asarray(wind, dtype=float).reshape(-1)
    if w.shape != (3,) or not np.all(np.isfinite(w)):
        raise ValueError(f"wind must be 3 finite numbers [m/s] (NED) or a RotorPy wind object "
                         f"with update(t, position), got {wind!r}")
    e = ned_to_enu(w)
    return ConstantWind(float(e[0]), float(e[1]), float(e[2]))


def _initial(x0: ArrayLike | None, reference: Reference, g: float) -> Array:
    if x0 is None:
        return trimmed_state(reference, 0.0, g)
    x = np.asarray(x0, dtype=float)
    if x.shape != (NX,) or not np.all(np.isfinite(x)):
        raise ValueError(f"x0 must be a finite state of shape ({NX},), got shape {x.shape}")
    return x.copy()


def _fly(policy: _Policy, *, reference: Reference, qp: dict[str, Any], x0: Array, dt: float,
         duration: float, plant_rate: float, wind: Any, aero: bool, abstraction: str,
         integrator_kwargs: dict[str, Any] | None, tilt_limit: float, position_bound: float,
         state_box: Box | None, input_box: Box | None, step_targets: ArrayLike | None,
         metadata: dict[str, Any], progress: Callable[[int, int], None] | None,
         info: Callable[[], Any] | None) -> SimResult:
    from rotorpy.vehicles.multirotor import Multirotor

    if not (math.isfinite(plant_rate) and plant_rate > 0):
        raise ValueError(f"plant_rate must be a positive rate in Hz, got {plant_rate!r}")
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive time in seconds, got {duration!r}")
    h = 1.0 / plant_rate
    sub = dt / h
    substeps = round(sub)
    if substeps < 1 or abs(sub - substeps) > 1e-6 * sub:
        raise ValueError(f"the controller's dt ({dt} s) must be a whole number of plant steps "
                         f"(1 / plant_rate = {h} s)")
    n = round(duration / dt)
    if n < 1:
        raise ValueError(f"duration ({duration} s) must be at least one sample time ({dt} s)")
    g = 9.81
    m = float(qp["mass"])
    thrust0 = m * float(np.linalg.norm(np.array([0.0, 0.0, g]) -
                                       np.asarray(reference.sample(0.0).acceleration, float)))
    wind_model = _wind(wind)
    s = state_to_rotorpy(x0, rotor_speeds=inputs_to_rotor_speeds(qp, [thrust0, 0, 0, 0]))
    s["wind"] = np.asarray(wind_model.update(0.0, s["x"]), dtype=float)
    vehicle = Multirotor(qp, initial_state=copy.deepcopy(s), control_abstraction=abstraction,
                         aero=aero, integrator_kwargs=integrator_kwargs)
    ts = np.arange(n + 1, dtype=float) * dt
    X = np.zeros((n + 1, NX))
    Ucmd, Uapp = np.zeros((n, 4)), np.zeros((n, 4))
    omega = np.zeros((n + 1, 4))
    solve_t, slack = np.zeros(n), np.zeros(n)
    clipped = 0  # steps whose reference the controller clipped to its box (MPC)
    status: list[str] = []
    fallback: list[str] = []
    X[0], omega[0] = x0, s["rotor_speeds"]
    exit_reason = ExitReason.COMPLETED
    x_now = x0.copy()
    k_done = 0
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        for k in range(n):
            for j in range(substeps):
                tj = (k * substeps + j) * h
                control, u = policy(tj, s)
                if j == 0:
                    st = info() if info is not None else None
                    Ucmd[k] = u
                    Uapp[k] = rotor_speeds_to_inputs(qp, s["rotor_speeds"])
                    status.append(getattr(st, "status", "ok"))
                    fallback.append(getattr(st, "fallback", "none"))
                    solve_t[k] = getattr(st, "step_time_s", 0.0)
                    slack[k] = getattr(st, "slack", 0.0)
                    clipped += bool(getattr(st, "clipped", False))
                s["wind"] = np.asarray(wind_model.update(tj, s["x"]), dtype=float)
                try:
                    s = vehicle.step(s, control, h)
                except ValueError:  # solve_ivp refuses a non-finite start (e.g. NaN wind)
                    s = {**s, "x": np.full(3, np.nan)}
                x_now = state_from_rotorpy(s, yaw_hint=float(x_now[PSI]))
                reason = divergence_reason(x_now, tilt_limit, position_bound)
                if reason is not None:
                    exit_reason = reason
                    break
            k_done = k + 1
            if exit_reason is not ExitReason.COMPLETED:
                if exit_reason is not ExitReason.NONFINITE_STATE:
                    ts[k + 1] = (k * substeps + j + 1) * h  # the offending plant step's time
                    X[k + 1], omega[k + 1] = x_now, s["rotor_speeds"]
                break
            X[k + 1], omega[k + 1] = x_now, s["rotor_speeds"]
            if progress is not None:
                progress(k + 1, n)
    keep = k_done + 1 if exit_reason is not ExitReason.NONFINITE_STATE else k_done
    n_u = min(k_done, keep - 1) if exit_reason is ExitReason.NONFINITE_STATE else k_done
    ts, X, omega = ts[:keep], X[:keep], omega[:keep]
    try:  # the package's rotor order where the layout maps onto it
        omega = omega[:, list(rotor_order(qp))]
        order_desc = "package"
    except ValueError:
        order_desc = "rotorpy"
    Ucmd, Uapp, solve_t, slack = Ucmd[:n_u], Uapp[:n_u], solve_t[:n_u], slack[:n_u]
    status, fallback = status[:n_u], fallback[:n_u]
    ref = reference.sample(ts)
    ref_pos = np.asarray(ref.position, dtype=float).reshape(-1, 3)
    ref_yaw = np.asarray(ref.yaw, dtype=float).reshape(-1)
    ubar = np.array([m * g, 0.0, 0.0, 0.0])
    metrics = compute_metrics(ts, X, ref_pos, Uapp[: max(len(ts) - 1, 0)], ubar, state_box,
                              input_box, None if step_targets is None
                              else np.asarray(step_targets, dtype=float))
    metrics["rmse_steady"] = steady_rmse(ts, X, ref_pos)
    metrics["exit_reason"] = exit_reason.value
    metrics["t_end"] = float(ts[-1]) if ts.size else 0.0
    us = solve_t * 1e6
    metrics["solve_time_us"] = ({"median": float(np.median(us)),
                                 "p99": float(np.percentile(us, 99)), "max": float(us.max())}
                                if us.size else {"median": 0.0, "p99": 0.0, "max": 0.0})
    metrics["fallbacks"] = int(sum(1 for f in fallback if f != "none"))
    metrics["slack_steps"] = int(np.sum(slack > 1e-9))
    metrics["steps"] = len(status)
    metrics["clipped_steps"] = clipped
    wind_desc: Any = None
    if wind is not None:
        wind_desc = (type(wind).__name__ if hasattr(wind, "update")
                     else np.asarray(wind, dtype=float).tolist())
    meta = {"plant": "rotorpy", "plant_rate_hz": plant_rate, "aero": aero,
            "control_abstraction": abstraction, "dt": dt, "duration": duration,
            "wind_ned": wind_desc, "rotor_order": order_desc}
    meta.update(metadata)
    return SimResult(ts, X, Ucmd, Uapp, ref_pos, ref_yaw, status, fallback, solve_t, slack,
                     exit_reason, metrics, meta, omega)


def simulate_rotorpy(controller: Controller, reference: Any, *,
                     vehicle: str | dict[str, Any] = "crazyflie2", duration: float = DURATION,
                     x0: ArrayLike | None = None, plant_rate: float = 100.0,
                     wind: Any = None, aero: bool = True, command: str = "ctbm",
                     integrator_kwargs: dict[str, Any] | None = None,
                     tilt_limit: float = TILT_LIMIT, position_bound: float = POSITION_BOUND,
                     state_box: Box | None = None, input_box: Box | None = None,
                     step_targets: ArrayLike | None = None,
                     metadata: dict[str, Any] | None = None,
                     progress: Callable[[int, int], None] | None = None,
                     report_rotor_speeds: bool | None = None) -> SimResult:
    """Fly a quadmpc controller in RotorPy.

    Parameters
    ----------
    controller : Controller
        Any object with the controller protocol, built for the vehicle (e.g. with
        :func:`~quadmpc.integrations.rotorpy.vehicles.params_from_rotorpy`); its ``dt`` must be
        a whole number of plant steps.
    reference : Reference or RotorPy trajectory
        What to track (NED for a Reference; a RotorPy trajectory is converted).
    vehicle : str or dict
        A RotorPy vehicle name (``"crazyflie2"``, ``"hummingbird"``, …) or ``quad_params``.
    duration : float
        [s].
    x0 : array_like, shape (12,), optional
        Initial NED state; default :func:`trimmed_state` (on the reference, in steady flight).
        The rotors start at the speeds that give the trimmed thrust.
    plant_rate : float
        RotorPy step rate [Hz] (100 Hz: RotorPy's default).
    wind : None, 3 floats or RotorPy wind object
        Constant wind [m/s] in NED, or any RotorPy wind profile (ENU, ``update(t, x)``).
    aero : bool
        RotorPy's aerodynamic drag on.
    command : {"ctbm", "motor_speeds"}
        Send collective thrust and body moments (RotorPy allocates them to the rotors) or
        rotor speeds (allocated here from the vehicle's rotor geometry).
    integrator_kwargs : dict, optional
        Passed to RotorPy's ``Multirotor`` (``solve_ivp`` options).
    tilt_limit, position_bound : float
        Stop conditions [rad], [m].
    state_box, input_box : Box, optional
        Count violations in the metrics, as :func:`quadmpc.sim.simulate`.
    step_targets : array_like, shape (3,), optional
        Constant target for settling time and overshoot.
    metadata : dict, optional
        Stored in the result (next to the plant's description).
    progress : callable, optional
        ``progress(k, n)`` after each controller step.
    report_rotor_speeds : bool, optional
        Give the controller RotorPy's rotor speeds (``observe_rotor_speeds``); default: when
        the vehicle has a motor lag (see
        :class:`~quadmpc.integrations.rotorpy.controller.RotorPyController`).

    Returns
    -------
    SimResult
        At the controller's sample times; ``u_applied`` is what the rotors delivered at each
        sample (rotor thrust only), ``rotor_speeds`` the rotor speeds [rad/s] in the
        package's rotor order (:func:`~.vehicles.rotor_order`; metadata ``rotor_order`` says
        ``"rotorpy"`` for a layout the package cannot express).
    """
    if command not in ("ctbm", "motor_speeds"):
        raise ValueError(f"command must be 'ctbm' or 'motor_speeds', got {command!r}")
    ref = as_reference(reference, "reference")
    name, qp = resolve_vehicle(vehicle)
    wrapper = RotorPyController(controller, reference, qp, tilt_limit=tilt_limit,
                                position_bound=position_bound,
                                report_rotor_speeds=report_rotor_speeds)

    def policy(t: float, s: dict[str, Any]) -> tuple[dict[str, Any], Array]:
        control = wrapper.update(t, s)
        return control, wrapper.u

    meta = {"vehicle": name, "controller": type(controller).__name__, "command": command}
    meta.update(metadata or {})
    return _fly(policy, reference=ref, qp=qp, x0=_initial(x0, ref, 9.81), dt=wrapper.dt,
                duration=duration, plant_rate=plant_rate, wind=wind, aero=aero,
                abstraction="cmd_ctbm" if command == "ctbm" else "cmd_motor_speeds",
                integrator_kwargs=integrator_kwargs, tilt_limit=tilt_limit,
                position_bound=position_bound, state_box=state_box, input_box=input_box,
                step_targets=step_targets, metadata=meta, progress=progress,
                info=lambda: wrapper.info)


def simulate_se3(reference: Any, *, vehicle: str | dict[str, Any] = "crazyflie2",
                 duration: float = DURATION, x0: ArrayLike | None = None,
                 plant_rate: float = 100.0, wind: Any = None, aero: bool = True,
                 integrator_kwargs: dict[str, Any] | None = None,
                 tilt_limit: float = TILT_LIMIT, position_bound: float = POSITION_BOUND,
                 state_box: Box | None = None, input_box: Box | None = None,
                 step_targets: ArrayLike | None = None,
                 metadata: dict[str, Any] | None = None,
                 progress: Callable[[int, int], None] | None = None) -> SimResult:
    """Fly RotorPy's ``SE3Control`` (default gains) on the case of :func:`simulate_rotorpy`.

    The SE3 controller runs at every plant step (``dt = 1 / plant_rate``), as in RotorPy's
    own ``simulate``, on the reference converted by
    :class:`~quadmpc.integrations.rotorpy.references.ToRotorPy` (a RotorPy trajectory is
    flown as it is); its thrust and moments go
    through RotorPy's allocation (``cmd_ctbm``). Parameters and result as
    :func:`simulate_rotorpy`; ``u_cmd`` holds SE3's commands in the package's convention.
    """
    from rotorpy.controllers.quadrotor_control import SE3Control

    ref = as_reference(reference, "reference")
    traj = as_trajectory(reference, "reference")
    name, qp = resolve_vehicle(vehicle)
    se3 = SE3Control(qp)
    last: dict[str, Any] = {"step_time_s": 0.0}

    class _Info:
        status = "ok"
        fallback = "none"
        slack = 0.0

        @property
        def step_time_s(self) -> float:
            return float(last["step_time_s"])

    def policy(t: float, s: dict[str, Any]) -> tuple[dict[str, Any], Array]:
        t0 = time.perf_counter()
        control: dict[str, Any] = se3.update(t, s, traj.update(t))
        last["step_time_s"] = time.perf_counter() - t0
        u = inputs_from_rotorpy(float(control["cmd_thrust"]), control["cmd_moment"])
        return control, u

    meta = {"vehicle": name, "controller": "rotorpy.SE3Control", "command": "ctbm"}
    meta.update(metadata or {})
    info = _Info()
    return _fly(policy, reference=ref, qp=qp, x0=_initial(x0, ref, 9.81), dt=1.0 / plant_rate,
                duration=duration, plant_rate=plant_rate, wind=wind, aero=aero,
                abstraction="cmd_ctbm", integrator_kwargs=integrator_kwargs,
                tilt_limit=tilt_limit, position_bound=position_bound, state_box=state_box,
                input_box=input_box, step_targets=step_targets, metadata=meta,
                progress=progress, info=lambda: info)
