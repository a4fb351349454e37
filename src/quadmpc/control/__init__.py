"""Controllers: the shared protocol, LQR, MPC (decoupled and coupled) and the PID baseline."""

from .base import Controller, StepInfo
from .lqr import LQRController, dlqr, validate_weights
from .mpc import CoupledMPC, DecoupledMPC, LinearMPC, MPCResult, SubsystemMPC
from .qp import DAQPSolver, QPResult, QPSolver
from .target import TargetSelector

__all__ = ["Controller", "CoupledMPC", "DAQPSolver", "DecoupledMPC", "LQRController",
           "LinearMPC", "MPCResult", "QPResult", "QPSolver", "StepInfo", "SubsystemMPC",
           "TargetSelector", "dlqr", "validate_weights"]
