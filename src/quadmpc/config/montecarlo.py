"""Typed settings of a Monte-Carlo robustness campaign (what a user chooses per campaign)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from quadmpc.argcheck import truncate
from quadmpc.config.plugins import is_plugin, load_plugin
from quadmpc.config.reader import FieldError, Section

__all__ = ["MAX_RUNS", "MonteCarloSettings"]

MAX_RUNS = 1_000_000
"""Most draws in one campaign (a million 12 s runs of five controllers is weeks of CPU)."""


@dataclass(frozen=True)
class MonteCarloSettings:
    """The user-facing settings of a campaign, validated with the field named in every error.

    Attributes
    ----------
    runs : int
        Number of random draws, in [1, :data:`MAX_RUNS`] (every controller flies each).
    seed : int
        Campaign seed, ≥ 0.
    duration : float
        Run length [s], in (0, 3600].
    settle_time : float
        The RMSE is measured on ``t ≥ settle_time`` [s]; in [0, duration).
    threshold : float
        A run is tracked when that RMSE is below this [m], > 0.
    reference : {"circle", "hover"}
    controllers : tuple of str
        Campaign controller names (checked against ``known_controllers`` in
        :meth:`from_dict` when given); empty: every controller of the campaign.
    motor_tau : float or None
        Optional first-order motor lag [s], in (0, 10].
    noise_position : float
        Sensor-noise position std [m] (other states scaled alike), in [0, 100].
    vehicle : str
        A preset of :mod:`quadmpc.vehicles` (default ``"bresciani"``, the paper's vehicle):
        the plant and every controller's model; the draws' absolute sizes scale with it.
        A table may give it as ``vehicle = "crazyflie2"`` or as ``[params] preset``.
    """

    runs: int = 100
    seed: int = 0
    duration: float = 12.0
    settle_time: float = 5.0
    threshold: float = 0.15
    reference: str = "circle"
    controllers: tuple[str, ...] = ()
    motor_tau: float | None = None
    noise_position: float = 0.0
    vehicle: str = "bresciani"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None, path: str = "",
                  known_controllers: Sequence[str] | None = None) -> MonteCarloSettings:
        """Validate a table of campaign settings (keys = the attribute names).

        Raises
        ------
        FieldError
            Naming the field (``runs``, ``settle_time`` ...) and the expected form.
        """
        sec = data if isinstance(data, Section) else Section(data, path)
        runs = sec.integer("runs", 100, min=1, max=MAX_RUNS)
        seed = sec.integer("seed", 0, min=0, max=2**63 - 1)
        duration = sec.number("duration", 12.0, positive=True, max=3600.0, unit="s")
        settle = sec.number("settle_time", 5.0, min=0.0, unit="s")
        if settle >= duration:
            name = sec.field_name("settle_time")
            raise FieldError(f"{name} ({settle:g} s) must be shorter than the run duration "
                             f"({duration:g} s)", name)
        threshold = sec.number("threshold", 0.15, positive=True, unit="m")
        reference = sec.choice("reference", ("circle", "hover"), "circle")
        name = sec.field_name("controllers")
        ctrls: tuple[str, ...] = tuple(known_controllers or ())
        if sec.has("controllers"):
            raw = sec.raw("controllers")
            if isinstance(raw, str):
                raw = [c.strip() for c in raw.split(",") if c.strip()]
            if not isinstance(raw, Sequence) or not all(isinstance(c, str) for c in raw):
                raise FieldError(f"{name} must be a list of controller names, got {truncate(raw)}",
                                 name)
            ctrls = tuple(raw)
            if not ctrls:
                raise FieldError(f"{name} must name at least one controller", name)
            twice = sorted({c for c in ctrls if ctrls.count(c) > 1})
            if twice:
                raise FieldError(f"{name} names {truncate(twice)} more than once (each "
                                 "controller flies every draw once)", name)
        if known_controllers is not None:
            bad = [c for c in ctrls if c not in known_controllers and not is_plugin(c)]
            if bad:
                raise FieldError(f"{name}: unknown controller(s) {bad}; expected some of "
                                 f"{list(known_controllers)} or a plug-in 'module:attribute'",
                                 name)
        for c in ctrls:  # a plug-in must import here, before any draw is flown
            if is_plugin(c) and not callable(load_plugin(c, name)):
                raise FieldError(f"{name}: plug-in {truncate(c)} is not callable", name)
        tau = sec.number("motor_tau", None, positive=True, max=10.0, allow_none=True, unit="s")
        noise = sec.number("noise_position", 0.0, min=0.0, max=100.0, unit="m")
        vehicle = _vehicle(sec)
        sec.finish()
        return cls(runs, seed, duration, settle, threshold, reference, ctrls, tau, noise,
                   vehicle)

    def to_dict(self) -> dict[str, Any]:
        """The settings as a table (also the keyword arguments of the campaign config;
        ``controllers`` only when not empty)."""
        d: dict[str, Any] = {"runs": self.runs, "seed": self.seed, "duration": self.duration,
                             "settle_time": self.settle_time, "threshold": self.threshold,
                             "reference": self.reference, "motor_tau": self.motor_tau,
                             "noise_position": self.noise_position, "vehicle": self.vehicle}
        if self.controllers:
            d["controllers"] = self.controllers
        return d


def _vehicle(sec: Section) -> str:
    """``vehicle = NAME`` or ``[params] preset = NAME`` (not both; no other ``[params]`` key:
    a campaign flies a preset as it is)."""
    from quadmpc import vehicles

    names = vehicles.names()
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
    if not isinstance(value, str) or value not in names:
        raise FieldError(f"{name} must be one of {names}, got {truncate(value)}", name)
    return value
