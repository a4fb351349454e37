"""quadmpc — quadrotor trajectory tracking with certified linear MPC.

The paper's system (Chen & Inna Kedege, "A Model Predictive Control Approach for Trajectory
Tracking of a Quadrotor") in Python: the 12-state nonlinear model (NED frame, SI units), its
hover linearization, decoupled and coupled MPC, the stability certificate, a PID baseline
and the experiments that reproduce the paper.

The names below are the ones most programs need; each subpackage (``quadmpc.vehicles``,
``quadmpc.world``, ``quadmpc.control``, ...) is reachable as an attribute and exports the rest
of its part, e.g. ``quadmpc.vehicles.get("crazyflie2")`` for a vehicle preset. Everything is
imported on first use, so ``import quadmpc`` stays light (scipy, the invariant-set code and
matplotlib load only when used).
"""

import importlib as _importlib
import typing as _typing

from quadmpc import _moved

__version__ = "0.2.0"

_moved.install()  # an import of a module path of 0.1 names the module's new home

_FACES: dict[str, tuple[str, ...]] = {
    "vehicles": (
        "Actuators", "Plant", "Quadrotor", "QuadrotorParams", "rotation_matrix", "wrap_angle",
    ),
    "world": (
        "ConstantDisturbance", "ModelMismatch", "Perturbation", "SensorNoise", "WeakMotor", "Wind",
        "World",
    ),
    "references": (
        "Circle", "FigureEight", "FunctionReference", "Helix", "Hover", "Reference",
        "ReferenceSample", "Step",
    ),
    "linear": (
        "LinearSystem", "Subsystem", "discretize", "linearize", "subsystems",
    ),
    "constraints": (
        "Box", "Polyhedron", "rotor_input_box", "table_i_input_box", "table_i_state_box",
    ),
    "sets": (
        "InvariantSetResult", "maximal_invariant_set", "terminal_set",
    ),
    "control": (
        "CascadedPID", "Controller", "CoupledMPC", "DecoupledMPC", "LQRController", "OffsetFreeMPC",
        "PIDSettings", "StepInfo", "SubsystemMPC", "dlqr",
    ),
    "sim": (
        "ExitReason", "SimResult", "Stop", "simulate",
    ),
}
"""The top-level names, by the subpackage that exports them."""

_SUBMODULES = (
    "analysis", "benchmarking", "config", "constraints", "control", "defaults", "errors",
    "experiments", "integrations", "linear", "pid_gains", "plots", "references", "runtime",
    "sets", "sim", "vehicles", "world",
)
"""Subpackages and modules reachable as attributes (``quadmpc.vehicles``), imported on use."""

_HOME = {name: face for face, names in _FACES.items() for name in names}

__all__ = [*sorted(_HOME), "__version__"]


def __getattr__(name: str) -> _typing.Any:
    face = _HOME.get(name)
    if face is not None:
        value = getattr(_importlib.import_module(f"quadmpc.{face}"), name)
    elif name in _SUBMODULES:
        value = _importlib.import_module(f"quadmpc.{name}")
    else:
        raise AttributeError(f"module 'quadmpc' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*__all__, *_SUBMODULES})


if _typing.TYPE_CHECKING:  # the same names for type checkers and IDEs (a test keeps them equal)
    from quadmpc import analysis as analysis
    from quadmpc import benchmarking as benchmarking
    from quadmpc import config as config
    from quadmpc import constraints as constraints
    from quadmpc import control as control
    from quadmpc import defaults as defaults
    from quadmpc import errors as errors
    from quadmpc import experiments as experiments
    from quadmpc import integrations as integrations
    from quadmpc import linear as linear
    from quadmpc import pid_gains as pid_gains
    from quadmpc import plots as plots
    from quadmpc import references as references
    from quadmpc import runtime as runtime
    from quadmpc import sets as sets
    from quadmpc import sim as sim
    from quadmpc import vehicles as vehicles
    from quadmpc import world as world
    from quadmpc.constraints import Box as Box
    from quadmpc.constraints import Polyhedron as Polyhedron
    from quadmpc.constraints import rotor_input_box as rotor_input_box
    from quadmpc.constraints import table_i_input_box as table_i_input_box
    from quadmpc.constraints import table_i_state_box as table_i_state_box
    from quadmpc.control import CascadedPID as CascadedPID
    from quadmpc.control import Controller as Controller
    from quadmpc.control import CoupledMPC as CoupledMPC
    from quadmpc.control import DecoupledMPC as DecoupledMPC
    from quadmpc.control import LQRController as LQRController
    from quadmpc.control import OffsetFreeMPC as OffsetFreeMPC
    from quadmpc.control import PIDSettings as PIDSettings
    from quadmpc.control import StepInfo as StepInfo
    from quadmpc.control import SubsystemMPC as SubsystemMPC
    from quadmpc.control import dlqr as dlqr
    from quadmpc.linear import LinearSystem as LinearSystem
    from quadmpc.linear import Subsystem as Subsystem
    from quadmpc.linear import discretize as discretize
    from quadmpc.linear import linearize as linearize
    from quadmpc.linear import subsystems as subsystems
    from quadmpc.references import Circle as Circle
    from quadmpc.references import FigureEight as FigureEight
    from quadmpc.references import FunctionReference as FunctionReference
    from quadmpc.references import Helix as Helix
    from quadmpc.references import Hover as Hover
    from quadmpc.references import Reference as Reference
    from quadmpc.references import ReferenceSample as ReferenceSample
    from quadmpc.references import Step as Step
    from quadmpc.sets import InvariantSetResult as InvariantSetResult
    from quadmpc.sets import maximal_invariant_set as maximal_invariant_set
    from quadmpc.sets import terminal_set as terminal_set
    from quadmpc.sim import ExitReason as ExitReason
    from quadmpc.sim import SimResult as SimResult
    from quadmpc.sim import Stop as Stop
    from quadmpc.sim import simulate as simulate
    from quadmpc.vehicles import Actuators as Actuators
    from quadmpc.vehicles import Plant as Plant
    from quadmpc.vehicles import Quadrotor as Quadrotor
    from quadmpc.vehicles import QuadrotorParams as QuadrotorParams
    from quadmpc.vehicles import rotation_matrix as rotation_matrix
    from quadmpc.vehicles import wrap_angle as wrap_angle
    from quadmpc.world import ConstantDisturbance as ConstantDisturbance
    from quadmpc.world import ModelMismatch as ModelMismatch
    from quadmpc.world import Perturbation as Perturbation
    from quadmpc.world import SensorNoise as SensorNoise
    from quadmpc.world import WeakMotor as WeakMotor
    from quadmpc.world import Wind as Wind
    from quadmpc.world import World as World
