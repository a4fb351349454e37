"""The configuration layer: every table a user writes is read and validated here.

* :mod:`~quadmpc.config.reader` — :class:`Section`, the validated view of one table, and
  :class:`FieldError`, the error that names the dotted field.
* :mod:`~quadmpc.config.controllers` — :class:`MPCSettings`, :class:`ObserverSettings`,
  :class:`LQRSettings`; :mod:`~quadmpc.config.pid` reads ``[controller.pid]`` into
  :class:`PIDSettings`.
* :mod:`~quadmpc.config.vehicle` — :class:`VehicleSettings` (``[params]``, with named
  presets) and :class:`PlantSettings` (``[plant]``).
* :mod:`~quadmpc.config.guards` — :class:`GuardSettings` (measurement guard, solver
  deadline: keys of ``[controller]``).
* :mod:`~quadmpc.config.montecarlo` — :class:`MonteCarloSettings`.
* :mod:`~quadmpc.config.plugins` — ``"module:attribute"`` plug-ins
  (:class:`PluginSettings`).
* :mod:`~quadmpc.config.overrides` — :func:`parse_overrides` for ``KEY=VALUE`` lists and
  :func:`apply_overrides`.

Every settings class is a frozen dataclass with ``from_dict`` (validate a table) and
``to_dict`` (the table back, for run metadata).
"""

from __future__ import annotations

from quadmpc.config.controllers import LQRSettings, MPCSettings, ObserverSettings
from quadmpc.config.guards import GUARD_KEYS, GuardSettings
from quadmpc.config.montecarlo import MonteCarloSettings
from quadmpc.config.overrides import (
    ALIASES,
    apply_overrides,
    parse_grid_item,
    parse_overrides,
    parse_value,
)
from quadmpc.config.pid import DEFAULT_PID_PRESET, pid_settings_from_dict
from quadmpc.config.plugins import PluginSettings, is_plugin, load_plugin
from quadmpc.config.reader import FieldError, Section
from quadmpc.config.vehicle import (
    VEHICLE_PRESETS,
    PlantSettings,
    VehicleSettings,
    vehicle_overrides,
    vehicle_preset,
)
from quadmpc.defaults import MAX_HORIZON, MAX_RUNS
from quadmpc.pid_gains import PIDSettings

ControllerSettings = MPCSettings | LQRSettings | PIDSettings | PluginSettings
"""The settings of any controller a scenario can name."""

__all__ = [
    "ALIASES",
    "DEFAULT_PID_PRESET",
    "GUARD_KEYS",
    "MAX_HORIZON",
    "MAX_RUNS",
    "VEHICLE_PRESETS",
    "ControllerSettings",
    "FieldError",
    "GuardSettings",
    "LQRSettings",
    "MPCSettings",
    "MonteCarloSettings",
    "ObserverSettings",
    "PIDSettings",
    "PlantSettings",
    "PluginSettings",
    "Section",
    "VehicleSettings",
    "apply_overrides",
    "is_plugin",
    "load_plugin",
    "parse_grid_item",
    "parse_overrides",
    "parse_value",
    "pid_settings_from_dict",
    "vehicle_overrides",
    "vehicle_preset",
]
