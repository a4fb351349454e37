"""Linear models: the hover linearization (eqs 14–17), zero-order-hold discretization, the four
subsystems and the state-space type."""

from quadmpc.linear.hover import (
    SUBSYSTEM_NAMES,
    Subsystem,
    full_discrete,
    gather_states,
    linearize,
    numerical_jacobian,
    scatter_inputs,
    subsystems,
)
from quadmpc.linear.lti import (
    LinearSystem,
    Scaling,
    add_actuator_lag,
    discretize,
)

__all__ = [
    "SUBSYSTEM_NAMES",
    "LinearSystem",
    "Scaling",
    "Subsystem",
    "add_actuator_lag",
    "discretize",
    "full_discrete",
    "gather_states",
    "linearize",
    "numerical_jacobian",
    "scatter_inputs",
    "subsystems",
]
