"""Physical parameters of the quadrotor.

All quantities are SI. The defaults are those of Bresciani (2008), the source of the
paper's PID gains, because the paper itself gives no parameters (design erratum 5).

Frame: the model is written in the paper's frame, which is NED (z points down, so
gravity is ``+g`` along z; see :mod:`quadmpc.model`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

__all__ = ["BRESCIANI", "QuadrotorParams"]


@dataclass(frozen=True)
class QuadrotorParams:
    """Frozen quadrotor parameter set (SI units).

    Parameters
    ----------
    m : float
        Mass [kg].
    Ix, Iy, Iz : float
        Principal moments of inertia about the body x, y, z axes [kg·m²].
    b : float
        Rotor thrust coefficient: thrust of one rotor is ``b ω²`` [N·s²].
    d : float
        Rotor drag (reaction torque) coefficient: torque is ``d ω²`` [N·m·s²].
    L : float
        Distance from the rotor axis to the vehicle's centre line [m].
    g : float
        Gravitational acceleration [m/s²].
    omega_max : float
        Maximum rotor speed [rad/s]. The default 400 rad/s (≈ 3820 rpm) is our choice (the
        paper gives none): hover needs 212.7 rad/s, so the maximum thrust is 34.7 N, a
        thrust-to-weight ratio of about 3.5. That covers the paper's Table I thrust deviation
        of +10 N (−10 N is below zero thrust, so the floor is −m g = −9.81 N) and its
        roll/pitch torque bound of 1.625 N·m (peak ``b L ω_max² = 2.08 N·m`` with extra
        thrust; 1.18 N·m at exactly hover thrust). Table I's yaw torque bound is not
        realisable by any rotor limit near this one: ``2 d ω_max² = 0.35 N·m``. See
        ``docs/parameters.md``.
    motor_tau : float or None
        Time constant of an optional first-order motor lag on the rotor speeds [s]; ``None``
        means the rotors follow their commands instantly (the paper's assumption).
    """

    m: float = 1.0  # kg
    Ix: float = 8.1e-3  # kg m^2
    Iy: float = 8.1e-3  # kg m^2
    Iz: float = 14.2e-3  # kg m^2
    b: float = 54.2e-6  # N s^2 (thrust per rotor = b * omega^2)
    d: float = 1.1e-6  # N m s^2 (reaction torque per rotor = d * omega^2)
    L: float = 0.24  # m
    g: float = 9.81  # m/s^2
    omega_max: float = 400.0  # rad/s
    motor_tau: float | None = None  # s

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "motor_tau" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(
                    f"QuadrotorParams.{f.name} must be a real number, got {value!r}"
                )
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(
                    f"QuadrotorParams.{f.name} must be a finite positive number, got {value!r}"
                )

    @property
    def hover_thrust(self) -> float:
        """Collective thrust that balances gravity, ``m g`` [N]."""
        return self.m * self.g

    @property
    def hover_rotor_speed(self) -> float:
        """Rotor speed at hover, ``sqrt(m g / (4 b))`` [rad/s]."""
        return math.sqrt(self.m * self.g / (4.0 * self.b))

    def with_(self, **changes: Any) -> QuadrotorParams:
        """Return a copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(
                f"unknown QuadrotorParams field(s) {sorted(unknown)}; "
                f"expected some of {[f.name for f in fields(self)]}"
            )
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary of the fields (for JSON metadata)."""
        return asdict(self)


BRESCIANI = QuadrotorParams()
"""The default parameter set (Bresciani 2008, with our rotor-speed limit)."""
