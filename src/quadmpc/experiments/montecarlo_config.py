"""The settings and random draws of a Monte-Carlo campaign: :class:`MonteCarloConfig`,
:class:`Draw` and :func:`draw` (what each draw picks: :mod:`quadmpc.experiments.montecarlo`).

Draw ``i`` is seeded by ``SeedSequence([seed, i])``: the same whatever the number of runs,
and whichever process flies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from quadmpc import vehicles
from quadmpc.argcheck import truncate
from quadmpc.config import MAX_RUNS, is_plugin
from quadmpc.config.world import reference_from_dict
from quadmpc.errors import ConfigError
from quadmpc.experiments.montecarlo_scale import VehicleScale
from quadmpc.references.sample import Reference
from quadmpc.vehicles.model import POS
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.world.disturbances import ModelMismatch, Perturbation, SensorNoise, WeakMotor
from quadmpc.world.forces import Wind

__all__ = ["CONTROLLER_SPECS", "Draw", "MonteCarloConfig", "draw"]

CONTROLLER_SPECS: dict[str, tuple[str, dict[str, Any]]] = {
    "mpc_paper": ("mpc", {"mode": "paper"}),
    "mpc_preview": ("mpc", {"mode": "preview"}),
    "mpc_offset_free": ("mpc", {"mode": "preview", "offset_free": True}),
    "pid": ("pid", {"preset": "table3"}),
    "pid_tuned": ("pid", {"preset": "tuned"}),
}
"""Campaign controller name → (controller kind, ``[controller.<kind>]`` options)."""


@dataclass(frozen=True)
class MonteCarloConfig:
    """Settings of a campaign (all SI).

    Attributes
    ----------
    runs : int
        Number of draws (every controller flies each).
    seed : int
        Campaign seed.
    duration : float
        Run length [s].
    dt : float or None
        Controller sample time [s]; ``None``: :func:`quadmpc.vehicles.recommended_dt` of the
        vehicle (0.05 s on the paper's, 0.02 s on any other).
    substeps : int
        RK4 steps per sample.
    settle_time : float
        RMSE is measured on ``t ≥ settle_time`` [s].
    threshold : float
        A run is tracked when that RMSE is below this [m].
    reference : str
        ``"circle"`` (radius 1 m, 0.5 rad/s, 2 m altitude) or ``"hover"`` (hold (0, 0, −2)).
    controllers : tuple of str
        Names from :data:`CONTROLLER_SPECS`, or plug-ins ``"module:attribute"`` (a factory
        ``(params, dt) -> controller``, importable in the worker processes too).
    position_spread, tilt_spread_deg : float
        Initial position offset per axis [m] and roll/pitch range [deg] (uniform ±).
    param_spread : float
        Mass/inertia factors uniform in ``[1 − s, 1 + s]``.
    wind_max, gust_max : float
        Mean wind speed uniform in ``[0, wind_max]`` [m/s]; gust std in ``[0, gust_max]``.
    drag_coefficient : float
        [N·s/m] on the paper's vehicle; on another it is scaled by the weight ratio
        (:class:`~quadmpc.experiments.montecarlo_scale.VehicleScale`).
    weak_motor_min : float
        The weak rotor's effectiveness uniform in ``[weak_motor_min, 1]``.
    motor_tau : float or None
        Optional first-order motor lag [s] in every run.
    noise_position : float
        Optional sensor noise: position std [m] (velocity std = 2×, angles 0.2°, rates
        0.01 rad/s scaled by the same factor / 0.01 m); 0 = noise-free.
    chunk : int
        Draws per task.
    vehicle : str
        A preset of :mod:`quadmpc.vehicles` (default ``"bresciani"``, the paper's): the plant
        and every controller's model.
    """

    runs: int = 100
    seed: int = 0
    duration: float = 12.0
    dt: float | None = None
    substeps: int = 5
    settle_time: float = 5.0
    threshold: float = 0.15
    reference: str = "circle"
    controllers: tuple[str, ...] = tuple(CONTROLLER_SPECS)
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

    def __post_init__(self) -> None:
        def pos(name: str, v: float, allow_zero: bool = False) -> None:
            ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
            if not ok:
                raise ConfigError(f"montecarlo {name} must be {'>= 0' if allow_zero else '> 0'}"
                                  f", got {v!r}")

        if isinstance(self.runs, bool) or not isinstance(self.runs, int) \
                or not 1 <= self.runs <= MAX_RUNS:
            raise ConfigError(f"--runs must be an integer in [1, {MAX_RUNS}], got "
                              f"{truncate(self.runs)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.vehicle, str) or self.vehicle not in vehicles.names():
            raise ConfigError(f"--vehicle must be one of {vehicles.names()}, got "
                              f"{truncate(self.vehicle)}")
        if self.dt is None:
            object.__setattr__(self, "dt", vehicles.recommended_dt(self.params()))
        pos("duration", self.duration)
        pos("dt", self.sample_time)
        if self.sample_time > self.duration:
            raise ConfigError(f"montecarlo dt ({self.dt}) must not exceed duration "
                              f"({self.duration})")
        pos("settle_time", self.settle_time, allow_zero=True)
        if self.settle_time >= self.duration:
            raise ConfigError(f"--settle-time ({self.settle_time} s) must be shorter than "
                              f"--duration ({self.duration} s)")
        pos("threshold", self.threshold)
        for name in ("position_spread", "tilt_spread_deg", "param_spread", "wind_max",
                     "gust_max", "drag_coefficient", "noise_position"):
            pos(name, float(getattr(self, name)), allow_zero=True)
        if self.tilt_spread_deg >= 90:
            raise ConfigError(f"tilt_spread_deg must be < 90, got {self.tilt_spread_deg}")
        if self.param_spread >= 1:
            raise ConfigError(f"param_spread must be < 1, got {self.param_spread}")
        if not 0 < self.weak_motor_min <= 1:
            raise ConfigError(f"weak_motor_min must be in (0, 1], got {self.weak_motor_min}")
        if self.motor_tau is not None:
            pos("motor_tau", self.motor_tau)
        if self.reference not in ("circle", "hover"):
            raise ConfigError(f"--reference must be 'circle' or 'hover', got {self.reference!r}")
        if not self.controllers:
            raise ConfigError("give at least one controller")
        if len(set(self.controllers)) != len(self.controllers):
            raise ConfigError(f"controllers must not repeat a name, got "
                              f"{truncate(list(self.controllers))}")
        for c in self.controllers:
            if c not in CONTROLLER_SPECS and not is_plugin(c):
                raise ConfigError(f"unknown controller {c!r}; expected some of "
                                  f"{list(CONTROLLER_SPECS)} or a plug-in 'module:attribute'")
        if isinstance(self.chunk, bool) or not isinstance(self.chunk, int) or self.chunk < 1:
            raise ConfigError(f"chunk must be an integer >= 1, got {self.chunk!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) \
                or self.substeps < 1:
            raise ConfigError(f"substeps must be an integer >= 1, got {self.substeps!r}")

    @property
    def sample_time(self) -> float:
        """The controller sample time [s] (:attr:`dt`, resolved for the vehicle)."""
        if self.dt is None:  # resolved in __post_init__
            raise ValueError("MonteCarloConfig.dt was not resolved")
        return float(self.dt)

    def params(self) -> QuadrotorParams:
        """The vehicle's parameters (plant and controller model)."""
        return vehicles.get(self.vehicle)

    def scale(self) -> VehicleScale:
        """How the draws' absolute sizes scale on this vehicle (1 on the paper's)."""
        return VehicleScale.of(self.params())

    def reference_table(self) -> dict[str, Any]:
        """The ``[reference]`` table of the campaign (NED: altitude 2 m is z = −2)."""
        if self.reference == "circle":
            return {"kind": "circle", "radius": 1.0, "omega": 0.5, "centre": [0.0, 0.0],
                    "altitude": -2.0}
        return {"kind": "hover", "position": [0.0, 0.0, -2.0]}

    def make_reference(self) -> Reference:
        """The campaign's reference: :meth:`reference_table` read as a scenario does."""
        return reference_from_dict(self.reference_table())


@dataclass(frozen=True)
class Draw:
    """One random world (see the module docstring)."""

    index: int
    x0: tuple[float, ...]
    mass_scale: float
    inertia_scale: tuple[float, float, float]
    wind_velocity: tuple[float, float, float]
    gust_std: tuple[float, float, float]
    weak_rotor: int
    weak_effectiveness: float
    wind_seed: int
    noise_seed: int

    def perturbation(self, cfg: MonteCarloConfig) -> Perturbation:
        """The draw as a :class:`~quadmpc.world.disturbances.Perturbation`, its absolute sizes
        scaled to the campaign's vehicle (:meth:`MonteCarloConfig.scale`)."""
        noise = None
        if cfg.noise_position > 0:
            s = cfg.noise_position / 0.01
            noise = SensorNoise(math.radians(0.2) * s, 0.01 * s, 2 * cfg.noise_position,
                                cfg.noise_position)
        return cfg.scale().perturbation(Perturbation(
            wind=Wind(self.wind_velocity, self.gust_std, 2.0, cfg.drag_coefficient, True,
                      self.wind_seed),
            mismatch=ModelMismatch(self.mass_scale, self.inertia_scale),
            weak_motor=WeakMotor(self.weak_rotor, self.weak_effectiveness),
            motor_tau=cfg.motor_tau, noise=noise, seed=self.noise_seed))


def draw(cfg: MonteCarloConfig, index: int) -> Draw:
    """Draw ``index`` of the campaign (independent of ``cfg.runs``)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, index]))
    start = np.asarray(cfg.make_reference().sample(0.0).position, float)
    x0 = np.zeros(12)
    x0[POS] = start + rng.uniform(-cfg.position_spread, cfg.position_spread, 3)
    tilt = math.radians(cfg.tilt_spread_deg)
    x0[0:2] = rng.uniform(-tilt, tilt, 2)
    x0[2] = rng.uniform(-math.pi, math.pi)
    s = cfg.param_spread
    mass = float(rng.uniform(1 - s, 1 + s))
    inertia = rng.uniform(1 - s, 1 + s, 3)
    speed = float(rng.uniform(0.0, cfg.wind_max))
    heading = float(rng.uniform(0.0, 2 * math.pi))
    wind = (speed * math.cos(heading), speed * math.sin(heading), 0.0)
    g = float(rng.uniform(0.0, cfg.gust_max))
    gust = (g, g, 0.5 * g)
    rotor = int(rng.integers(0, 4))
    eff = float(rng.uniform(cfg.weak_motor_min, 1.0))
    wind_seed, noise_seed = (int(v) for v in rng.integers(0, 2**31 - 1, 2))
    return Draw(index, tuple(float(v) for v in x0), mass,
                (float(inertia[0]), float(inertia[1]), float(inertia[2])), wind, gust, rotor,
                eff, wind_seed, noise_seed)
