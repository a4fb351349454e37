"""RotorPy vehicles ↔ :class:`~quadmpc.params.QuadrotorParams`, and RotorPy's rotor allocation.

RotorPy describes a vehicle by a ``quad_params`` dict (mass, inertia, rotor positions and spin
directions in its forward-left-up body frame, thrust coefficient ``k_eta``, yaw-moment
coefficient ``k_m``, rotor speed limits, motor time constant ``tau_m``, aerodynamic
coefficients). :func:`params_from_rotorpy` maps one to the package's parameters;
:func:`rotorpy_params` maps the package's parameters (a "+" frame,
:func:`quadmpc.model.mixing_matrix`) to a RotorPy dict, so that the package's own vehicle
can fly in RotorPy.

Today's :class:`~quadmpc.params.QuadrotorParams` knows only the "+" layout (arm ``L``).
For an "x" frame with arm length ``a`` the mapping sets ``L = √2 a``: the "+" vehicle with
the same largest single-axis roll/pitch torque at hover thrust. RotorPy's own allocation
(the real geometry) is what the commands go through (see
:mod:`quadmpc.integrations.rotorpy.controller`), so ``L`` matters only to the package's
rotor-derived input box and to its own plant.
"""

from __future__ import annotations

import copy
import importlib
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...params import QuadrotorParams
from .conventions import body_to_rotorpy

__all__ = [
    "VEHICLES",
    "allocation_matrix",
    "arm_length",
    "hover_rotor_speeds",
    "inputs_to_rotor_speeds",
    "params_from_rotorpy",
    "rotor_frame",
    "rotor_speeds_to_inputs",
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
        ``m`` = mass, ``Ix, Iy, Iz`` = the principal moments, ``b`` = ``k_eta``,
        ``d`` = ``k_m``, ``L`` = the arm length for a "+" frame and ``√2`` times it for an
        "x" frame (equal peak single-axis torque), ``omega_max`` = ``rotor_speed_max``,
        ``motor_tau`` = ``tau_m``. Products of inertia, ``rotor_speed_min`` and the
        aerodynamic coefficients have no field yet and are not carried over.

    Raises
    ------
    ValueError
        For a non-quadrotor, an unsupported layout or non-positive values.
    """
    qp = _check(quad_params)
    frame = rotor_frame(qp)
    a = arm_length(qp)
    try:
        return QuadrotorParams(
            m=float(qp["mass"]), Ix=float(qp["Ixx"]), Iy=float(qp["Iyy"]), Iz=float(qp["Izz"]),
            b=float(qp["k_eta"]), d=float(qp["k_m"]),
            L=a * math.sqrt(2.0) if frame == "x" else a, g=float(g),
            omega_max=float(qp["rotor_speed_max"]), motor_tau=float(qp["tau_m"]))
    except ValueError as exc:
        raise ValueError(f"quad_params cannot be mapped: {exc}") from exc


def rotorpy_params(params: QuadrotorParams | None = None, *, motor_tau: float | None = None,
                   drag: ArrayLike = (0.0, 0.0, 0.0), rotor_drag: float = 0.0,
                   induced_inflow: float = 0.0) -> dict[str, Any]:
    """A RotorPy ``quad_params`` dict for the package's ("+" frame) parameters.

    Rotors 1–4 sit where :func:`quadmpc.model.mixing_matrix` puts them (body FRD:
    rotor 1 right, 2 back, 3 left, 4 front, 1 and 3 turning so that their reaction torque is
    about +z down), so RotorPy's allocation equals the package's mixing matrix.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Default: Bresciani 2008.
    motor_tau : float, optional
        Motor time constant [s] (RotorPy always models one); default ``params.motor_tau``
        or, when that is ``None``, 1 ms (a near-instant rotor).
    drag : 3 floats
        Parasitic drag coefficients ``c_Dx, c_Dy, c_Dz`` [N/(m/s)²].
    rotor_drag, induced_inflow : float
        RotorPy's ``k_d`` and ``k_z`` [kg/rad].
    """
    prm = params or QuadrotorParams()
    tau = motor_tau if motor_tau is not None else (prm.motor_tau or 1e-3)
    if not (math.isfinite(tau) and tau > 0):
        raise ValueError(f"motor_tau must be a positive time constant in seconds, got {tau!r}")
    cd = np.asarray(drag, dtype=float).reshape(-1)
    if cd.shape != (3,) or not np.all(np.isfinite(cd)) or np.any(cd < 0):
        raise ValueError(f"drag must be 3 non-negative coefficients, got {drag!r}")
    L = prm.L
    frd = {"r1": (0.0, L, 0.0), "r2": (-L, 0.0, 0.0), "r3": (0.0, -L, 0.0), "r4": (L, 0.0, 0.0)}
    return {
        "mass": prm.m, "Ixx": prm.Ix, "Iyy": prm.Iy, "Izz": prm.Iz,
        "Ixy": 0.0, "Ixz": 0.0, "Iyz": 0.0,
        "num_rotors": 4,
        "rotor_pos": {k: body_to_rotorpy(np.array(v)) for k, v in frd.items()},
        # reaction torque of rotors 1, 3 is +d w about FRD z (down), i.e. -d w about FLU z
        "rotor_directions": np.array([-1, 1, -1, 1]),
        "rI": np.zeros(3),
        "c_Dx": float(cd[0]), "c_Dy": float(cd[1]), "c_Dz": float(cd[2]),
        "k_eta": prm.b, "k_m": prm.d, "k_d": float(rotor_drag), "k_z": float(induced_inflow),
        "k_h": 0.0, "k_flap": 0.0,
        "tau_m": float(tau), "rotor_speed_min": 0.0, "rotor_speed_max": prm.omega_max,
        "motor_noise_std": 0.0,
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
