"""Controllers: the shared protocol, LQR, MPC (decoupled and coupled) and the PID baseline."""

from quadmpc.control.base import Controller, StepInfo, removed_record
from quadmpc.control.lqr import LQRController, dlqr, validate_weights
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, LinearMPC, SubsystemMPC
from quadmpc.control.qp import DAQPSolver, QPResult, QPSolver
from quadmpc.control.target import TargetSelector

__all__ = ["Controller", "CoupledMPC", "DAQPSolver", "DecoupledMPC", "LQRController",
           "LinearMPC", "QPResult", "QPSolver", "StepInfo", "SubsystemMPC",
           "TargetSelector", "dlqr", "validate_weights"]


def __getattr__(name: str) -> object:
    # the record types of older versions fail loudly, naming their replacement
    raise removed_record("quadmpc.control", name)
