"""Controllers: the shared protocol, LQR, MPC (decoupled, coupled, offset-free), the PID
baseline, and the guards that wrap any of them (measurement faults, solver deadline)."""

from quadmpc.control.base import Controller, StepInfo
from quadmpc.control.deadline import DeadlineGuard
from quadmpc.control.faults import MeasurementGuard
from quadmpc.control.lqr import LQRController, dlqr, validate_weights
from quadmpc.control.measurement import MeasurementLostError
from quadmpc.control.mpc import (
    CoupledMPC,
    DecoupledMPC,
    LinearMPC,
    OffsetFreeMPC,
    SubsystemMPC,
)
from quadmpc.control.pid import CascadedPID
from quadmpc.control.qp import DAQPSolver, QPResult, QPSolver
from quadmpc.control.removed_names import removed_record
from quadmpc.control.target import TargetSelector
from quadmpc.pid_gains import LoopGains, PIDSettings, preset_gains

__all__ = [
    "CascadedPID",
    "Controller",
    "CoupledMPC",
    "DAQPSolver",
    "DeadlineGuard",
    "DecoupledMPC",
    "LQRController",
    "LinearMPC",
    "LoopGains",
    "MeasurementGuard",
    "MeasurementLostError",
    "OffsetFreeMPC",
    "PIDSettings",
    "QPResult",
    "QPSolver",
    "StepInfo",
    "SubsystemMPC",
    "TargetSelector",
    "dlqr",
    "preset_gains",
    "validate_weights",
]


def __getattr__(name: str) -> object:
    # the record types of older versions fail loudly, naming their replacement
    raise removed_record("quadmpc.control", name)
