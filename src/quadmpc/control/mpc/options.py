"""``from_config``: an MPC controller from a ``[controller.mpc]`` table."""

from __future__ import annotations

from typing import Any

from ...errors import ConfigError
from ...params import QuadrotorParams
from .coupled import CoupledMPC
from .decoupled import DecoupledMPC
from .defaults import CONSTRAINTS, WEIGHTS
from .offset_free import OffsetFreeMPC, from_options

__all__ = ["from_config"]


def from_config(options: Any, params: QuadrotorParams, dt: float
                ) -> DecoupledMPC | CoupledMPC | OffsetFreeMPC:
    """Build an MPC controller from a ``[controller.mpc]`` table.

    Keys: ``horizon`` (int ≥ 1, 20), ``mode`` ("preview"|"paper", "preview"), ``coupled``
    (bool, false), ``terminal`` ("none"|"cost"|"set", "cost"), ``q_scale`` (Q = q_scale·I,
    1), ``r_scale`` (R = r_scale·I, 1), ``constraints`` ("auto"|"table1"|"rotor"|"vehicle",
    "auto"), ``weights`` ("auto"|"paper"|"vehicle", "auto"),
    ``heading_frame`` (bool, true: tilts, rates and torques rotated by the measured yaw),
    ``offset_free`` (bool, false: wrap in :class:`~quadmpc.control.offset_free.OffsetFreeMPC`;
    then also ``observer_kind`` ("bias"|"legacy"), ``observer_measurement_std``,
    ``observer_state_std``, ``observer_disturbance_std``; see :func:`.offset_free.from_options`).
    """
    horizon = options.integer("horizon", 20, min=1)
    mode = options.choice("mode", ("preview", "paper"), "preview")
    coupled = options.boolean("coupled", False)
    terminal = options.choice("terminal", ("none", "cost", "set"), "cost")
    # bounded so the DARE stays well conditioned (the paper's studies use 0.001 ... 10)
    q = options.number("q_scale", 1.0, min=1e-6, max=1e6)
    r = options.number("r_scale", 1.0, min=1e-6, max=1e6)
    constraints = options.choice("constraints", CONSTRAINTS, "auto")
    weights = options.choice("weights", WEIGHTS, "auto")
    heading_frame = options.boolean("heading_frame", True)
    offset_free = options.boolean("offset_free", False)
    cls = CoupledMPC if coupled else DecoupledMPC
    try:
        ctrl = cls(params, dt, horizon, q, r, mode, terminal, constraints,
                   heading_frame=heading_frame, weights=weights,
                   lag_aware=False if offset_free else None)
        if offset_free:  # disturbance estimator in front
            return from_options(ctrl, options)
        return ctrl
    except ValueError as exc:
        raise ConfigError(f"{options.path}: {exc}") from exc
