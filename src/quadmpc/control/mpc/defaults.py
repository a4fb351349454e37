"""What an MPC controller defaults to on a given vehicle: limits, weights, sample time.

Two families of defaults, chosen by ``constraints`` / ``weights`` = ``"auto"`` (the
constructors' default):

* **the paper's vehicle** (:func:`is_paper_vehicle`: a ``+`` frame without motor lag, rotor
  drag or a rotor-speed floor, the model class of Bresciani (2008) and of the paper): the
  Table I boxes (``constraints = "table1"``) and ``Q = R = I`` (``weights = "paper"``), bit
  for bit what the paper's studies and ``quadmpc reproduce`` use;
* **any other vehicle**: limits from the vehicle (``constraints = "vehicle"``:
  :func:`~quadmpc.constraints.vehicle_input_box`, asymmetric thrust about hover and torque
  authority for a rotor at 65 %, and :func:`~quadmpc.constraints.vehicle_state_box`, tilt,
  rate and speed limits and **no yaw or position bound**) and weights designed for it
  (``weights = "vehicle"``: :func:`~quadmpc.control.weights.vehicle_weights`, Bryson's rule
  with a lag-aware bandwidth cap), and the thrust divided by ``cos φ cos θ`` (tilt
  feed-forward).

:func:`quadmpc.vehicles.recommended_dt` is the sample time the CLI picks for a vehicle
preset.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadmpc.constraints import (
    Box,
    rotor_input_box,
    table_i_input_box,
    table_i_state_box,
    vehicle_input_box,
    vehicle_state_box,
)
from quadmpc.control.weights import vehicle_weights
from quadmpc.linear.hover import SUBSYSTEM_NAMES
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.presets import is_paper_vehicle

__all__ = ["CONSTRAINTS", "WEIGHTS", "resolve_boxes", "resolve_constraints", "resolve_weights"]

CONSTRAINTS = ("auto", "table1", "rotor", "vehicle")
"""Names of the limit sets: ``"table1"`` (the paper's Table I boxes), ``"rotor"`` (Table I
state box, input box from the rotor-speed range symmetric about hover), ``"vehicle"`` (both
from the vehicle, no yaw box), ``"auto"`` (``"table1"`` on the paper's vehicle, else
``"vehicle"``)."""

WEIGHTS = ("auto", "paper", "vehicle")
"""Names of the weight designs: ``"paper"`` (``Q = R = I``), ``"vehicle"``
(:func:`~quadmpc.control.weights.vehicle_weights`), ``"auto"`` (``"paper"`` on the paper's
vehicle, else ``"vehicle"``)."""


def resolve_constraints(constraints: str, params: QuadrotorParams) -> str:
    """``constraints`` with ``"auto"`` replaced by ``"table1"`` or ``"vehicle"``."""
    if not isinstance(constraints, str) or constraints not in CONSTRAINTS:
        raise ValueError(f"constraints must be one of {list(CONSTRAINTS)}, got "
                         f"{constraints!r}")
    if constraints == "auto":
        return "table1" if is_paper_vehicle(params) else "vehicle"
    return constraints


def resolve_boxes(constraints: str, params: QuadrotorParams
                  ) -> tuple[Box, Box]:
    """``(state_box (12,), input_box (4,))`` of a resolved limit set (deviation form)."""
    if constraints == "table1":
        return table_i_state_box(), table_i_input_box()
    if constraints == "rotor":
        return table_i_state_box(), rotor_input_box(params)
    if constraints == "vehicle":
        ibox = vehicle_input_box(params)
        return vehicle_state_box(params, ibox), ibox
    raise ValueError(f"constraints must be one of {list(CONSTRAINTS[1:])} here, got "
                     f"{constraints!r}")


def resolve_weights(weights: str, Q: Any, R: Any, params: QuadrotorParams, dt: float,
                    state_box: Box, input_box: Box, coupled: bool, lag_aware: bool = False
                    ) -> tuple[Any, Any, str]:
    """The ``(Q, R, design)`` a controller uses.

    Parameters
    ----------
    weights : {"auto", "paper", "vehicle"}
        The design, used for whichever of ``Q``, ``R`` is None.
    Q, R : None, float, array or dict
        Explicit weights (as the constructors take them); a float scales the design.
    params, dt, state_box, input_box
        The vehicle, the sample time [s] and the controller's boxes (they give the
        characteristic values of the vehicle design).
    coupled : bool
        Full (12, 12)/(4, 4) matrices for the coupled controller, else per-subsystem dicts.
    lag_aware : bool
        The prediction includes the motor lag: the vehicle design's bandwidth cap is then
        ``1 / (2 Ts)`` (the lag is no longer an unmodelled delay) instead of
        ``1 / (2 (τ_m + Ts))``.

    Returns
    -------
    tuple
        ``Q``, ``R`` in the form the controller takes and the resolved design name.
    """
    if not isinstance(weights, str) or weights not in WEIGHTS:
        raise ValueError(f"weights must be one of {list(WEIGHTS)}, got {weights!r}")
    design = weights
    if design == "auto":
        design = "paper" if is_paper_vehicle(params) else "vehicle"
    if design == "paper":
        return (1.0 if Q is None else Q), (1.0 if R is None else R), design
    scalar_q = Q is None or _is_scalar(Q)
    scalar_r = R is None or _is_scalar(R)
    if not (scalar_q and scalar_r):  # explicit matrices: used as given
        return (1.0 if Q is None else Q), (1.0 if R is None else R), design
    w = vehicle_weights(params, dt, state_box=state_box, input_box=input_box,
                        max_bandwidth=1.0 / (2.0 * dt) if lag_aware else None)
    qs = 1.0 if Q is None else float(Q)
    rs = 1.0 if R is None else float(R)
    if coupled:
        Qf, Rf = w.full()
        return qs * Qf, rs * Rf, design
    return ({n: qs * w.Q[n] for n in SUBSYSTEM_NAMES},
            {n: rs * w.R[n] for n in SUBSYSTEM_NAMES}, design)


def _is_scalar(v: Any) -> bool:
    return (isinstance(v, (int, float, np.floating, np.integer))
            and not isinstance(v, bool))
