"""The settings of a Monte-Carlo robustness campaign, with their one validation.

:class:`MonteCarloSettings` holds every setting of a campaign; its checks (run in
``__post_init__`` and in :meth:`MonteCarloSettings.from_dict`) raise
:class:`~quadmpc.config.reader.FieldError` naming the field, with the bounds and messages of
:mod:`quadmpc.defaults` for the run length, sample time, substeps and number of draws.
:class:`~quadmpc.experiments.montecarlo.MonteCarloConfig` is this class with the campaign's
controllers and draws attached.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from quadmpc import vehicles
from quadmpc.argcheck import bounded_float, bounded_int, truncate
from quadmpc.config.plugins import is_plugin, load_plugin
from quadmpc.config.reader import FieldError, Section
from quadmpc.config.world import reference_from_dict
from quadmpc.defaults import (
    check_dt,
    check_duration,
    check_runs,
    check_steps,
    check_substeps,
)
from quadmpc.references.sample import Reference
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["MonteCarloSettings"]

REFERENCES = ("circle", "hover")
"""The campaign references."""


def _nonneg(hi: float | None = None, hi_open: bool = False) -> Callable[[Any, str], float]:
    return lambda v, n: bounded_float(n, v, 0.0, hi, hi_open=hi_open)


_NUMBERS: dict[str, Callable[[Any, str], Any]] = {
    "runs": check_runs,
    "seed": lambda v, n: bounded_int(n, v, 0, 2**63 - 1),
    "duration": check_duration,
    "substeps": check_substeps,
    "threshold": lambda v, n: bounded_float(n, v, 0.0, None, lo_open=True),
    "position_spread": _nonneg(),
    "tilt_spread_deg": _nonneg(90.0, hi_open=True),
    "param_spread": _nonneg(1.0, hi_open=True),
    "wind_max": _nonneg(),
    "gust_max": _nonneg(),
    "drag_coefficient": _nonneg(),
    "weak_motor_min": lambda v, n: bounded_float(n, v, 0.0, 1.0, lo_open=True),
    "noise_position": _nonneg(100.0),
    "chunk": lambda v, n: bounded_int(n, v, 1, None),
}
"""Field → its check ``(value, name) -> value`` (the optional fields are checked apart)."""


@dataclass(frozen=True)
class MonteCarloSettings:
    """Every setting of a campaign (all SI), validated with the field named in every error.

    Attributes
    ----------
    runs : int
        Number of random draws, in [1, :data:`~quadmpc.defaults.MAX_RUNS`] (every
        controller flies each).
    seed : int
        Campaign seed, ≥ 0.
    duration : float
        Run length [s], in (0, :data:`~quadmpc.defaults.MAX_DURATION`].
    dt : float or None
        Controller sample time [s], in [MIN_DT, MAX_DT] and at most ``duration``; ``None``:
        :func:`quadmpc.vehicles.recommended_dt` of the vehicle (0.05 s on the paper's, 0.02 s
        on any other), resolved when the settings are made.
    substeps : int
        RK4 steps per sample, in [1, :data:`~quadmpc.defaults.MAX_SUBSTEPS`].
    settle_time : float
        The RMSE is measured on ``t ≥ settle_time`` [s]; in [0, duration).
    threshold : float
        A run is tracked when that RMSE is below this [m], > 0.
    reference : {"circle", "hover"}
        The 1 m circle at 0.5 rad/s and 2 m altitude, or a hover at (0, 0, −2).
    controllers : tuple of str
        Campaign controller names, or plug-ins ``"module:attribute"`` (a factory
        ``(params, dt) -> controller``, importable in the worker processes too); no name
        twice. Empty here: every controller of the campaign.
    position_spread, tilt_spread_deg : float
        Initial position offset per axis [m] (≥ 0) and roll/pitch range [deg] (in [0, 90)),
        uniform ±.
    param_spread : float
        Mass/inertia factors uniform in ``[1 − s, 1 + s]``, ``s`` in [0, 1).
    wind_max, gust_max : float
        Mean wind speed uniform in ``[0, wind_max]`` [m/s]; gust std in ``[0, gust_max]``.
    drag_coefficient : float
        [N·s/m] on the paper's vehicle (scaled by the weight ratio on another), ≥ 0.
    weak_motor_min : float
        The weak rotor's effectiveness uniform in ``[weak_motor_min, 1]``; in (0, 1].
    motor_tau : float or None
        Optional first-order motor lag [s] in every run, in (0, 10].
    noise_position : float
        Sensor-noise position std [m] (other states scaled alike), in [0, 100]; 0 =
        noise-free.
    chunk : int
        Draws per task, ≥ 1.
    vehicle : str
        A preset of :mod:`quadmpc.vehicles` (default ``"bresciani"``, the paper's vehicle):
        the plant and every controller's model; the draws' absolute sizes scale with it.
        A table may give it as ``vehicle = "crazyflie2"`` or as ``[params] preset``.
    """

    runs: int = 100
    seed: int = 0
    duration: float = 12.0
    dt: float | None = None
    substeps: int = 5
    settle_time: float = 5.0
    threshold: float = 0.15
    reference: str = "circle"
    controllers: tuple[str, ...] = ()
    position_spread: float = 1.0
    tilt_spread_deg: float = 30.0
    param_spread: float = 0.2
    wind_max: float = 5.0
    gust_max: float = 1.0
    drag_coefficient: float = 0.3
    weak_motor_min: float = 0.65
    motor_tau: float | None = None
    noise_position: float = 0.0
    chunk: int = 10
    vehicle: str = "bresciani"

    KNOWN_CONTROLLERS: ClassVar[tuple[str, ...] | None] = None
    """The controller names accepted besides plug-ins (``None``: any name)."""

    def __post_init__(self) -> None:
        values = self.check({f.name: getattr(self, f.name) for f in fields(self)}, "",
                            self.KNOWN_CONTROLLERS)
        for k, v in values.items():
            object.__setattr__(self, k, v)

    @staticmethod
    def check(values: Mapping[str, Any], path: str = "",
              known_controllers: Sequence[str] | None = None) -> dict[str, Any]:
        """The settings ``values`` (every field) checked and normalised (``int``, ``float``,
        a tuple of names, ``dt`` resolved for the vehicle).

        Parameters
        ----------
        values : mapping
            Field name → value.
        path : str
            Dotted table name put before the field names in messages.
        known_controllers : sequence of str, optional
            The controller names accepted besides plug-ins; given, at least one name is
            required.

        Raises
        ------
        FieldError
            Naming the field and the accepted values.
        """
        def name(key: str) -> str:
            return f"{path}.{key}" if path else key

        def run(key: str, check: Callable[[Any, str], Any], value: Any) -> Any:
            try:
                return check(value, name(key))
            except (TypeError, ValueError) as exc:
                raise FieldError(str(exc), name(key)) from exc

        out = dict(values)
        for key, check in _NUMBERS.items():
            out[key] = run(key, check, values[key])
        vehicle = values["vehicle"]
        if not isinstance(vehicle, str) or vehicle not in vehicles.names():
            raise FieldError(f"{name('vehicle')} must be one of {vehicles.names()}, got "
                             f"{truncate(vehicle)}", name("vehicle"))
        dt = values["dt"]
        out["dt"] = (vehicles.recommended_dt(vehicles.get(vehicle)) if dt is None
                     else run("dt", check_dt, dt))
        duration = out["duration"]
        try:
            check_steps(duration, out["dt"], out["substeps"], name("duration"), name("dt"))
        except ValueError as exc:
            raise FieldError(str(exc), name("dt" if out["dt"] > duration else "duration")
                             ) from exc
        settle = run("settle_time", lambda v, n: bounded_float(n, v, 0.0, None),
                     values["settle_time"])
        if settle >= duration:
            raise FieldError(f"{name('settle_time')} ({settle:g} s) must be shorter than the "
                             f"run duration ({duration:g} s)", name("settle_time"))
        out["settle_time"] = settle
        if values["motor_tau"] is not None:
            out["motor_tau"] = run("motor_tau", lambda v, n: bounded_float(
                n, v, 0.0, 10.0, lo_open=True), values["motor_tau"])
        reference = values["reference"]
        if not isinstance(reference, str) or reference not in REFERENCES:
            raise FieldError(f"{name('reference')} must be one of {list(REFERENCES)}, got "
                             f"{truncate(reference)}", name("reference"))
        out["controllers"] = _controllers(values["controllers"], name("controllers"),
                                          known_controllers)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None, path: str = "",
                  known_controllers: Sequence[str] | None = None) -> MonteCarloSettings:
        """Validate a table of campaign settings (keys = the attribute names; missing keys
        take the defaults, ``controllers`` defaults to ``known_controllers``).

        A plug-in controller must import and be callable here, before any draw is flown.

        Raises
        ------
        FieldError
            Naming the field (``runs``, ``settle_time`` ...) and the expected form.
        """
        sec = data if isinstance(data, Section) else Section(data, path)
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name == "vehicle":
                continue
            default = (tuple(known_controllers or ()) if f.name == "controllers"
                       else f.default)
            raw = sec.raw(f.name, default)
            if f.name == "controllers" and isinstance(raw, str):
                raw = [c.strip() for c in raw.split(",") if c.strip()]
                if not raw:
                    raise FieldError(f"{sec.field_name('controllers')} must name at least "
                                     "one controller", sec.field_name("controllers"))
            values[f.name] = raw
        values["vehicle"] = _vehicle(sec)
        sec.finish()
        checked = cls.check(values, sec.path, known_controllers)
        name = sec.field_name("controllers")
        for c in checked["controllers"]:  # a plug-in must import here
            if is_plugin(c) and not callable(load_plugin(c, name)):
                raise FieldError(f"{name}: plug-in {truncate(c)} is not callable", name)
        return cls(**checked)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a table (also the keyword arguments of
        :class:`~quadmpc.experiments.montecarlo.MonteCarloConfig`; ``controllers`` only when
        not empty); ``from_dict(s.to_dict()) == s``."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        if not self.controllers:
            del d["controllers"]
        return d

    @property
    def sample_time(self) -> float:
        """The controller sample time [s] (:attr:`dt`, resolved for the vehicle)."""
        if self.dt is None:  # resolved in __post_init__
            raise ValueError("dt was not resolved")
        return float(self.dt)

    def params(self) -> QuadrotorParams:
        """The vehicle's parameters (plant and controller model)."""
        return vehicles.get(self.vehicle)

    def reference_table(self) -> dict[str, Any]:
        """The ``[reference]`` table of the campaign (NED: altitude 2 m is z = −2)."""
        if self.reference == "circle":
            return {"kind": "circle", "radius": 1.0, "omega": 0.5, "centre": [0.0, 0.0],
                    "altitude": -2.0}
        return {"kind": "hover", "position": [0.0, 0.0, -2.0]}

    def make_reference(self) -> Reference:
        """The campaign's reference: :meth:`reference_table` read as a scenario does."""
        return reference_from_dict(self.reference_table())


def _controllers(raw: Any, name: str, known: Sequence[str] | None) -> tuple[str, ...]:
    """``raw`` as a tuple of controller names: strings, none twice, each in ``known`` (when
    given, and then at least one) or a plug-in."""
    if isinstance(raw, str) or not isinstance(raw, Sequence) \
            or not all(isinstance(c, str) for c in raw):
        raise FieldError(f"{name} must be a list of controller names, got {truncate(raw)}",
                         name)
    ctrls = tuple(raw)
    twice = sorted({c for c in ctrls if ctrls.count(c) > 1})
    if twice:
        raise FieldError(f"{name} names {truncate(twice)} more than once (each controller "
                         "flies every draw once)", name)
    if known is not None:
        if not ctrls:
            raise FieldError(f"{name} must name at least one controller", name)
        bad = [c for c in ctrls if c not in known and not is_plugin(c)]
        if bad:
            raise FieldError(f"{name}: unknown controller(s) {bad}; expected some of "
                             f"{list(known)} or a plug-in 'module:attribute'", name)
    return ctrls


def _vehicle(sec: Section) -> str:
    """``vehicle = NAME`` or ``[params] preset = NAME`` (not both; no other ``[params]`` key:
    a campaign flies a preset as it is)."""
    given: list[tuple[str, Any]] = []
    if sec.has("vehicle"):
        given.append((sec.field_name("vehicle"), sec.raw("vehicle")))
    if sec.has("params"):
        params = sec.section("params")
        if params.has("preset"):
            given.append((params.field_name("preset"), params.raw("preset")))
        params.finish()
    if len(given) > 1:
        raise FieldError(f"give the vehicle once: {given[0][0]} or {given[1][0]}, not both",
                         given[0][0])
    if not given:
        return "bresciani"
    name, value = given[0]
    names = vehicles.names()
    if not isinstance(value, str) or value not in names:
        raise FieldError(f"{name} must be one of {names}, got {truncate(value)}", name)
    return value

