"""Reading the ``[disturbance]`` and ``[mismatch]`` tables of a scenario into a
:class:`~quadmpc.world.disturbances.Perturbation`."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from quadmpc.config.reader import Section
from quadmpc.errors import ConfigError
from quadmpc.world.disturbances import ModelMismatch, Perturbation, SensorNoise, WeakMotor
from quadmpc.world.forces import ConstantDisturbance, Wind

__all__ = ["perturbation_from_dict"]


def perturbation_from_dict(disturbance: Section | Mapping[str, Any] | None,
                           mismatch: Section | Mapping[str, Any] | None = None) -> Perturbation:
    """Read the ``[disturbance]`` and ``[mismatch]`` tables of a scenario.

    ``[disturbance]`` keys (all optional): ``wind`` (3 floats, m/s NED), ``gust_std``
    (m/s, number or 3), ``gust_timescale`` (s), ``drag_coefficient`` (N s/m, number or 3),
    ``air_relative`` (bool), ``force`` (3 floats, N), ``torque`` (3 floats, N m),
    ``weak_motor`` (0 = none, or rotor 1–4), ``motor_effectiveness`` (0–1],
    ``noise_position`` (m), ``noise_velocity`` (m/s), ``noise_angle_deg`` (deg),
    ``noise_rate`` (rad/s), ``seed`` (integer >= 0).

    ``[mismatch]`` keys: ``mass_scale`` (in [0.1, 10], plant mass / model mass),
    ``inertia_scale`` (in [0.1, 10], number or 3).

    Raises
    ------
    ConfigError
        Naming the field, for unknown keys, wrong types, non-finite or out-of-range values.
    """
    d = disturbance if isinstance(disturbance, Section) else Section(disturbance, "disturbance")
    mm = mismatch if isinstance(mismatch, Section) else Section(mismatch, "mismatch")
    seed = d.integer("seed", 0, min=0, max=2**63 - 1)
    wind_v = d.vector("wind", 3, [0.0, 0.0, 0.0], unit="m/s", min=-100.0, max=100.0)
    gust = d.scalar_or_vector("gust_std", 3, 0.0, min=0.0)
    _upper(gust, 100.0, d, "gust_std", "m/s")
    gust_T = d.number("gust_timescale", 2.0, positive=True, max=1e4, unit="s")
    drag = d.scalar_or_vector("drag_coefficient", 3, 0.3, min=0.0)
    _upper(drag, 1e3, d, "drag_coefficient", "N s/m")
    air_rel = d.boolean("air_relative", False)
    force = d.vector("force", 3, [0.0, 0.0, 0.0], unit="N", min=-1e3, max=1e3)
    torque = d.vector("torque", 3, [0.0, 0.0, 0.0], unit="N m", min=-1e2, max=1e2)
    weak = d.integer("weak_motor", 0, min=0, max=4)
    eff = d.number("motor_effectiveness", 1.0, positive=True, max=1.0)
    n_pos = d.number("noise_position", 0.0, min=0.0, max=100.0, unit="m")
    n_vel = d.number("noise_velocity", 0.0, min=0.0, max=100.0, unit="m/s")
    n_ang = d.number("noise_angle_deg", 0.0, min=0.0, max=90.0, unit="deg")
    n_rate = d.number("noise_rate", 0.0, min=0.0, max=100.0, unit="rad/s")
    d.finish()
    mass_scale = mm.number("mass_scale", 1.0, min=0.1, max=10.0)
    inertia = mm.scalar_or_vector("inertia_scale", 3, 1.0, min=0.1)
    _upper(inertia, 10.0, mm, "inertia_scale", "")
    mm.finish()
    wind = None
    if any(wind_v) or any(gust) or air_rel:
        wind = Wind(wind_v, gust, gust_T, drag, air_rel, seed)
    const = ConstantDisturbance(force, torque) if any(force) or any(torque) else None
    noise = SensorNoise(math.radians(n_ang), n_rate, n_vel, n_pos)
    return Perturbation(wind, const, ModelMismatch(mass_scale, inertia),
               WeakMotor(weak - 1, eff) if weak and eff < 1.0 else None, None,
               None if noise.is_zero else noise, seed)


def _upper(values: Sequence[float], limit: float, sec: Section, key: str, unit: str) -> None:
    u = f" [{unit}]" if unit else ""
    for v in values:
        if v > limit:
            raise ConfigError(f"{sec.field_name(key)} must be <= {limit}{u}, got {v!r}")
