"""Closed-loop simulation of a controller against a :class:`~quadmpc.vehicles.plant.Plant`.

Frame and units: the paper's NED frame (z down), SI units, state and input in the order of
:mod:`quadmpc.vehicles.model`. Inputs are absolute ``[ft, τx, τy, τz]`` [N, N·m].

The controller runs every ``dt = controller.dt`` seconds and its command is held (zero-order
hold); :meth:`Plant.advance <quadmpc.vehicles.plant.Plant.advance>` integrates the plant over each
interval with fixed-step classical RK4 at ``dt / substeps``. A fixed step keeps runs
deterministic and exactly repeatable (sweeps give identical numbers). The world
(disturbance, sensing) is a :class:`~quadmpc.world.World`; stop conditions are a
:class:`Stop`.

The run stops early, with an :class:`ExitReason`, when the state becomes non-finite, the tilt
exceeds a limit, the position leaves a bound, or pitch approaches the Euler singularity
(θ = ±90°). It never returns NaN states.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.argcheck import check_reference, real_array
from quadmpc.defaults import (
    MAX_STEPS,
    POSITION_BOUND,
    TILT_LIMIT,
    check_dt,
    check_duration,
    check_steps,
)
from quadmpc.errors import SensorLostError
from quadmpc.sim.metrics import result_metrics
from quadmpc.sim.result import ExitReason, SimResult
from quadmpc.vehicles.model import NU, NX, THETA, Quadrotor
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.world.environment import World

if TYPE_CHECKING:  # typing only: importing quadmpc.control would load scipy
    from quadmpc.constraints import Box
    from quadmpc.control.base import Controller
    from quadmpc.references.sample import Reference

__all__ = ["MAX_SAMPLES", "Stop", "simulate"]

MAX_SAMPLES = MAX_STEPS
"""Most integration steps in one run (``t_final / dt × substeps``,
:data:`quadmpc.defaults.MAX_STEPS`): the logs of a longer run would not fit in memory."""

Array = NDArray[np.float64]


_SINGULAR_PITCH = math.pi / 2 - 1e-3
"""|θ| [rad] at which the ZYX Euler-angle model is treated as singular (cos θ ≈ 1e-3)."""

_REMOVED_KEYWORDS: dict[str, str] = {
    "substeps": "plant=Plant(quadrotor, substeps=...)",
    "rotor_saturation": "plant=Plant(quadrotor, Actuators(saturation=...))",
    "motor_tau": "plant=Plant(quadrotor, Actuators(motor_tau=...))",
    "rotor_effectiveness": "plant=Plant(quadrotor, Actuators(effectiveness=...))",
    "linear": "plant=Plant(quadrotor, linear=...)",
    "disturbance": "world=World(disturbance=...)",
    "measurement": "world=World(measurement=...)",
    "seed": "world=World(seed=...)",
    "tilt_limit": "stop=Stop(tilt_limit=...)",
    "position_bound": "stop=Stop(position_bound=...)",
}
"""Keywords ``simulate`` no longer takes → what replaces each."""


@dataclass(frozen=True)
class Stop:
    """When a run ends early (besides a non-finite state and the Euler singularity).

    Parameters
    ----------
    tilt_limit : float
        Stop when ``|φ|`` or ``|θ|`` exceeds this [rad] (default 85°).
    position_bound : float
        Stop when any position coordinate exceeds this magnitude [m].
    on_sensor_lost : {"raise", "stop"}
        When the controller's step raises :class:`~quadmpc.errors.SensorLostError` (a
        measurement guard with no usable measurement left): ``"raise"`` (default) passes the
        error on; ``"stop"`` ends the run there with exit reason ``sensor_lost``, keeping
        what was flown (a Monte-Carlo campaign counts such a draw as lost).
    """

    tilt_limit: float = TILT_LIMIT
    position_bound: float = POSITION_BOUND
    on_sensor_lost: str = "raise"

    def __post_init__(self) -> None:
        if self.on_sensor_lost not in ("raise", "stop"):
            raise ValueError(f"on_sensor_lost must be 'raise' or 'stop', got "
                             f"{self.on_sensor_lost!r}")


def simulate(
    plant: Plant | Quadrotor,
    controller: Controller,
    reference: Reference,
    x0: ArrayLike,
    t_final: float,
    dt: float | None = None,
    *,
    world: World | None = None,
    stop: Stop | None = None,
    progress: Callable[[int, int], None] | None = None,
    metadata: dict[str, Any] | None = None,
    state_box: Box | None = None,
    input_box: Box | None = None,
    step_targets: ArrayLike | None = None,
    **removed: Any,
) -> SimResult:
    """Run ``controller`` against ``plant`` tracking ``reference`` from ``x0``.

    Parameters
    ----------
    plant : Plant or Quadrotor
        The vehicle (its parameters may differ from the controller's model). A bare
        :class:`~quadmpc.vehicles.model.Quadrotor` is flown as
        ``Plant(quadrotor, Actuators(motor_tau=quadrotor.params.motor_tau))``: saturating
        rotors with the parameters' motor lag, 5 RK4 substeps; build a
        :class:`~quadmpc.vehicles.plant.Plant` for anything else.
    controller : Controller
        Any object with the controller protocol; it runs every ``controller.dt`` seconds.
    reference : Reference
        Any object with ``sample(t)``.
    x0 : array_like, shape (12,)
        Initial state (NED, SI).
    t_final : float
        Duration [s] (rounded to a whole number of samples).
    dt : float, optional
        Sample time [s]; must equal ``controller.dt`` (to 1e-12 relative) and defaults to it.
    world : World, optional
        Disturbance, measurement model and its seed (default: none, perfect sensing).
    stop : Stop, optional
        Early-stop limits (default :class:`Stop`).
    progress : callable, optional
        ``progress(k, n)`` after each controller step.
    metadata : dict, optional
        Stored in the result.
    state_box, input_box : Box, optional
        Count violations of these sets in the metrics (input box in deviation form).
    step_targets : array_like, shape (3,), optional
        Constant position target for settling-time/overshoot metrics.
    **removed
        No other keyword is accepted. The keywords of the former interface raise a
        ``TypeError`` that names their replacement: ``substeps``, ``rotor_saturation``,
        ``motor_tau``, ``rotor_effectiveness`` and ``linear`` belong to the ``Plant`` (and its
        ``Actuators``); ``disturbance``, ``measurement`` and ``seed`` to the ``World``;
        ``tilt_limit`` and ``position_bound`` to the ``Stop``.

    Returns
    -------
    SimResult
        The raw signals; ``metrics`` from :func:`~quadmpc.sim.metrics.result_metrics`.

    Raises
    ------
    ValueError
        For a bad ``x0`` (shape, non-finite entries), a ``t_final`` outside
        ``(0, MAX_DURATION]`` or shorter than ``dt``, a ``dt`` outside ``[MIN_DT, MAX_DT]``
        or other than ``controller.dt``, more than :data:`MAX_SAMPLES` integration steps, an
        invalid controller command or measurement (bounds: :mod:`quadmpc.defaults`).
    TypeError
        For any keyword not listed above (a keyword of the former interface names its
        replacement), a ``plant`` that is neither a :class:`Plant` nor a ``Quadrotor``, a
        ``reference`` without ``sample`` (a per-step dict or a ``ReferenceSample``), or an
        ``x0``, ``t_final`` or ``dt`` that is not made of real numbers (strings are not read
        as numbers).
    """
    _check_objects(controller, reference)
    _refuse_keywords(removed)
    plant = _as_plant(plant)
    world = World() if world is None else world
    stop = Stop() if stop is None else stop
    x = real_array("x0", x0, (NX,))
    if abs(x[THETA]) >= _SINGULAR_PITCH:
        raise ValueError(f"x0 has pitch {x[THETA]!r} rad at or beyond the Euler-angle "
                         "singularity (|theta| must be below pi/2)")
    dt = _sample_time(dt, controller)
    t_final = check_duration(t_final, "t_final")
    n = check_steps(t_final, dt, plant.substeps, "t_final")
    rng = world.rng()
    measurement = world.measurement
    disturbance = world.forcing(n, dt, plant.substeps)
    tilt_limit, position_bound = stop.tilt_limit, stop.position_bound
    stop_on_lost = stop.on_sensor_lost == "stop"

    ts: Array = np.arange(n + 1, dtype=float) * dt
    # per-step records in lists, stacked once at the end (the same floats)
    xs: list[Array] = []
    ucmds: list[Array] = []
    uapps: list[Array] = []
    status: list[str] = []
    fallback: list[str] = []
    step_t: list[float] = []
    slack: list[float] = []
    plant.reset()
    omegas: list[Array] | None = None
    if plant.rotor_speeds is not None:
        omegas = [plant.rotor_speeds.copy()]
    observe = getattr(controller, "observe_rotor_speeds", None)
    xs.append(x)
    controller.reset()
    exit_reason = ExitReason.COMPLETED
    clipped = 0  # steps whose reference the controller clipped to its box (MPC)
    step, advance, isfinite = controller.step, plant.advance, math.isfinite
    for k in range(n):
        t = k * dt
        if measurement is not None:
            x_meas = np.asarray(measurement(t, x.copy(), rng), dtype=float)
            if x_meas.shape != (NX,):
                raise ValueError(f"measurement returned shape {x_meas.shape}; expected ({NX},)")
        else:
            x_meas = x
        if observe is not None and plant.rotor_speeds is not None:
            observe(plant.rotor_speeds.copy())
        try:
            u = np.asarray(step(t, x_meas.copy(), reference), dtype=float)
        except SensorLostError:
            if not stop_on_lost:
                raise
            exit_reason = ExitReason.SENSOR_LOST
            break
        if u.shape != (NU,) or not all(map(isfinite, u.tolist())):
            raise ValueError(
                f"controller returned an invalid command at t={t:.3f} s: {u!r} "
                "(expected 4 finite numbers)"
            )
        info = controller.info  # the step's record
        status.append(info.status)
        fallback.append(info.fallback)
        step_t.append(_step_time(info))
        slack.append(info.slack)
        clipped += bool(getattr(info, "clipped", False))
        ucmds.append(u)
        x, ua = advance(x, u, dt, t=t, disturbance=disturbance)
        uapps.append(ua)
        if omegas is not None and plant.rotor_speeds is not None:
            omegas.append(plant.rotor_speeds.copy())
        reason = _check_state(x, tilt_limit, position_bound)
        if reason is not ExitReason.NONFINITE_STATE:  # never keep a non-finite state
            xs.append(x)
        if progress is not None:
            progress(k + 1, n)
        if reason is not None:
            exit_reason = reason
            break
    # truncate on early exit
    m_keep = len(xs)
    n_u = m_keep - 1
    ts = ts[:m_keep]
    X_log = np.array(xs, dtype=float)
    Ucmd = np.array(ucmds[:n_u], dtype=float).reshape(n_u, NU)
    Uapp = np.array(uapps[:n_u], dtype=float).reshape(n_u, NU)
    status, fallback = status[:n_u], fallback[:n_u]
    step_arr = np.array(step_t[:n_u], dtype=float)
    slack_arr = np.array(slack[:n_u], dtype=float)
    omega_log = None if omegas is None else np.array(omegas[:m_keep], dtype=float)
    ref = reference.sample(ts)
    ref_pos = np.asarray(ref.position, float).reshape(-1, 3)
    ref_yaw = np.asarray(ref.yaw, float).reshape(-1)
    res = SimResult(ts, X_log, Ucmd, Uapp, ref_pos, ref_yaw, status, fallback, step_arr,
                    slack_arr, exit_reason, {}, dict(metadata or {}), omega_log)
    res.metrics = result_metrics(
        res, plant.u_hover, state_box, input_box,
        None if step_targets is None else np.asarray(step_targets, float))
    res.metrics["clipped_steps"] = clipped
    return res


def _check_objects(controller: object, reference: object) -> None:
    """The controller and reference have the protocols ``simulate`` uses."""
    missing = [m for m in ("step", "reset", "dt") if not hasattr(controller, m)]
    if missing:
        raise TypeError(f"controller must have the controller protocol (dt, reset, step, "
                        f"info), got {type(controller).__name__} without {missing}")
    check_reference(reference)


def _sample_time(dt: float | None, controller: Controller) -> float:
    c_dt = check_dt(controller.dt, "controller.dt")
    out = c_dt if dt is None else check_dt(dt)
    if not math.isclose(out, c_dt, rel_tol=1e-12, abs_tol=0.0):
        raise ValueError(f"dt ({out} s) must equal the controller's sample time "
                         f"controller.dt ({c_dt} s)")
    return out


def _refuse_keywords(removed: dict[str, Any]) -> None:
    """Raise ``TypeError`` for keywords ``simulate`` does not take, naming replacements."""
    if not removed:
        return
    named = [f"{k} (use {_REMOVED_KEYWORDS[k]})" for k in sorted(removed)
             if k in _REMOVED_KEYWORDS]
    if named:
        raise TypeError("simulate() no longer takes " + ", ".join(named))
    raise TypeError(f"simulate() got unexpected keyword arguments {sorted(removed)}")


def _as_plant(plant: Plant | Quadrotor) -> Plant:
    """The plant flown: a :class:`Plant` as given, a bare ``Quadrotor`` in the default one."""
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, Quadrotor):
        return Plant(plant, Actuators(motor_tau=plant.params.motor_tau))
    raise TypeError(f"plant must be a Plant or a Quadrotor, got {type(plant).__name__}")


def _check_state(x: Array, tilt_limit: float, position_bound: float) -> ExitReason | None:
    xl = x.tolist()
    # NaN compares false against every limit, so test finiteness first and explicitly.
    if not all(map(math.isfinite, xl)):
        return ExitReason.NONFINITE_STATE
    phi, theta, _psi, _p, _q, _r, _vx, _vy, _vz, px, py, pz = xl
    # |theta| test as well as cos: a coarse sample can step over the band around ±90°
    if abs(theta) >= _SINGULAR_PITCH or abs(math.cos(theta)) < 1e-3:
        return ExitReason.SINGULARITY
    if abs(phi) > tilt_limit or abs(theta) > tilt_limit:
        return ExitReason.TILT_LIMIT
    if abs(px) > position_bound or abs(py) > position_bound or abs(pz) > position_bound:
        return ExitReason.POSITION_BOUND
    return None




def _step_time(info: Any) -> float:
    """``info.step_time_s`` [s]; a record of an older version with only ``solve_time_s``
    fails, naming the replacement."""
    try:
        return float(info.step_time_s)
    except AttributeError:
        if hasattr(type(info), "solve_time_s") or "solve_time_s" in getattr(info, "__dict__", {}):
            raise AttributeError(
                f"the controller's info ({type(info).__name__}) has solve_time_s but no "
                "step_time_s: the step record's time is now step_time_s (the whole "
                "controller step; qp_time_s is the QP solver's)") from None
        raise
