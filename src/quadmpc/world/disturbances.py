"""Disturbance, model-mismatch and sensor-noise models for robustness studies.

Everything here plugs into :func:`quadmpc.simulate` through a :class:`~quadmpc.world.World`
(forces, sensing) or the :class:`~quadmpc.vehicles.plant.Plant` (mismatch, actuators), so the
simulator itself knows nothing about wind or noise:

* :class:`Wind` and :class:`ConstantDisturbance` are ``disturbance(t, x) -> (force, torque)``
  callables (force [N] inertial NED, torque [N·m] body). :class:`Wind` models a mean wind plus
  seeded gusts and turns it into a force, either as ``c ⊙ w(t)`` (the force the wind exerts on
  a vehicle at rest) or, with ``air_relative=True``, as linear drag ``c ⊙ (w(t) − v)`` on the
  air-relative velocity.
* :class:`SensorNoise` is a ``measurement(t, x, rng) -> x_meas`` callable: Gaussian noise on the
  state the controller sees (yaw wrapped afterwards).
* :class:`ModelMismatch` scales the **plant's** mass and inertia while the controller keeps the
  nominal model (the controller is built from the nominal parameters; the plant from
  :meth:`ModelMismatch.apply`).
* :class:`WeakMotor` is one rotor at reduced effectiveness (it delivers only a fraction of the
  thrust and reaction torque it is commanded): a per-rotor effectiveness vector for
  :class:`~quadmpc.vehicles.plant.Actuators`. The allocation (mixing inverse) does not know.
* First-order motor lag is ``Actuators(motor_tau=...)``; :class:`Perturbation` carries it.

:class:`Perturbation` bundles one of each; :func:`quadmpc.world.perturbed_plant` and
:func:`quadmpc.world.perturbed_world` turn it into the plant and world of a run. It also
reads the ``[disturbance]`` and ``[mismatch]`` tables of a scenario file
(:func:`quadmpc.config.perturbation.perturbation_from_dict`).

All randomness is seeded: gust realisations come from ``Wind.seed``, sensor noise from the
generator the simulator builds from ``World.seed``. Frame: NED (z down), SI units.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NoReturn

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.argcheck import bounded_float
from quadmpc.vehicles.model import NX, PSI, Quadrotor, wrap_angle
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.world.forces import ConstantDisturbance, DisturbanceSum, Wind, vector3

__all__ = [
    "ModelMismatch",
    "Perturbation",
    "SensorNoise",
    "WeakMotor",
]

Array = NDArray[np.float64]
DisturbanceFn = Callable[[float, Array], tuple[ArrayLike, ArrayLike]]
MeasurementFn = Callable[[float, Array, np.random.Generator], Array]


# --------------------------------------------------------------------------- plant changes
@dataclass(frozen=True, eq=False)
class ModelMismatch:
    """The true vehicle's mass and inertia relative to the controller's model.

    Parameters
    ----------
    mass_scale : float
        ``m_plant = mass_scale · m_model`` (1.2: a 20 % heavier vehicle, e.g. a payload), in
        [0.01, 100] (a scenario's ``[mismatch]`` table allows [0.1, 10]).
    inertia_scale : float or 3 floats
        ``I_plant = inertia_scale ⊙ (Ix, Iy, Iz)_model``, each in [0.01, 100].
    """

    mass_scale: float = 1.0
    inertia_scale: ArrayLike = 1.0

    def __post_init__(self) -> None:
        m = bounded_float("ModelMismatch.mass_scale", self.mass_scale, 0.01, 100.0)
        object.__setattr__(self, "mass_scale", m)
        s = vector3(self.inertia_scale, "ModelMismatch.inertia_scale", positive=True)
        for v in np.asarray(s, float).reshape(-1):
            bounded_float("ModelMismatch.inertia_scale", float(v), 0.01, 100.0)
        object.__setattr__(self, "inertia_scale", s)

    @property
    def is_identity(self) -> bool:
        """True if the plant equals the model."""
        return self.mass_scale == 1.0 and bool(np.all(np.asarray(self.inertia_scale) == 1.0))

    def apply(self, params: QuadrotorParams) -> QuadrotorParams:
        """The plant's parameters, given the controller's model ``params``."""
        s = np.asarray(self.inertia_scale, float)
        return params.with_(m=params.m * self.mass_scale, Ix=params.Ix * float(s[0]),
                            Iy=params.Iy * float(s[1]), Iz=params.Iz * float(s[2]))


@dataclass(frozen=True)
class WeakMotor:
    """One rotor delivering only a fraction of its commanded thrust and reaction torque.

    Parameters
    ----------
    rotor : int
        Rotor index 0–3 (the order of the mixing matrix,
        :func:`quadmpc.vehicles.model.mixing_matrix`).
    effectiveness : float
        Fraction in (0, 1] of ``b ω²`` (and ``d ω²``) the rotor produces (0.65–1 in the
        Monte-Carlo campaign).
    """

    rotor: int = 0
    effectiveness: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.rotor, bool) or not isinstance(self.rotor, (int, np.integer)) \
                or not 0 <= int(self.rotor) <= 3:
            raise ValueError(f"WeakMotor.rotor must be an integer 0..3, got {self.rotor!r}")
        e = float(self.effectiveness)
        if not (math.isfinite(e) and 0 < e <= 1):
            raise ValueError(
                f"WeakMotor.effectiveness must be in (0, 1], got {self.effectiveness!r}")
        object.__setattr__(self, "rotor", int(self.rotor))
        object.__setattr__(self, "effectiveness", e)

    def vector(self) -> Array:
        """Per-rotor effectiveness (4,) for ``Actuators(effectiveness=...)``."""
        v = np.ones(4)
        v[self.rotor] = self.effectiveness
        return v


# --------------------------------------------------------------------------- sensing
@dataclass(frozen=True, eq=False)
class SensorNoise:
    """Zero-mean white Gaussian noise on the state the controller sees.

    Parameters
    ----------
    angle_std : float
        Standard deviation on φ, θ, ψ [rad].
    rate_std : float
        On p, q, r [rad/s].
    velocity_std : float
        On vx, vy, vz [m/s].
    position_std : float
        On x, y, z [m].
    """

    angle_std: float = 0.0
    rate_std: float = 0.0
    velocity_std: float = 0.0
    position_std: float = 0.0

    def __post_init__(self) -> None:
        for name in ("angle_std", "rate_std", "velocity_std", "position_std"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"SensorNoise.{name} must be >= 0, got {v!r}")
            object.__setattr__(self, name, v)

    @property
    def std(self) -> Array:
        """Standard deviation per state (12,) in the eq. 9 order."""
        return np.repeat([self.angle_std, self.rate_std, self.velocity_std,
                          self.position_std], 3).astype(float)

    @property
    def is_zero(self) -> bool:
        """True if no noise is added."""
        return bool(np.all(self.std == 0))

    def __call__(self, t: float, x: Array, rng: np.random.Generator) -> Array:
        """Measured state (12,): ``x + σ ⊙ n`` with ``n ~ N(0, I)`` from ``rng``; ψ wrapped."""
        std = self.__dict__.get("_std_cache")
        if std is None:  # the frozen dataclass's std, formed once
            std = self.__dict__["_std_cache"] = self.std
        xm = np.asarray(x, float) + std * rng.standard_normal(NX)
        xm[PSI] = wrap_angle(float(xm[PSI]))
        return xm


# --------------------------------------------------------------------------- bundle
@dataclass(frozen=True, eq=False)
class Perturbation:
    """Everything that makes the true world differ from the controller's model.

    Parameters
    ----------
    wind : Wind, optional
    force : ConstantDisturbance, optional
        Extra constant force/torque.
    mismatch : ModelMismatch
        Plant mass/inertia relative to the model.
    weak_motor : WeakMotor, optional
    motor_tau : float, optional
        First-order rotor lag [s] (``None``: the scenario's own setting).
    noise : SensorNoise, optional
    seed : int
        Seed of the sensor noise (the run's ``World(seed=...)``).
    """

    wind: Wind | None = None
    force: ConstantDisturbance | None = None
    mismatch: ModelMismatch = field(default_factory=ModelMismatch)
    weak_motor: WeakMotor | None = None
    motor_tau: float | None = None
    noise: SensorNoise | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.motor_tau is not None:
            tau = float(self.motor_tau)
            if not (math.isfinite(tau) and tau > 0):
                raise ValueError(f"Perturbation.motor_tau must be > 0 [s], got {tau!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"Perturbation.seed must be an integer, got {self.seed!r}")

    @property
    def is_nominal(self) -> bool:
        """True if nothing is perturbed."""
        return (self.wind is None and self.force is None and self.mismatch.is_identity
                and self.weak_motor is None and self.motor_tau is None
                and (self.noise is None or self.noise.is_zero))

    def disturbance(self) -> DisturbanceFn | None:
        """The combined ``disturbance(t, x)`` callable, or ``None``."""
        parts: list[DisturbanceFn] = [p for p in (self.wind, self.force) if p is not None]
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else DisturbanceSum(tuple(parts))

    def measurement(self) -> MeasurementFn | None:
        """The ``measurement(t, x, rng)`` callable, or ``None``."""
        return None if self.noise is None or self.noise.is_zero else self.noise

    def plant(self, model_params: QuadrotorParams) -> Quadrotor:
        """The true plant, given the controller's model parameters."""
        return Quadrotor(self.mismatch.apply(model_params))

    def sim_kwargs(self) -> NoReturn:
        """Removed with the keywords of the former :func:`quadmpc.simulate` interface.

        Raises
        ------
        TypeError
            Always; fly ``perturbed_plant(perturbation, params)`` with
            ``world=perturbed_world(perturbation)`` (both in :mod:`quadmpc.world`).
        """
        raise TypeError("Perturbation.sim_kwargs() is removed: simulate() takes "
                        "plant=quadmpc.world.perturbed_plant(perturbation, params) and "
                        "world=quadmpc.world.perturbed_world(perturbation)")

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly description (for run metadata)."""
        out: dict[str, Any] = {"seed": int(self.seed)}
        if self.wind is not None:
            w = self.wind
            out["wind"] = {"velocity": np.asarray(w.velocity).tolist(),
                           "gust_std": np.asarray(w.gust_std).tolist(),
                           "gust_timescale": w.gust_timescale,
                           "drag_coefficient": np.asarray(w.drag_coefficient).tolist(),
                           "air_relative": w.air_relative, "seed": int(w.seed)}
        if self.force is not None:
            out["force"] = np.asarray(self.force.force).tolist()
            out["torque"] = np.asarray(self.force.torque).tolist()
        out["mass_scale"] = self.mismatch.mass_scale
        out["inertia_scale"] = np.asarray(self.mismatch.inertia_scale).tolist()
        if self.weak_motor is not None:
            out["weak_motor"] = {"rotor": self.weak_motor.rotor,
                                 "effectiveness": self.weak_motor.effectiveness}
        if self.motor_tau is not None:
            out["motor_tau"] = self.motor_tau
        if self.noise is not None:
            out["noise_std"] = self.noise.std.tolist()
        return out
