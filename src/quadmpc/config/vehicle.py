"""Typed settings of the vehicle (``[params]``) and the simulated plant (``[plant]``)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from quadmpc import vehicles
from quadmpc.argcheck import truncate
from quadmpc.config.reader import FieldError, Section
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["VEHICLE_PRESETS", "PlantSettings", "VehicleSettings", "vehicle_overrides",
           "vehicle_preset"]

PARAM_LIMITS: dict[str, tuple[str, float]] = {
    "m": ("kg", 1e4), "Ix": ("kg m^2", 1e4), "Iy": ("kg m^2", 1e4), "Iz": ("kg m^2", 1e4),
    "b": ("N s^2", 1.0), "d": ("N m s^2", 1.0), "L": ("m", 100.0), "g": ("m/s^2", 1e3),
    "omega_max": ("rad/s", 1e5),
}
"""``[params]`` key → (unit, upper limit). The limits lie far beyond any multirotor, so absurd
values fail when the scenario loads, not as overflows during the run."""

VEHICLE_PRESETS: dict[str, QuadrotorParams] = {n: vehicles.get(n) for n in vehicles.names()}
"""Named parameter sets for ``[params] preset = "<name>"``: the hook where vehicle presets are
registered (name → :class:`~quadmpc.vehicles.params.QuadrotorParams`). Keys given next to ``preset``
override the preset's values."""


def vehicle_preset(name: str, field_name: str = "params.preset") -> QuadrotorParams:
    """The parameters of vehicle preset ``name`` (see :data:`VEHICLE_PRESETS`).

    Raises
    ------
    FieldError
        ``name`` is not a registered preset.
    """
    if name not in VEHICLE_PRESETS:
        raise FieldError(f"{field_name} must be one of {sorted(VEHICLE_PRESETS)}, got "
                         f"{truncate(name)}", field_name)
    return VEHICLE_PRESETS[name]


def vehicle_overrides(name: str, field_name: str = "--vehicle") -> dict[str, Any]:
    """Dotted-path scenario overrides that fly vehicle preset ``name`` (``--vehicle``).

    ``params.preset`` and every ``[params]`` key set to the preset's values (so a scenario's
    own ``[params]`` numbers do not override it), ``plant.motor_tau`` the preset's motor lag
    (0 without one: the plant flies the vehicle's lag), and, for any vehicle but the paper's,
    ``dt`` = :func:`quadmpc.vehicles.recommended_dt` and ``controller.mpc.constraints`` /
    ``weights`` = ``"auto"`` (the vehicle's limits and weights). Later ``--set`` items win.

    Raises
    ------
    FieldError
        ``name`` is not a registered preset.
    """
    prm = vehicle_preset(name, field_name)
    ov: dict[str, Any] = {"params.preset": name}
    ov.update({f"params.{k}": getattr(prm, k) for k in PARAM_LIMITS})
    ov["plant.motor_tau"] = 0.0 if prm.motor_tau is None else prm.motor_tau
    if not vehicles.is_paper_vehicle(prm):
        ov["dt"] = vehicles.recommended_dt(prm)
        ov["controller.mpc.constraints"] = "auto"
        ov["controller.mpc.weights"] = "auto"
    return ov


@dataclass(frozen=True)
class VehicleSettings:
    """The vehicle of a scenario (``[params]``): a preset and/or explicit parameters.

    Attributes
    ----------
    params : QuadrotorParams
        The resulting parameters (plant and controller model).
    preset : str or None
        The preset the parameters started from (``None``: the package defaults).
    """

    params: QuadrotorParams = field(default_factory=QuadrotorParams)
    preset: str | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None,
                  path: str = "params") -> VehicleSettings:
        """Validate a ``[params]`` table.

        Keys: ``preset`` (optional, a name in :data:`VEHICLE_PRESETS`) and the fields of
        :class:`~quadmpc.vehicles.params.QuadrotorParams` (``m``, ``Ix``, ``Iy``, ``Iz``, ``b``,
        ``d``,
        ``L``, ``g``, ``omega_max``), each > 0 and below its :data:`PARAM_LIMITS` bound.

        Raises
        ------
        FieldError
            A bad value, an unknown key, or a rotor limit below the hover rotor speed.
        """
        sec = data if isinstance(data, Section) else Section(data, path)
        preset = None
        base = QuadrotorParams()
        if sec.has("preset"):
            preset = sec.string("preset")
            base = vehicle_preset(preset, sec.field_name("preset"))
        values: dict[str, Any] = {}
        for fname, (unit, top) in PARAM_LIMITS.items():
            values[fname] = sec.number(fname, getattr(base, fname), positive=True, max=top,
                                       unit=unit)
        sec.finish()
        w_hover = math.sqrt(values["m"] * values["g"] / (4.0 * values["b"]))
        if values["omega_max"] <= w_hover:
            name = sec.field_name("omega_max")
            raise FieldError(
                f"{name} ({values['omega_max']} rad/s) must exceed the hover rotor speed "
                f"sqrt(m g / (4 b)) = {w_hover:.4g} rad/s, else the vehicle cannot hover", name)
        try:
            params = base.with_(**values)
        except ValueError as exc:  # pragma: no cover - numbers already checked
            raise FieldError(f"{sec.path}: {exc}", sec.path) from exc
        return cls(params, preset)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a ``[params]`` table (explicit values, plus the preset name)."""
        d: dict[str, Any] = {} if self.preset is None else {"preset": self.preset}
        d.update({k: getattr(self.params, k) for k in PARAM_LIMITS})
        return d


@dataclass(frozen=True)
class PlantSettings:
    """How the plant is simulated (``[plant]``).

    Attributes
    ----------
    model : {"nonlinear", "linear"}
        The nonlinear rigid-body model, or its hover linearization.
    rotor_saturation : bool
        Clip rotor speeds to ``[0, omega_max]`` through the mixing matrix.
    motor_tau : float or None
        First-order rotor lag [s], ``None`` for none (a table's ``motor_tau = 0`` means none).
    """

    model: str = "nonlinear"
    rotor_saturation: bool = True
    motor_tau: float | None = None

    def __post_init__(self) -> None:
        self._read(Section(self.to_dict(), ""))

    @staticmethod
    def _read(sec: Section) -> dict[str, Any]:
        model = sec.choice("model", ("nonlinear", "linear"), "nonlinear")
        sat = sec.boolean("rotor_saturation", True)
        tau = sec.number("motor_tau", 0.0, min=0.0, max=10.0, unit="s")
        sec.finish()
        return {"model": model, "rotor_saturation": sat, "motor_tau": tau if tau > 0 else None}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None,
                  path: str = "plant") -> PlantSettings:
        """Validate a ``[plant]`` table: ``model``, ``rotor_saturation``, ``motor_tau``
        (in [0, 10] s).

        Raises
        ------
        FieldError
            Naming the dotted key.
        """
        sec = data if isinstance(data, Section) else Section(data, path)
        return cls(**cls._read(sec))

    def to_dict(self) -> dict[str, Any]:
        """The settings as a ``[plant]`` table."""
        return {"model": self.model, "rotor_saturation": self.rotor_saturation,
                "motor_tau": 0.0 if self.motor_tau is None else self.motor_tau}
