"""Physical parameters of the quadrotor.

All quantities are SI. The defaults are those of Bresciani (2008), the source of the
paper's PID gains, because the paper itself gives no parameters (design erratum 5).
Other vehicles are in :mod:`quadmpc.vehicles`; :meth:`QuadrotorParams.from_rotors` builds a
parameter set from rotor data (mass, inertia, arm length, rotor coefficients, frame).

Frame: the model is written in the paper's frame, which is NED (z points down, so
gravity is ``+g`` along z; see :mod:`quadmpc.vehicles.model`). The body frame is forward-right-down:
body x points forward, body y to the right, body z down.

Rotor layout
------------
Rotors are numbered 1–4 (indices 0–3 in arrays). Rotor ``i`` sits at the angle
``α_i = 90° · i`` measured from body x towards body y (``+`` frame: right, rear, left,
front), or ``α_i = 90° · i − 45°`` in the ``x`` frame (front-right, rear-right, rear-left,
front-left), at distance ``L`` (the arm length, centre to rotor axis) from the centre.
Rotors 1 and 3 have spin sign ``+1`` (their reaction torque is ``+d ω²`` about body z, i.e.
they turn anticlockwise seen from above), rotors 2 and 4 have ``−1``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["BRESCIANI", "FRAMES", "UPPER_BOUNDS", "QuadrotorParams"]

FRAMES: tuple[str, ...] = ("+", "x")
"""Supported rotor layouts (see the module docstring)."""

# unit position of rotor i (body x, body y) in each frame, exact in floating point for "+"
_S = math.sqrt(0.5)
_UNIT_POSITIONS: dict[str, tuple[tuple[float, float], ...]] = {
    "+": ((0.0, 1.0), (-1.0, 0.0), (0.0, -1.0), (1.0, 0.0)),
    "x": ((_S, _S), (-_S, _S), (-_S, -_S), (_S, -_S)),
}
_SPINS: tuple[float, ...] = (1.0, -1.0, 1.0, -1.0)
_NUMBERS = ("m", "Ix", "Iy", "Iz", "b", "d", "L", "g", "omega_max")

UPPER_BOUNDS: dict[str, float] = {
    "m": 1e4, "Ix": 1e4, "Iy": 1e4, "Iz": 1e4, "b": 1.0, "d": 1.0, "L": 100.0, "g": 1e3,
    "omega_max": 1e5, "motor_tau": 10.0,
}
"""Largest value accepted per field (kg, kg·m², N·s², N·m·s², m, m/s², rad/s, s): far beyond
any multirotor, so absurd values fail when the parameters are made, not as overflows in a
run."""


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"QuadrotorParams.{name} must be a real number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"QuadrotorParams.{name} must be a finite number, got {value!r}")
    return float(value)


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
        Arm length: distance from the vehicle's centre to each rotor axis [m], in both
        frames. In an ``x`` frame the roll and pitch moment arm of each rotor is ``L/√2``.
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
    frame : {"+", "x"}
        Rotor layout (see the module docstring); ``"+"`` is the paper's (Bresciani's).
    omega_min : float
        Minimum rotor speed [rad/s], ``0 ≤ omega_min < omega_max`` (idle speed of the
        motors; 0 for the paper's vehicle).
    drag : tuple of 3 floats
        Linear body-frame drag coefficients ``(kx, ky, kz)`` [N·s/m]: the drag force is
        ``F_body = −diag(kx, ky, kz) v_body``, with ``v_body`` the velocity in body axes.
        ``(0, 0, 0)`` (the paper's model) means no drag.

    Raises
    ------
    ValueError
        A field that is not a real number, not finite, not positive (``omega_min`` and
        ``drag`` may be zero), an unknown frame, ``omega_min ≥ omega_max``, or rotor limits
        between which the vehicle cannot hover; the message names the field.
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
    frame: str = "+"
    omega_min: float = 0.0  # rad/s
    drag: tuple[float, float, float] = (0.0, 0.0, 0.0)  # N s/m, body frame

    def __post_init__(self) -> None:
        for name in _NUMBERS:
            if _real(name, getattr(self, name)) <= 0.0:
                raise ValueError(
                    f"QuadrotorParams.{name} must be a finite positive number, "
                    f"got {getattr(self, name)!r}"
                )
        if self.motor_tau is not None and _real("motor_tau", self.motor_tau) <= 0.0:
            raise ValueError(
                "QuadrotorParams.motor_tau must be a finite positive number or None, "
                f"got {self.motor_tau!r}"
            )
        for name, hi in UPPER_BOUNDS.items():
            v = getattr(self, name)
            if v is not None and v > hi:
                raise ValueError(f"QuadrotorParams.{name} must be at most {hi:g}, got {v!r}")
        if not isinstance(self.frame, str) or self.frame not in FRAMES:
            raise ValueError(
                f"QuadrotorParams.frame must be one of {list(FRAMES)}, got {self.frame!r}"
            )
        if _real("omega_min", self.omega_min) < 0.0 or self.omega_min >= self.omega_max:
            raise ValueError(
                "QuadrotorParams.omega_min must satisfy 0 <= omega_min < omega_max "
                f"({self.omega_max!r} rad/s), got {self.omega_min!r}"
            )
        drag = self.drag
        if isinstance(drag, (str, bytes)) or not hasattr(drag, "__len__") or len(drag) != 3:
            raise ValueError(
                f"QuadrotorParams.drag must be 3 numbers (kx, ky, kz) [N s/m], got {drag!r}"
            )
        values = tuple(_real("drag", v) for v in drag)
        if any(v < 0.0 for v in values):
            raise ValueError(
                f"QuadrotorParams.drag must be non-negative (N s/m), got {drag!r}"
            )
        object.__setattr__(self, "drag", values)
        w_hover = self.hover_rotor_speed
        if not self.omega_min < w_hover < self.omega_max:
            raise ValueError(
                f"QuadrotorParams.omega_max ({self.omega_max!r} rad/s) and omega_min "
                f"({self.omega_min!r} rad/s) must bracket the hover rotor speed "
                f"sqrt(m g / (4 b)) = {w_hover:.6g} rad/s, else the vehicle cannot hover"
            )

    # ------------------------------------------------------------------ builders
    @classmethod
    def from_rotors(
        cls,
        *,
        mass: float,
        inertia: tuple[float, float, float],
        arm_length: float,
        k_thrust: float,
        k_torque: float,
        omega_max: float,
        omega_min: float = 0.0,
        frame: str = "x",
        motor_tau: float | None = None,
        drag: tuple[float, float, float] = (0.0, 0.0, 0.0),
        g: float = 9.81,
    ) -> QuadrotorParams:
        """Parameter set from rotor data, in the units of a data sheet or identification.

        Parameters
        ----------
        mass : float
            Mass [kg].
        inertia : 3 floats
            Principal moments of inertia ``(Ix, Iy, Iz)`` [kg·m²].
        arm_length : float
            Centre of the vehicle to each rotor axis [m] (becomes ``L``).
        k_thrust : float
            Thrust per rotor over squared rotor speed [N/(rad/s)²] (becomes ``b``).
        k_torque : float
            Reaction torque per rotor over squared rotor speed [N·m/(rad/s)²] (becomes ``d``).
        omega_max, omega_min : float
            Rotor speed limits [rad/s].
        frame : {"x", "+"}
            Rotor layout; most small quadrotors fly in ``"x"``.
        motor_tau : float or None
            First-order motor time constant [s].
        drag : 3 floats
            Linear body-frame drag ``(kx, ky, kz)`` [N·s/m].
        g : float
            Gravitational acceleration [m/s²].

        Returns
        -------
        QuadrotorParams
            Validated like the constructor (errors name the constructor's field).
        """
        try:
            ix, iy, iz = inertia
        except (TypeError, ValueError):
            raise ValueError(
                f"inertia must be 3 numbers (Ix, Iy, Iz) [kg m^2], got {inertia!r}"
            ) from None
        return cls(
            m=mass, Ix=ix, Iy=iy, Iz=iz, b=k_thrust, d=k_torque, L=arm_length, g=g,
            omega_max=omega_max, motor_tau=motor_tau, frame=frame, omega_min=omega_min,
            drag=drag,
        )

    # ----------------------------------------------------------------- derived
    @property
    def hover_thrust(self) -> float:
        """Collective thrust that balances gravity, ``m g`` [N]."""
        return self.m * self.g

    @property
    def hover_rotor_speed(self) -> float:
        """Rotor speed at hover, ``sqrt(m g / (4 b))`` [rad/s]."""
        return math.sqrt(self.m * self.g / (4.0 * self.b))

    @property
    def max_thrust(self) -> float:
        """Collective thrust with every rotor at ``omega_max``, ``4 b ω_max²`` [N]."""
        return 4.0 * self.b * self.omega_max**2

    @property
    def min_thrust(self) -> float:
        """Collective thrust with every rotor at ``omega_min``, ``4 b ω_min²`` [N]."""
        return 4.0 * self.b * self.omega_min**2

    @property
    def moment_arm(self) -> float:
        """Roll/pitch moment arm of one rotor [m]: ``L`` (``+`` frame) or ``L/√2`` (``x``)."""
        return self.L if self.frame == "+" else self.L * _S

    @property
    def rotor_positions(self) -> NDArray[np.float64]:
        """Rotor positions ``(x, y)`` in the body frame (forward, right) [m], shape (4, 2)."""
        return np.array(_UNIT_POSITIONS[self.frame]) * self.L

    @property
    def rotor_spins(self) -> NDArray[np.float64]:
        """Spin signs of the rotors, shape (4,): reaction torque ``spin · d ω²`` about body z."""
        return np.array(_SPINS)

    # ---------------------------------------------------------------- copies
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
        """Plain dictionary of the fields (for JSON metadata); ``drag`` as a list."""
        out = asdict(self)
        out["drag"] = list(self.drag)
        return out


BRESCIANI = QuadrotorParams()
"""The default parameter set (Bresciani 2008, with our rotor-speed limit)."""
