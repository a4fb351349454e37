"""Controllers: the shared protocol, LQR, MPC (decoupled and coupled) and the PID baseline."""

from quadmpc.control.base import Controller, StepInfo
from quadmpc.control.lqr import LQRController, dlqr, validate_weights
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, LinearMPC, MPCResult, SubsystemMPC
from quadmpc.control.qp import DAQPSolver, QPResult, QPSolver
from quadmpc.control.target import TargetSelector

__all__ = ["Controller", "CoupledMPC", "DAQPSolver", "DecoupledMPC", "LQRController",
           "LinearMPC", "MPCResult", "QPResult", "QPSolver", "StepInfo", "SubsystemMPC",
           "TargetSelector", "dlqr", "validate_weights"]
