"""Vehicle presets: named :class:`~quadmpc.vehicles.params.QuadrotorParams` for real quadrotors.

=============== ======= ===== ============================================================
name            mass    frame source (every number: ``docs/parameters.md``)
=============== ======= ===== ============================================================
``bresciani``   1.0 kg  ``+`` Bresciani (2008); the package default and the paper's vehicle
``crazyflie2``  30 g    ``x`` Bitcraze Crazyflie 2.0/2.1 (Förster 2015; RotorPy 3.0.0)
``hummingbird`` 0.5 kg  ``x`` AscTec Hummingbird (RotorPy 3.0.0 and the sources it cites)
=============== ======= ===== ============================================================

The linear drag of the Crazyflie and the Hummingbird is RotorPy's rotor-drag ("H-force")
model taken to first order at hover: each rotor adds ``−ω_i K v`` with
``K = diag(k_d, k_d, k_z)`` [kg/rad], so the four rotors together give
``F_body ≈ −4 ω_hover K v_body``, i.e. ``drag = 4 ω_hover (k_d, k_d, k_z)`` [N·s/m]
(:func:`rotor_drag_at_hover`). RotorPy's quadratic parasitic drag and translational lift
vanish to first order at hover and are left out.

Examples
--------
>>> from quadmpc import vehicles
>>> vehicles.names()
['bresciani', 'crazyflie2', 'hummingbird']
>>> round(vehicles.get("crazyflie2").hover_rotor_speed)
1789
"""

from __future__ import annotations

import math
from collections.abc import Callable

from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["get", "is_paper_vehicle", "names", "recommended_dt", "rotor_drag_at_hover"]


def is_paper_vehicle(params: QuadrotorParams) -> bool:
    """True for the paper's model class: ``+`` frame, no motor lag, no rotor drag, no
    rotor-speed floor (the Bresciani parameters and any change of their masses, inertias and
    rotor coefficients). The MPC's ``"auto"`` limits and weights are the paper's on it."""
    return (params.frame == "+" and params.motor_tau is None
            and not any(params.drag) and params.omega_min == 0.0)


def recommended_dt(params: QuadrotorParams) -> float:
    """Controller sample time [s] for a vehicle: 0.05 s on the paper's vehicle (its studies'
    Ts), 0.02 s on any other (the Crazyflie's attitude loop with its 72 ms motor lag needs
    it; ``docs/vehicles.md``)."""
    return 0.05 if is_paper_vehicle(params) else 0.02


def rotor_drag_at_hover(
    mass: float, k_thrust: float, k_d: float, k_z: float, g: float = 9.81
) -> tuple[float, float, float]:
    """Linear body-frame drag of four rotors at hover from per-rotor drag coefficients.

    Parameters
    ----------
    mass : float
        Vehicle mass [kg].
    k_thrust : float
        Rotor thrust coefficient [N/(rad/s)²].
    k_d, k_z : float
        In-plane and axial rotor drag coefficients [N/(rad/s · m/s)] = [kg/rad]: a rotor
        at speed ω moving at ``v`` (its own axes) feels ``−ω diag(k_d, k_d, k_z) v``.
    g : float
        Gravitational acceleration [m/s²].

    Returns
    -------
    tuple of 3 floats
        ``4 ω_hover (k_d, k_d, k_z)`` [N·s/m] with ``ω_hover = sqrt(m g / (4 k_thrust))``.
    """
    w = math.sqrt(mass * g / (4.0 * k_thrust))
    return (4.0 * w * k_d, 4.0 * w * k_d, 4.0 * w * k_z)


def _bresciani() -> QuadrotorParams:
    return QuadrotorParams()


def _crazyflie2() -> QuadrotorParams:
    mass, k_thrust = 0.03, 2.3e-8
    return QuadrotorParams.from_rotors(
        mass=mass, inertia=(1.43e-5, 1.43e-5, 2.89e-5), arm_length=0.043,
        k_thrust=k_thrust, k_torque=7.8e-10, omega_min=0.0, omega_max=2500.0, frame="x",
        motor_tau=0.072, drag=rotor_drag_at_hover(mass, k_thrust, 10.2506e-07, 7.553e-07),
    )


def _hummingbird() -> QuadrotorParams:
    mass, k_thrust = 0.5, 5.57e-06
    return QuadrotorParams.from_rotors(
        mass=mass, inertia=(3.65e-3, 3.68e-3, 7.03e-3), arm_length=0.17,
        k_thrust=k_thrust, k_torque=1.36e-07, omega_min=0.0, omega_max=1500.0, frame="x",
        motor_tau=0.005, drag=rotor_drag_at_hover(mass, k_thrust, 1.19e-04, 2.32e-04),
    )


_PRESETS: dict[str, Callable[[], QuadrotorParams]] = {
    "bresciani": _bresciani,
    "crazyflie2": _crazyflie2,
    "hummingbird": _hummingbird,
}


def names() -> list[str]:
    """Names of the vehicle presets, sorted."""
    return sorted(_PRESETS)


def get(name: str) -> QuadrotorParams:
    """The parameter set of a named vehicle.

    Parameters
    ----------
    name : str
        One of :func:`names` (case-sensitive).

    Returns
    -------
    QuadrotorParams

    Raises
    ------
    ValueError
        Unknown name (the message lists the known ones).
    """
    if not isinstance(name, str) or name not in _PRESETS:
        raise ValueError(f"unknown vehicle {name!r}; expected one of {names()}")
    return _PRESETS[name]()
