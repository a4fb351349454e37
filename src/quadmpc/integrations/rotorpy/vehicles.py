"""RotorPy vehicles ↔ :class:`~quadmpc.vehicles.params.QuadrotorParams`, and RotorPy's rotor
allocation.

RotorPy describes a vehicle by a ``quad_params`` dict (mass, inertia, rotor positions and spin
directions in its forward-left-up body frame, thrust coefficient ``k_eta``, yaw-moment
coefficient ``k_m``, rotor speed limits, motor time constant ``tau_m``, aerodynamic
coefficients). :func:`params_from_rotorpy` maps one to the package's parameters
(:meth:`QuadrotorParams.from_rotors <quadmpc.vehicles.params.QuadrotorParams.from_rotors>`: frame,
arm length, rotor limits, motor lag and the linear rotor drag at hover);
:func:`rotorpy_params` maps the package's parameters back to a RotorPy dict, so that any
package vehicle (:mod:`quadmpc.vehicles`) can fly in RotorPy.

Rotor numbering: the package numbers its rotors by angle from the nose towards the
right (:mod:`quadmpc.vehicles.params`); RotorPy numbers them from the front-left rotor
towards the right, so the package's rotors 1–4 are RotorPy's ``r2, r3, r4, r1`` on both
the "x" and the "+" frame.
:func:`rotor_order` finds this order from the geometry of any RotorPy quadrotor;
:func:`rotor_speeds_to_package` and :func:`rotor_speeds_to_rotorpy` reorder speed vectors.
"""

from __future__ import annotations

import copy
import importlib
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.integrations.rotorpy.conventions import body_to_rotorpy
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.presets import rotor_drag_at_hover

__all__ = [
    "INSTANT_MOTOR_TAU",
    "VEHICLES",
    "allocation_matrix",
    "arm_length",
    "hover_rotor_speeds",
    "inputs_to_rotor_speeds",
    "params_from_rotorpy",
    "rotor_frame",
    "rotor_order",
    "rotor_speeds_to_inputs",
    "rotor_speeds_to_package",
    "rotor_speeds_to_rotorpy",
    "rotorpy_params",
    "rotorpy_vehicle",
    "vehicle_names",
]

Array = NDArray[np.float64]

VEHICLES: dict[str, str] = {
    "crazyflie2": "rotorpy.vehicles.crazyflie_params",
    "crazyflie_brushless": "rotorpy.vehicles.crazyfliebrushless_params",
    "hummingbird": "rotorpy.vehicles.hummingbird_params",
    "px4_quadx": "rotorpy.vehicles.px4_sihsim_quadx_params",
}
"""Vehicle name → RotorPy module holding its ``quad_params``."""

INSTANT_MOTOR_TAU = 1e-3
"""Motor time constant [s] that stands in for an instant rotor (RotorPy always models a lag):
:func:`rotorpy_params` uses it for parameters without ``motor_tau``."""

_ALIASES = {"crazyflie": "crazyflie2"}

_REQUIRED = ("mass", "Ixx", "Iyy", "Izz", "num_rotors", "rotor_pos", "rotor_directions",
             "k_eta", "k_m", "rotor_speed_min", "rotor_speed_max", "tau_m")


def vehicle_names() -> list[str]:
    """Names accepted by :func:`rotorpy_vehicle` (``crazyflie`` is an alias of ``crazyflie2``)."""
    return sorted(VEHICLES)


def rotorpy_vehicle(name: str) -> dict[str, Any]:
    """A copy of RotorPy's ``quad_params`` for a named vehicle.

    Parameters
    ----------
    name : str
        One of :func:`vehicle_names` (or ``"crazyflie"``).

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones).
    """
    key = _ALIASES.get(str(name), str(name))
    if key not in VEHICLES:
        raise ValueError(f"vehicle must be one of {vehicle_names()}, got {name!r}")
    module = importlib.import_module(VEHICLES[key])
    params: dict[str, Any] = copy.deepcopy(module.quad_params)
    return params


def _check(quad_params: Any) -> dict[str, Any]:
    if not isinstance(quad_params, dict):
        raise TypeError(f"quad_params must be a RotorPy parameter dict, got "
                        f"{type(quad_params).__name__}")
    missing = [k for k in _REQUIRED if k not in quad_params]
    if missing:
        raise ValueError(f"quad_params lacks RotorPy keys {missing}")
    if int(quad_params["num_rotors"]) != 4 or len(quad_params["rotor_pos"]) != 4:
        raise ValueError(f"only quadrotors are supported; quad_params has "
                         f"{quad_params['num_rotors']} rotors")
    return quad_params


def _positions(quad_params: dict[str, Any]) -> Array:
    return np.array([np.asarray(v, dtype=float).reshape(3) for v in
                     quad_params["rotor_pos"].values()])


def rotor_frame(quad_params: dict[str, Any], tol: float = 1e-6) -> str:
    """Layout of a RotorPy quadrotor: ``"x"`` (rotors at 45° off the axes) or ``"+"`` (on them).

    Raises
    ------
    ValueError
        If the rotors are not at one distance from the centre in the body plane at 90°
        spacing, in either layout.
    """
    pos = _positions(_check(quad_params))
    r = np.hypot(pos[:, 0], pos[:, 1])
    if np.any(np.abs(pos[:, 2]) > tol * max(1.0, r.max())) or np.ptp(r) > tol * r.max():
        raise ValueError("rotors must lie in the body x-y plane at one distance from the "
                         f"centre; got positions {pos.tolist()}")
    ang = np.degrees(np.arctan2(pos[:, 1], pos[:, 0])) % 90.0
    if np.all(np.minimum(np.abs(ang - 45.0), 90.0) < 1e-3):
        return "x"
    if np.all(np.minimum(ang, 90.0 - ang) < 1e-3):
        return "+"
    raise ValueError(f"rotor layout is neither 'x' nor '+': angles {ang.tolist()} deg")


def arm_length(quad_params: dict[str, Any]) -> float:
    """Distance from the centre of mass to each rotor axis [m]."""
    pos = _positions(_check(quad_params))
    return float(np.mean(np.hypot(pos[:, 0], pos[:, 1])))


def rotor_order(quad_params: dict[str, Any], tol_deg: float = 1e-3) -> tuple[int, ...]:
    """Where each of the package's rotors 1–4 is in a RotorPy vehicle's rotor list.

    Parameters
    ----------
    quad_params : dict
        A RotorPy quadrotor ("x" or "+" frame, :func:`rotor_frame`).
    tol_deg : float
        Angular tolerance [deg] of the match.

    Returns
    -------
    tuple of 4 int
        ``order[i]`` is the index (0–3, in ``rotor_pos`` order) of the RotorPy rotor that is
        the package's rotor ``i + 1``; ``(1, 2, 3, 0)`` for RotorPy's own presets.

    Raises
    ------
    ValueError
        For a layout the package cannot express: rotors off its positions, or spin directions
        mirrored with respect to :mod:`quadmpc.vehicles.params` (rotor 1 turning clockwise seen from
        above).
    """
    qp = _check(quad_params)
    frame = rotor_frame(qp)
    pos = _positions(qp)
    ang_rp = np.degrees(np.arctan2(-pos[:, 1], pos[:, 0]))  # FRD angle: from the nose to the right
    ref = QuadrotorParams(frame=frame).rotor_positions
    order: list[int] = []
    for x, y in ref:
        a = math.degrees(math.atan2(float(y), float(x)))
        diff = np.abs((ang_rp - a + 180.0) % 360.0 - 180.0)
        j = int(np.argmin(diff))
        if diff[j] > tol_deg or j in order:
            raise ValueError(f"rotor positions {pos.tolist()} do not match the package's "
                             f"{frame!r} layout")
        order.append(j)
    dirs = np.asarray(qp["rotor_directions"], dtype=float).reshape(-1)
    spins = QuadrotorParams().rotor_spins
    # RotorPy's reaction torque k_m * dir is about body z up; the package's spin is about z down
    if not np.array_equal(-dirs[order], spins):
        raise ValueError(f"rotor_directions {dirs.tolist()} are mirrored with respect to the "
                         "package's layout (its rotor 1 turns anticlockwise seen from above); "
                         "such a vehicle has no QuadrotorParams equivalent")
    return tuple(order)


def rotor_speeds_to_package(quad_params: dict[str, Any], omega: ArrayLike) -> Array:
    """Rotor speeds (..., 4) in RotorPy's rotor order → the package's order (rotors 1–4)."""
    om = np.asarray(omega, dtype=float)
    if om.shape[-1:] != (4,):
        raise ValueError(f"omega has shape {om.shape}; expected (..., 4)")
    return om[..., list(rotor_order(quad_params))].copy()


def rotor_speeds_to_rotorpy(quad_params: dict[str, Any], omega: ArrayLike) -> Array:
    """Rotor speeds (..., 4) in the package's order → RotorPy's (inverse of
    :func:`rotor_speeds_to_package`)."""
    om = np.asarray(omega, dtype=float)
    if om.shape[-1:] != (4,):
        raise ValueError(f"omega has shape {om.shape}; expected (..., 4)")
    out = np.empty_like(om)
    out[..., list(rotor_order(quad_params))] = om
    return out


def params_from_rotorpy(quad_params: dict[str, Any], g: float = 9.81) -> QuadrotorParams:
    """The package's parameters for a RotorPy vehicle.

    Parameters
    ----------
    quad_params : dict
        RotorPy ``quad_params`` (e.g. :func:`rotorpy_vehicle` ``("crazyflie2")``).
    g : float
        Gravity [m/s²] (RotorPy uses 9.81).

    Returns
    -------
    QuadrotorParams
        Built with :meth:`~quadmpc.vehicles.params.QuadrotorParams.from_rotors`: ``mass``, the
        principal moments ``Ixx, Iyy, Izz``, ``frame`` (:func:`rotor_frame`), ``L`` = the
        arm length (centre to rotor axis), ``b`` = ``k_eta``, ``d`` = ``k_m``,
        ``omega_min``/``omega_max`` = ``rotor_speed_min``/``rotor_speed_max``,
        ``motor_tau`` = ``tau_m`` and ``drag`` = RotorPy's rotor drag (``k_d``, ``k_z``) to
        first order at hover (:func:`quadmpc.vehicles.rotor_drag_at_hover`). The arm length
        is rounded to 10 significant digits (RotorPy's presets write √½ to 11). For RotorPy's
        Crazyflie and Hummingbird this is the package's preset of the same name
        (:func:`quadmpc.vehicles.get`), to rounding. Not carried over (no field): products of
        inertia, the quadratic parasitic drag ``c_Dx, c_Dy, c_Dz``, translational lift
        ``k_h`` and flapping ``k_flap`` (all zero to first order at hover).

    Raises
    ------
    ValueError
        For a non-quadrotor, a layout the package cannot express (:func:`rotor_order`) or
        values :class:`~quadmpc.vehicles.params.QuadrotorParams` rejects.
    """
    qp = _check(quad_params)
    frame = rotor_frame(qp)
    rotor_order(qp)
    try:
        mass, k_eta = float(qp["mass"]), float(qp["k_eta"])
        drag = rotor_drag_at_hover(mass, k_eta, float(qp.get("k_d", 0.0)),
                                   float(qp.get("k_z", 0.0)), float(g))
        return QuadrotorParams.from_rotors(
            mass=mass, inertia=(float(qp["Ixx"]), float(qp["Iyy"]), float(qp["Izz"])),
            arm_length=float(f"{arm_length(qp):.10g}"), k_thrust=k_eta, k_torque=float(qp["k_m"]),
            omega_max=float(qp["rotor_speed_max"]), omega_min=float(qp["rotor_speed_min"]),
            frame=frame, motor_tau=float(qp["tau_m"]), drag=drag, g=float(g))
    except ValueError as exc:
        raise ValueError(f"quad_params cannot be mapped: {exc}") from exc


def rotorpy_params(params: QuadrotorParams | None = None, *, motor_tau: float | None = None,
                   drag: ArrayLike = (0.0, 0.0, 0.0), rotor_drag: float | None = None,
                   induced_inflow: float | None = None) -> dict[str, Any]:
    """A RotorPy ``quad_params`` dict for the package's parameters (either frame).

    Rotors sit where :attr:`QuadrotorParams.rotor_positions
    <quadmpc.vehicles.params.QuadrotorParams.rotor_positions>` puts them, listed in RotorPy's order
    (``r1`` … ``r4`` are the package's rotors 4, 1, 2, 3, as in RotorPy's presets), with
    RotorPy's spin directions, so RotorPy's allocation of the dict equals the package's mixing
    matrix with its columns in that order. ``params_from_rotorpy(rotorpy_params(p)) == p``
    (to rounding in ``drag``).

    Parameters
    ----------
    params : QuadrotorParams, optional
        Default: Bresciani 2008. A preset: :func:`quadmpc.vehicles.get`.
    motor_tau : float, optional
        Motor time constant [s] (RotorPy always models one); default ``params.motor_tau``
        or, when that is ``None``, :data:`INSTANT_MOTOR_TAU` (1 ms, a near-instant rotor).
    drag : 3 floats
        RotorPy's quadratic parasitic drag ``c_Dx, c_Dy, c_Dz`` [N/(m/s)²] (the package has
        no such field).
    rotor_drag, induced_inflow : float, optional
        RotorPy's ``k_d`` and ``k_z`` [kg/rad]; default: from ``params.drag``, the inverse of
        :func:`quadmpc.vehicles.rotor_drag_at_hover` (``k = drag / (4 ω_hover)``), which needs
        equal drag along body x and y.

    Raises
    ------
    ValueError
        Non-positive ``motor_tau``, bad ``drag``, or ``params.drag`` with ``kx != ky`` and no
        ``rotor_drag`` given.
    """
    prm = params or QuadrotorParams()
    tau = motor_tau if motor_tau is not None else (prm.motor_tau or INSTANT_MOTOR_TAU)
    if not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"motor_tau must be a positive time constant in seconds, got {tau!r}")
    cd = np.asarray(drag, dtype=float).reshape(-1)
    if cd.shape != (3,) or not np.all(np.isfinite(cd)) or np.any(cd < 0):
        raise ValueError(f"drag must be 3 non-negative coefficients, got {drag!r}")
    kx, ky, kz = prm.drag
    w_hover = prm.hover_rotor_speed
    if rotor_drag is None:
        if kx != ky:
            raise ValueError(f"params.drag {prm.drag!r} differs along body x and y; RotorPy's "
                             "rotor drag k_d is one number: pass rotor_drag=")
        rotor_drag = kx / (4.0 * w_hover)
    if induced_inflow is None:
        induced_inflow = kz / (4.0 * w_hover)
    for name, v in (("rotor_drag", rotor_drag), ("induced_inflow", induced_inflow)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a non-negative coefficient [kg/rad], got {v!r}")
    frd = prm.rotor_positions  # (4, 2) forward, right; package rotors 1-4
    spins = prm.rotor_spins
    order = (3, 0, 1, 2)  # r1..r4 = package rotors 4, 1, 2, 3
    return {
        "mass": prm.m, "Ixx": prm.Ix, "Iyy": prm.Iy, "Izz": prm.Iz,
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "num_rotors": 4,
        "rotor_pos": {f"r{k + 1}": np.array([float(frd[i, 0]), -float(frd[i, 1]) + 0.0, 0.0])
                      for k, i in enumerate(order)},
        # the package's spin is about body z down, RotorPy's direction about body z up
        "rotor_directions": np.array([-int(spins[i]) for i in order]),
        "rI": np.zeros(3),
        "c_Dx": float(cd[0]), "c_Dy": float(cd[1]), "c_Dz": float(cd[2]),
        "k_eta": prm.b, "k_m": prm.d, "k_d": float(rotor_drag), "k_z": float(induced_inflow),
        "k_h": 0.0, "k_flap": 0.0,
        "tau_m": float(tau), "rotor_speed_min": prm.omega_min,
        "rotor_speed_max": prm.omega_max, "motor_noise_std": 0.0,
        "k_w": 1.0, "k_v": 10.0, "kp_att": 544.0, "kd_att": 46.64,
    }


def allocation_matrix(quad_params: dict[str, Any]) -> Array:
    """RotorPy's map (4, 4) from rotor thrusts [N] to ``[thrust, Mx, My, Mz]`` (body FLU).

    Built exactly as RotorPy's ``Multirotor`` builds ``f_to_TM``: row 0 sums the thrusts,
    rows 1–2 are ``(r × e_z)`` for each rotor position ``r``, row 3 is
    ``k_m / k_eta`` times the spin directions.
    """
    qp = _check(quad_params)
    pos = _positions(qp)
    k = float(qp["k_m"]) / float(qp["k_eta"])
    arm = np.cross(pos, np.array([0.0, 0.0, 1.0]))[:, :2].T
    dirs = np.asarray(qp["rotor_directions"], dtype=float).reshape(1, -1)
    return np.vstack([np.ones((1, 4)), arm, k * dirs])


def inputs_to_rotor_speeds(quad_params: dict[str, Any], u: ArrayLike) -> Array:
    """Rotor speeds [rad/s] (4,) that realise a quadmpc input ``[ft, τx, τy, τz]`` (FRD).

    Thrusts from the inverse allocation, clipped to what the rotors can give
    (``rotor_speed_min`` … ``rotor_speed_max``), then ``ω = sqrt(f / k_eta)``.
    """
    qp = _check(quad_params)
    ua = np.asarray(u, dtype=float).reshape(-1)
    if ua.shape != (4,):
        raise ValueError(f"input u has shape {ua.shape}; expected (4,)")
    tm = np.concatenate([[ua[0]], body_to_rotorpy(ua[1:])])
    f = np.linalg.solve(allocation_matrix(qp), tm)
    k = float(qp["k_eta"])
    w_min, w_max = float(qp["rotor_speed_min"]), float(qp["rotor_speed_max"])
    return np.sqrt(np.clip(f / k, w_min**2, w_max**2))


def rotor_speeds_to_inputs(quad_params: dict[str, Any], omega: ArrayLike) -> Array:
    """quadmpc input ``[ft, τx, τy, τz]`` (4,) that rotor speeds ``omega`` [rad/s] deliver.

    Rotor thrust only (``k_eta ω²``); RotorPy's aerodynamic terms are not included.
    """
    qp = _check(quad_params)
    om = np.asarray(omega, dtype=float).reshape(-1)
    if om.shape != (4,):
        raise ValueError(f"omega has shape {om.shape}; expected (4,)")
    tm = allocation_matrix(qp) @ (float(qp["k_eta"]) * om**2)
    return np.concatenate([[tm[0]], body_to_rotorpy(tm[1:])])


def hover_rotor_speeds(quad_params: dict[str, Any], g: float = 9.81) -> Array:
    """Rotor speeds [rad/s] (4,) that hold the vehicle in hover (thrust ``m g``, no torque)."""
    qp = _check(quad_params)
    return inputs_to_rotor_speeds(qp, [float(qp["mass"]) * g, 0.0, 0.0, 0.0])
