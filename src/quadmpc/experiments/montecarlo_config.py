"""The settings and random draws of a Monte-Carlo campaign: :class:`MonteCarloConfig`,
:class:`Draw` and :func:`draw` (what each draw picks: :mod:`quadmpc.experiments.montecarlo`).

Draw ``i`` is seeded by ``SeedSequence([seed, i])``: the same whatever the number of runs,
and whichever process flies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from quadmpc.config import MonteCarloSettings
from quadmpc.experiments.montecarlo_scale import VehicleScale
from quadmpc.vehicles.model import POS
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
class MonteCarloConfig(MonteCarloSettings):
    """Settings of a campaign (all SI): :class:`~quadmpc.config.MonteCarloSettings` (its
    fields, defaults and checks) with the campaign's controllers.

    Attributes
    ----------
    controllers : tuple of str
        Names from :data:`CONTROLLER_SPECS` (default: all of them), or plug-ins
        ``"module:attribute"`` (a factory ``(params, dt) -> controller``, importable in the
        worker processes too); at least one, none twice.

    The other fields are those of :class:`~quadmpc.config.MonteCarloSettings`; a bad value
    raises its :class:`~quadmpc.config.FieldError` (a
    :class:`~quadmpc.errors.ConfigError`) naming the field.
    """

    controllers: tuple[str, ...] = tuple(CONTROLLER_SPECS)

    KNOWN_CONTROLLERS: ClassVar[tuple[str, ...] | None] = tuple(CONTROLLER_SPECS)

    def scale(self) -> VehicleScale:
        """How the draws' absolute sizes scale on this vehicle (1 on the paper's)."""
        return VehicleScale.of(self.params())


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
