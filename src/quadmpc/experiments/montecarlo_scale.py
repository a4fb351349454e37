"""How the sizes of a Monte-Carlo campaign scale with the vehicle that flies it.

The campaign's perturbations are stated for the paper's vehicle (1 kg, 0.24 m arm,
:func:`quadmpc.vehicles.get` ``("bresciani")``). On another vehicle every *absolute* size is
scaled so that the campaign keeps the same relative difficulty:

========================= ================================= ==============================
size                      unit                              on another vehicle
========================= ================================= ==============================
mass, inertia factors     relative                          unchanged
weak-motor effectiveness  relative                          unchanged
roll/pitch/yaw offsets    rad                               unchanged (angles)
wind and gust speeds      m/s (air speed)                   unchanged
gust time scale           s                                 unchanged
wind drag coefficient     N·s/m                             × ``m g / (m g)_ref``
constant force            N                                 × ``m g / (m g)_ref``
constant torque           N·m                               × ``m g a / (m g a)_ref``
position offsets          m                                 unchanged (the reference is
                                                            the same 1 m circle)
sensor noise              m, m/s, rad, rad/s                unchanged (a sensor property)
========================= ================================= ==============================

with ``m g`` the vehicle's weight [N] and ``a`` its roll/pitch moment arm [m]
(:attr:`~quadmpc.vehicles.params.QuadrotorParams.moment_arm`; the arm length in a ``+``
frame, the arm over √2 in an ``x`` frame). Scaling the drag coefficient with the weight keeps the
drag *acceleration* per m/s of air speed what it is on the paper's vehicle (0.3 s⁻¹ by default):
a 5 m/s wind pushes every vehicle with 1.5 m/s² at rest. On the paper's vehicle both factors
are exactly 1, so its campaign is the unscaled one exactly.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.world.disturbances import Perturbation
from quadmpc.world.forces import ConstantDisturbance

__all__ = ["VehicleScale"]


@dataclass(frozen=True)
class VehicleScale:
    """Factors from the paper's vehicle to another one.

    Attributes
    ----------
    force : float
        ``m g / (m g)_ref``: forces [N] and force-per-speed coefficients [N·s/m].
    torque : float
        ``m g a / (m g a)_ref``: torques [N·m].
    """

    force: float = 1.0
    torque: float = 1.0

    def __post_init__(self) -> None:
        for name in ("force", "torque"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0):
                raise ValueError(f"VehicleScale.{name} must be a finite number > 0, got {v!r}")

    @classmethod
    def of(cls, params: QuadrotorParams,
           reference: QuadrotorParams | None = None) -> VehicleScale:
        """The factors of vehicle ``params`` relative to ``reference`` (default: the paper's
        vehicle, :class:`~quadmpc.vehicles.params.QuadrotorParams` defaults)."""
        ref = reference if reference is not None else QuadrotorParams()
        weight, weight_ref = params.hover_thrust, ref.hover_thrust
        return cls(weight / weight_ref,
                   (weight * params.moment_arm) / (weight_ref * ref.moment_arm))

    def perturbation(self, perturbation: Perturbation) -> Perturbation:
        """``perturbation`` with its absolute sizes scaled (see the module docstring).

        The wind's drag coefficient and the constant force scale with :attr:`force`, the
        constant torque with :attr:`torque`; everything else is returned unchanged.
        """
        wind = perturbation.wind
        if wind is not None:
            c = np.asarray(wind.drag_coefficient, dtype=float) * self.force
            wind = dataclasses.replace(wind, drag_coefficient=c)
        const = perturbation.force
        if const is not None:
            const = ConstantDisturbance(np.asarray(const.force, dtype=float) * self.force,
                                        np.asarray(const.torque, dtype=float) * self.torque)
        return dataclasses.replace(perturbation, wind=wind, force=const)
