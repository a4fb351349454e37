"""quadmpc — quadrotor trajectory tracking with certified linear MPC.

The paper's system (Chen & Inna Kedege, "A Model Predictive Control Approach for Trajectory
Tracking of a Quadrotor") in Python: the 12-state nonlinear model (NED frame, SI units), its
hover linearization, decoupled and coupled MPC, the stability certificate, a PID baseline
and the experiments that reproduce the paper.
"""

from .constraints import Box, Polyhedron, rotor_input_box, table_i_input_box, table_i_state_box
from .control import (
    Controller,
    CoupledMPC,
    DecoupledMPC,
    LQRController,
    StepInfo,
    SubsystemMPC,
    dlqr,
)
from .control.offset_free import OffsetFreeMPC
from .control.pid import CascadedPID, PIDSettings
from .disturbances import (
    ConstantDisturbance,
    ModelMismatch,
    Perturbation,
    SensorNoise,
    WeakMotor,
    Wind,
)
from .linear import LinearSystem, Subsystem, discretize, linearize, subsystems
from .model import Quadrotor, rotation_matrix, wrap_angle
from .params import QuadrotorParams
from .references import (
    Circle,
    FigureEight,
    FunctionReference,
    Helix,
    Hover,
    Reference,
    ReferenceSample,
    Step,
)
from .sets import InvariantSetResult, maximal_invariant_set, terminal_set
from .sim import ExitReason, SimResult, simulate

__version__ = "0.1.0"

__all__ = [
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
    "Polyhedron",
    "Quadrotor",
    "QuadrotorParams",
    "Reference",
    "ReferenceSample",
    "SensorNoise",
    "SimResult",
    "Step",
    "StepInfo",
    "Subsystem",
    "SubsystemMPC",
    "WeakMotor",
    "Wind",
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
