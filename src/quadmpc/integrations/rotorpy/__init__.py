"""Fly quadmpc controllers in RotorPy, convert its vehicles and trajectories, compare with SE3.

Needs the optional dependency RotorPy: ``pip install "quadmpc[rotorpy]"``. Nothing else in
quadmpc imports RotorPy.

* :mod:`~.conventions` — NED ↔ RotorPy's ENU frames, quaternions, body rates, yaw, inputs;
* :mod:`~.vehicles` — RotorPy ``quad_params`` ↔ :class:`~quadmpc.vehicles.params.QuadrotorParams`,
  RotorPy's rotor allocation;
* :mod:`~.references` — RotorPy trajectories as references (with preview) and back;
* :mod:`~.controller` — any quadmpc controller behind RotorPy's controller interface;
* :mod:`~.runner` — closed-loop flights returned as :class:`~quadmpc.sim.SimResult`, and
  RotorPy's SE3 controller on the same case.

See ``docs/rotorpy.md``.
"""

from __future__ import annotations

try:
    import rotorpy as _rotorpy  # noqa: F401
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "quadmpc.integrations.rotorpy needs RotorPy, which is not installed; install it with "
        'pip install "quadmpc[rotorpy]"') from exc

from quadmpc.integrations.rotorpy.controller import COMMANDS, RotorPyController
from quadmpc.integrations.rotorpy.conventions import (
    attitude_from_quaternion,
    body_to_rotorpy,
    enu_to_ned,
    inputs_from_rotorpy,
    inputs_to_rotorpy,
    quaternion_from_attitude,
    state_from_rotorpy,
    state_to_rotorpy,
    yaw_from_rotorpy,
    yaw_rate_from_rotorpy,
    yaw_rate_to_rotorpy,
    yaw_to_rotorpy,
)
from quadmpc.integrations.rotorpy.references import (
    FromRotorPy,
    ToRotorPy,
    as_reference,
    as_trajectory,
)
from quadmpc.integrations.rotorpy.runner import (
    resolve_vehicle,
    simulate_rotorpy,
    simulate_se3,
    steady_rmse,
    trimmed_state,
)
from quadmpc.integrations.rotorpy.safety import RotorPyDivergence, divergence_reason
from quadmpc.integrations.rotorpy.vehicles import (
    INSTANT_MOTOR_TAU,
    VEHICLES,
    allocation_matrix,
    hover_rotor_speeds,
    inputs_to_rotor_speeds,
    params_from_rotorpy,
    rotor_frame,
    rotor_order,
    rotor_speeds_to_inputs,
    rotor_speeds_to_package,
    rotor_speeds_to_rotorpy,
    rotorpy_params,
    rotorpy_vehicle,
    vehicle_names,
)
from quadmpc.vehicles.model import ned_to_enu

__all__ = [
    "COMMANDS",
    "INSTANT_MOTOR_TAU",
    "VEHICLES",
    "FromRotorPy",
    "RotorPyController",
    "RotorPyDivergence",
    "ToRotorPy",
    "allocation_matrix",
    "as_reference",
    "as_trajectory",
    "attitude_from_quaternion",
    "body_to_rotorpy",
    "divergence_reason",
    "enu_to_ned",
    "hover_rotor_speeds",
    "inputs_from_rotorpy",
    "inputs_to_rotor_speeds",
    "inputs_to_rotorpy",
    "ned_to_enu",
    "params_from_rotorpy",
    "quaternion_from_attitude",
    "resolve_vehicle",
    "rotor_frame",
    "rotor_order",
    "rotor_speeds_to_inputs",
    "rotor_speeds_to_package",
    "rotor_speeds_to_rotorpy",
    "rotorpy_params",
    "rotorpy_vehicle",
    "simulate_rotorpy",
    "simulate_se3",
    "state_from_rotorpy",
    "state_to_rotorpy",
    "steady_rmse",
    "trimmed_state",
    "vehicle_names",
    "yaw_from_rotorpy",
    "yaw_rate_from_rotorpy",
    "yaw_rate_to_rotorpy",
    "yaw_to_rotorpy",
]
