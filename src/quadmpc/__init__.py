"""quadmpc — quadrotor trajectory tracking with certified linear MPC.

The paper's system (Chen & Inna Kedege, "A Model Predictive Control Approach for Trajectory
Tracking of a Quadrotor") in Python: the 12-state nonlinear model (NED frame, SI units), its
hover linearization, decoupled and coupled MPC, the stability certificate, a PID baseline
and the experiments that reproduce the paper.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_LAZY: dict[str, str] = {
    "Box": "constraints", "Polyhedron": "constraints", "rotor_input_box": "constraints",
    "table_i_input_box": "constraints", "table_i_state_box": "constraints",
    "Controller": "control", "CoupledMPC": "control", "DecoupledMPC": "control",
    "LQRController": "control", "StepInfo": "control", "SubsystemMPC": "control",
    "dlqr": "control", "OffsetFreeMPC": "control.mpc", "CascadedPID": "control.pid",
    "PIDSettings": "control.pid", "ConstantDisturbance": "world",
    "ModelMismatch": "world", "Perturbation": "world",
    "SensorNoise": "world", "WeakMotor": "world", "Wind": "world",
    "LinearSystem": "linear", "Subsystem": "linear", "discretize": "linear",
    "linearize": "linear", "subsystems": "linear", "Quadrotor": "vehicles",
    "rotation_matrix": "vehicles", "wrap_angle": "vehicles", "QuadrotorParams": "vehicles",
    "Circle": "references", "FigureEight": "references", "FunctionReference": "references",
    "Helix": "references", "Hover": "references", "Reference": "references",
    "ReferenceSample": "references", "Step": "references",
    "InvariantSetResult": "sets", "maximal_invariant_set": "sets", "terminal_set": "sets",
    "ExitReason": "sim", "SimResult": "sim", "simulate": "sim", "Stop": "sim",
    "Actuators": "vehicles", "Plant": "vehicles", "World": "world",
}
"""Public name → submodule; imported on first access so ``import quadmpc`` stays light
(scipy, the invariant-set code and matplotlib load only when used)."""


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'quadmpc' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:
    from quadmpc.constraints import (
        Box,
        Polyhedron,
        rotor_input_box,
        table_i_input_box,
        table_i_state_box,
    )
    from quadmpc.control import (
        Controller,
        CoupledMPC,
        DecoupledMPC,
        LQRController,
        StepInfo,
        SubsystemMPC,
        dlqr,
    )
    from quadmpc.control.mpc import OffsetFreeMPC
    from quadmpc.control.pid import CascadedPID, PIDSettings
    from quadmpc.linear.hover import LinearSystem, Subsystem, discretize, linearize, subsystems
    from quadmpc.references.shapes import (
        Circle,
        FigureEight,
        FunctionReference,
        Helix,
        Hover,
        Reference,
        ReferenceSample,
        Step,
    )
    from quadmpc.sets import InvariantSetResult, maximal_invariant_set, terminal_set
    from quadmpc.sim.loop import ExitReason, SimResult, Stop, simulate
    from quadmpc.vehicles.model import Quadrotor, rotation_matrix, wrap_angle
    from quadmpc.vehicles.params import QuadrotorParams
    from quadmpc.vehicles.plant import Actuators, Plant
    from quadmpc.world.disturbances import (
        ConstantDisturbance,
        ModelMismatch,
        Perturbation,
        SensorNoise,
        WeakMotor,
        Wind,
    )
    from quadmpc.world.environment import World

__version__ = "0.1.0"

__all__ = [
    "Actuators",
    "Box",
    "CascadedPID",
    "Circle",
    "ConstantDisturbance",
    "Controller",
    "CoupledMPC",
    "DecoupledMPC",
    "ExitReason",
    "FigureEight",
    "FunctionReference",
    "Helix",
    "Hover",
    "InvariantSetResult",
    "LQRController",
    "LinearSystem",
    "ModelMismatch",
    "OffsetFreeMPC",
    "PIDSettings",
    "Perturbation",
    "Plant",
    "Polyhedron",
    "Quadrotor",
    "QuadrotorParams",
    "Reference",
    "ReferenceSample",
    "SensorNoise",
    "SimResult",
    "Step",
    "StepInfo",
    "Stop",
    "Subsystem",
    "SubsystemMPC",
    "WeakMotor",
    "Wind",
    "World",
    "__version__",
    "discretize",
    "dlqr",
    "linearize",
    "maximal_invariant_set",
    "rotation_matrix",
    "rotor_input_box",
    "simulate",
    "subsystems",
    "table_i_input_box",
    "table_i_state_box",
    "terminal_set",
    "wrap_angle",
]
