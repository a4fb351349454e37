"""Gains and options of the cascaded PID baseline.

The defaults are the paper's Table III (after Bresciani 2008)::

              KP    KI    KD
    Position  15     3     3      per axis x, y, z (NED)
    Angle      5     0    10      per axis roll, pitch, yaw
    Motor      1    10     0      per rotor (KD unused)

How each row is read physically (units, loop form) is explained in :mod:`quadmpc.control.pid`
and ``docs/pid.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ANGLE_FORMS", "ANTI_WINDUP", "PRESETS", "THRUST_MAPPINGS", "LoopGains",
           "PIDSettings", "preset_gains"]

Array = NDArray[np.float64]

THRUST_MAPPINGS = ("exact", "hover")
ANTI_WINDUP = ("clamping", "none")
ANGLE_FORMS = ("cascade", "parallel")

MAX_GAIN = 1e4
"""Largest PID gain accepted (the presets use at most 15; a gain of 1e4 already saturates
every loop on any error a sensor can report)."""


def _axis_vector(value: ArrayLike, n: int, name: str) -> Array:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{name} must be a number or {n} numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0) or np.any(a > MAX_GAIN):
        raise ValueError(f"{name} must be finite and in [0, {MAX_GAIN:g}], got {a.tolist()}")
    return a


@dataclass(frozen=True)
class LoopGains:
    """KP, KI, KD of one loop, one entry per axis.

    Parameters
    ----------
    kp, ki, kd : float or array_like, shape (n,)
        Non-negative gains (a scalar applies to every axis).
    n : int
        Number of axes (3 for position and angle, 4 for the rotors).
    name : str
        Loop name, used in error messages.
    """

    kp: Any
    ki: Any
    kd: Any
    n: int = 3
    name: str = "loop"

    def __post_init__(self) -> None:
        for k in ("kp", "ki", "kd"):
            object.__setattr__(self, k, _axis_vector(getattr(self, k), self.n,
                                                     f"{self.name}.{k}"))

    def as_dict(self) -> dict[str, list[float]]:
        """``{"kp": [...], "ki": [...], "kd": [...]}`` (JSON-friendly)."""
        return {k: np.asarray(getattr(self, k)).tolist() for k in ("kp", "ki", "kd")}


def _default_position() -> LoopGains:
    return LoopGains(15.0, 3.0, 3.0, 3, "position")


def _default_angle() -> LoopGains:
    return LoopGains(5.0, 0.0, 10.0, 3, "angle")


def _default_motor() -> LoopGains:
    return LoopGains(1.0, 10.0, 0.0, 4, "motor")


PRESETS: dict[str, dict[str, tuple[float, float, float]]] = {
    "table3": {"position": (15.0, 3.0, 3.0), "angle": (5.0, 0.0, 10.0),
               "motor": (1.0, 10.0, 0.0)},
    "tuned": {"position": (3.0, 0.5, 2.5), "angle": (5.0, 0.5, 10.0),
              "motor": (1.0, 10.0, 0.0)},
}
"""Named gain sets (KP, KI, KD per loop). ``"table3"`` is the paper's Table III (the
default of :class:`PIDSettings`; a scenario's ``[controller.pid]`` table starts from
``"tuned"`` unless it names a preset). ``"tuned"`` keeps the Motor row, adds a small
attitude integrator (Angle KI = 0.5, for constant torque disturbances such as a weak
motor) and softens the Position row so that the cascade is stable and well damped at
Ts = 0.05 s (see docs/pid.md for why Table III's Position row is not)."""


def preset_gains(name: str) -> tuple[LoopGains, LoopGains, LoopGains]:
    """Position, angle and motor :class:`LoopGains` of preset ``name`` (see :data:`PRESETS`)."""
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    p = PRESETS[name]
    return (LoopGains(*p["position"], 3, "position"), LoopGains(*p["angle"], 3, "angle"),
            LoopGains(*p["motor"], 4, "motor"))


@dataclass(frozen=True)
class PIDSettings:
    """Everything that configures :class:`~quadmpc.control.pid.CascadedPID`.

    Parameters
    ----------
    position : LoopGains
        Position loop, axes (x, y, z): desired acceleration [m/s²] per metre of error (KP,
        s⁻²), per metre·second of integrated error (KI, s⁻³) and per m/s of velocity error
        (KD, s⁻¹). Default Table III 15/3/3.
    angle : LoopGains
        Attitude loop, axes (roll, pitch, yaw). With ``angle_form="cascade"`` (default): KP
        [s⁻¹] turns the angle error into a body-rate set point, KD [s⁻¹] turns the rate
        error into an angular acceleration, KI [s⁻²] integrates the angle error into the
        rate set point; torque = inertia × angular acceleration. Default 5/0/10.
    motor : LoopGains
        Rotor-speed PI (4 rotors): KP dimensionless, KI [s⁻¹], KD unused. Default 1/10/0.
    tilt_max : float
        Largest commanded roll/pitch (tilt of the thrust vector) [rad]; default 45° (Table I).
    thrust_mapping : {"exact", "hover"}
        Desired acceleration → (thrust, roll, pitch) by exact thrust-vector inversion, or by
        the hover linearization (``ft = m(g − a_z)``, ``θ = −a_fwd/g``, ``φ = a_right/g``).
    angle_form : {"cascade", "parallel"}
        How the Angle gains are read (see above); ``"parallel"`` is
        ``α = KP e + KI ∫e − KD ω`` (for comparison only; see docs/pid.md).
    anti_windup : {"clamping", "none"}
        Conditional integration: an integrator stops while its loop's output is saturated
        and the error would push it further; ``"none"`` integrates always.
    derivative_filter : float
        Time constant of the first-order low-pass on every derivative signal [s]; 0 = off.
    integrator_limit : 3 floats
        Bounds on the integrator *contribution* of the position [m/s²], angle [rad/s] and
        motor [rad/s] loops (|KI ∫e| ≤ limit); ``inf`` = no bound.
    thrust_delta_max : float
        Collective thrust stays within ``m g ± thrust_delta_max`` [N] (Table I: 10 N) and
        within ``[0, 4 b ω_max²]``.
    torque_max : 3 floats
        Torque bounds [N·m] (Table I: 1.625 each).
    feedforward : bool
        Add the reference acceleration to the desired acceleration and the reference yaw
        rate to the yaw-rate set point (not in the paper's eq. 37; default off).
    """

    position: LoopGains = field(default_factory=_default_position)
    angle: LoopGains = field(default_factory=_default_angle)
    motor: LoopGains = field(default_factory=_default_motor)
    tilt_max: float = math.radians(45.0)
    thrust_mapping: str = "exact"
    angle_form: str = "cascade"
    anti_windup: str = "clamping"
    derivative_filter: float = 0.0
    integrator_limit: tuple[float, float, float] = (math.inf, math.inf, math.inf)
    thrust_delta_max: float = 10.0
    torque_max: tuple[float, float, float] = (1.625, 1.625, 1.625)
    feedforward: bool = False

    def __post_init__(self) -> None:
        if self.position.n != 3 or self.angle.n != 3 or self.motor.n != 4:
            raise ValueError("position and angle gains need 3 axes, motor gains 4 rotors")
        if not (math.isfinite(self.tilt_max) and 0 < self.tilt_max < math.pi / 2):
            raise ValueError(f"tilt_max must lie in (0, π/2) rad, got {self.tilt_max!r}")
        for name, value, options in (("thrust_mapping", self.thrust_mapping, THRUST_MAPPINGS),
                                     ("angle_form", self.angle_form, ANGLE_FORMS),
                                     ("anti_windup", self.anti_windup, ANTI_WINDUP)):
            if value not in options:
                raise ValueError(f"{name} must be one of {list(options)}, got {value!r}")
        if not (math.isfinite(self.derivative_filter) and self.derivative_filter >= 0):
            raise ValueError("derivative_filter must be a finite time constant >= 0 s, got "
                             f"{self.derivative_filter!r}")
        lim = np.asarray(self.integrator_limit, float)
        if lim.shape != (3,) or np.any(np.isnan(lim)) or np.any(lim <= 0):
            raise ValueError(f"integrator_limit must be 3 numbers > 0 (inf allowed), got "
                             f"{self.integrator_limit!r}")
        if not (math.isfinite(self.thrust_delta_max) and self.thrust_delta_max > 0):
            raise ValueError(f"thrust_delta_max must be > 0 N, got {self.thrust_delta_max!r}")
        tq = np.asarray(self.torque_max, float)
        if tq.shape != (3,) or not np.all(np.isfinite(tq)) or np.any(tq <= 0):
            raise ValueError(f"torque_max must be 3 finite numbers > 0 N·m, got "
                             f"{self.torque_max!r}")

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly description (for run metadata)."""
        return {"position": self.position.as_dict(), "angle": self.angle.as_dict(),
                "motor": self.motor.as_dict(), "tilt_max_deg": math.degrees(self.tilt_max),
                "thrust_mapping": self.thrust_mapping, "angle_form": self.angle_form,
                "anti_windup": self.anti_windup, "derivative_filter_s": self.derivative_filter,
                "integrator_limit": [float(v) for v in self.integrator_limit],
                "thrust_delta_max": self.thrust_delta_max,
                "torque_max": list(self.torque_max), "feedforward": self.feedforward}
