"""Controllers: the shared protocol, LQR, MPC (decoupled and coupled) and the PID baseline."""

from .base import Controller, StepInfo
from .lqr import LQRController, dlqr, validate_weights

__all__ = ["Controller", "LQRController", "StepInfo", "dlqr", "validate_weights"]
