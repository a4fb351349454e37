"""Constraint sets: the paper's Table I, and input and state bounds derived from the vehicle.

The set types :class:`Box` and :class:`Polyhedron` live in :mod:`quadmpc.constraints.polytopes`
and are re-exported here.

Input boxes here are on the **deviation** input ``[δft, τx, τy, τz]`` with ``δft = ft − m g``
(design erratum 3): the paper's ``ft ∈ [−10, 10]`` N is read as a deviation from hover,
otherwise hover itself would be infeasible. Table I's typos (repeated rows, "τz max" twice)
are resolved as every state and input listed once (design erratum 4).

Units are SI (rad, rad/s, m/s, m for states; N, N·m for inputs); positions are NED (z down).

The package's modules, each with one job: :mod:`~quadmpc.constraints.table1` (the paper's
boxes), :mod:`~quadmpc.constraints.rotor` (what the rotors can deliver),
:mod:`~quadmpc.constraints.vehicle` (the vehicle-derived boxes) and
:mod:`~quadmpc.constraints.limits` (bounds by name). Every name is re-exported here.
"""

from __future__ import annotations

from quadmpc.constraints.limits import ANGLE_NAMES, limited_box, parse_limits
from quadmpc.constraints.polytopes import Box, Polyhedron
from quadmpc.constraints.rotor import (
    full_authority_thrust,
    rotor_headroom,
    rotor_input_box,
    rotor_input_polyhedron,
    torque_authority,
    weak_rotor_trim,
)
from quadmpc.constraints.table1 import (
    INPUT_BOX_NAMES,
    TABLE_I_INPUT,
    TABLE_I_STATE,
    table_i_input_box,
    table_i_state_box,
)
from quadmpc.constraints.vehicle import (
    EDGE_AUTHORITY,
    state_box_dim_check,
    vehicle_input_box,
    vehicle_state_box,
)

__all__ = [
    "ANGLE_NAMES",
    "EDGE_AUTHORITY",
    "INPUT_BOX_NAMES",
    "TABLE_I_INPUT",
    "TABLE_I_STATE",
    "Box",
    "Polyhedron",
    "full_authority_thrust",
    "limited_box",
    "parse_limits",
    "rotor_headroom",
    "rotor_input_box",
    "rotor_input_polyhedron",
    "state_box_dim_check",
    "table_i_input_box",
    "table_i_state_box",
    "torque_authority",
    "vehicle_input_box",
    "vehicle_state_box",
    "weak_rotor_trim",
]
