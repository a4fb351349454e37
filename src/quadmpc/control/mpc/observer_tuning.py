"""Default tuning of the force/torque bias observer, scaled with the vehicle.

:func:`vehicle_tuning` gives every noise level of :class:`~quadmpc.control.mpc.observer.
BiasObserver` from the vehicle and the sample time, so that a 30 g and a 1 kg vehicle get
disturbance estimates that settle in the same time:

* **measurement noise** (12 states): a position sensor of standard deviation
  ``position_std`` (default 0.01 m) and, in the same proportion, 0.02 m/s on velocities,
  0.2° on angles and 0.01 rad/s on rates (at 0.01 m);
* **disturbance scales**: a force ``a_s = 0.25 g`` [m/s²] per world axis (wind drag, a mass
  error, lost thrust), and a torque bias per body axis of one rotor's hover thrust at its
  moment arm, ``α_s = (m g / 4) · arm / I`` [rad/s²] (roll, pitch), and one rotor's hover
  reaction torque ``(d / b) (m g / 4) / I_z`` for yaw — the size of a failing rotor;
* **random walks**: the force and torque estimates are random walks whose increments per
  sample have standard deviation ``a_s √(Ts / T_f)`` and ``α_s √(Ts / T_τ)``: the filter
  expects a change of the whole scale within ``T_f`` (default 0.5 s) and ``T_τ`` (0.25 s);
* **process noise** on the state (what the disturbances do not explain): a fraction
  ``state_fraction`` (default 0.1) of the measurement noise per sample.

Per-state settings are plain arrays on :class:`ObserverTuning`; ``dataclasses.replace``
changes any of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.vehicles.model import NX
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["ObserverTuning", "sensor_std", "vehicle_tuning"]

Array = NDArray[np.float64]

FORCE_SCALE_G = 0.25
"""Force disturbance scale as a fraction of g."""


GATE_FLOOR = np.repeat([0.2, 2.0, 1.0, 0.5], 3)
"""Default innovation-gate floor per state (angles [rad], rates [rad/s], velocities [m/s],
positions [m])."""


def _vec(v: ArrayLike, n: int, name: str, allow_zero: bool = False) -> Array:
    if isinstance(v, bool):
        raise TypeError(f"{name} must be a number or {n} numbers, got {v!r}")
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a number or {n} numbers, got {v!r}") from exc
    if a.ndim == 0:
        a = np.full(n, float(a))
    ok = a.shape == (n,) and bool(np.all(np.isfinite(a))) and bool(
        np.all(a >= 0) if allow_zero else np.all(a > 0))
    if not ok:
        what = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be a {what} finite number or {n} of them, got {v!r}")
    return a


def sensor_std(position_std: float = 0.01) -> Array:
    """Measurement standard deviations (12,) of a sensor with position noise
    ``position_std`` [m]: angles 0.2°, rates 0.01 rad/s, velocities 0.02 m/s and positions
    0.01 m, all scaled by ``position_std / 0.01``."""
    k = float(position_std) / 0.01
    if not (math.isfinite(k) and k > 0):
        raise ValueError(f"position_std must be a positive number of metres, got {position_std!r}")
    return np.repeat([math.radians(0.2) * k, 0.01 * k, 0.02 * k, 0.01 * k], 3)


@dataclass(frozen=True)
class ObserverTuning:
    """Noise levels of :class:`~quadmpc.control.mpc.observer.BiasObserver` (all per sample).

    Parameters
    ----------
    measurement_std : array_like, shape (12,)
        Measurement noise std per state [rad, rad/s, m/s, m] (eq. 9 order).
    state_std : array_like, shape (12,)
        Process-noise std per state and sample.
    force_std : array_like, shape (3,)
        Random-walk std of the world-frame force estimate per sample [m/s²].
    torque_std : array_like, shape (3,)
        Random-walk std of the body-frame torque-bias estimate per sample [rad/s²].
    force_prior, torque_prior : array_like, shape (3,)
        Std of the estimates at the first sample [m/s², rad/s²].
    force_bound, torque_bound : array_like, shape (3,)
        The estimates are kept within ``±bound`` per axis [m/s², rad/s²] (what the vehicle
        could meet: a transient cannot talk the filter into a larger one).
    gate : float
        Innovation gate: a measured component whose innovation exceeds ``gate`` standard
        deviations of its predicted spread is not fused (default 6).
    gate_floor : array_like, shape (12,)
        Innovations below this [state units] are never gated, whatever the filter's
        confidence (default :data:`GATE_FLOOR`: 0.2 rad, 2 rad/s, 1 m/s, 0.5 m — far beyond
        sensor noise, far below a glitch).
    max_rejected : int
        A component rejected on this many consecutive samples is fused again on the next
        one (a lasting change, not an outlier; default 4). ``0`` disables the gate.
    """

    measurement_std: Array
    state_std: Array
    force_std: Array
    torque_std: Array
    force_prior: Array
    torque_prior: Array
    force_bound: Array
    torque_bound: Array
    gate: float = 6.0
    gate_floor: Array = field(default_factory=GATE_FLOOR.copy)
    max_rejected: int = 4

    def __post_init__(self) -> None:
        for name, n, zero in (("measurement_std", NX, False), ("state_std", NX, True),
                              ("force_std", 3, True), ("torque_std", 3, True),
                              ("force_prior", 3, False), ("torque_prior", 3, False),
                              ("force_bound", 3, False), ("torque_bound", 3, False),
                              ("gate_floor", NX, True)):
            object.__setattr__(self, name, _vec(getattr(self, name), n, name, zero))
        g = self.gate
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not (
                math.isfinite(g) and g > 0):
            raise ValueError(f"gate must be a positive number of standard deviations, got {g!r}")
        m = self.max_rejected
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 0:
            raise ValueError(f"max_rejected must be an integer >= 0, got {m!r}")
        object.__setattr__(self, "gate", float(g))
        object.__setattr__(self, "max_rejected", int(m))


def disturbance_scales(params: QuadrotorParams) -> tuple[Array, Array]:
    """``(a_s (3,) [m/s²], α_s (3,) [rad/s²])``: the force and torque-bias scales of the
    vehicle (see the module docstring)."""
    a = np.full(3, FORCE_SCALE_G * params.g)
    rotor = params.m * params.g / 4.0  # one rotor's hover thrust [N]
    arm = params.moment_arm
    alpha = np.array([rotor * arm / params.Ix, rotor * arm / params.Iy,
                      rotor * params.d / params.b / params.Iz])
    return a, alpha


def vehicle_tuning(params: QuadrotorParams, dt: float, *, position_std: float = 0.05,
                   force_time: float = 0.5, torque_time: float = 0.25,
                   state_fraction: float = 0.1, gate: float = 6.0,
                   max_rejected: int = 4) -> ObserverTuning:
    """The default :class:`ObserverTuning` of a vehicle at sample time ``dt`` [s].

    Parameters
    ----------
    params : QuadrotorParams
    dt : float
        Sample time [s].
    position_std : float
        Position measurement noise [m] (the other states in proportion, :func:`sensor_std`).
    force_time, torque_time : float
        Time [s] in which the filter expects the force / torque bias to change by its whole
        scale (smaller: faster, noisier estimates).
    state_fraction : float
        Process noise on the state as a fraction of its measurement noise (≥ 0).
    gate, max_rejected
        As :class:`ObserverTuning`.
    """
    for name, v in (("dt", dt), ("force_time", force_time), ("torque_time", torque_time)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number of seconds, got {v!r}")
    if isinstance(state_fraction, bool) or not isinstance(state_fraction, (int, float)) or \
            not (math.isfinite(state_fraction) and state_fraction >= 0):
        raise ValueError(f"state_fraction must be a number >= 0, got {state_fraction!r}")
    meas = sensor_std(position_std)
    a_s, al_s = disturbance_scales(params)
    return ObserverTuning(
        measurement_std=meas, state_std=state_fraction * meas,
        force_std=a_s * math.sqrt(dt / force_time),
        torque_std=al_s * math.sqrt(dt / torque_time),
        force_prior=a_s, torque_prior=al_s, force_bound=2.0 * a_s, torque_bound=al_s,
        gate=gate, max_rejected=max_rejected)
