"""What the decoupled and coupled controllers share: validation, the heading frame, the
planner and the lazily built info record."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...constraints import Box, rotor_input_box, table_i_input_box, table_i_state_box
from ...model import NU, NX
from ...params import QuadrotorParams
from ..base import StepInfo
from .condensed import Terminal
from .heading import HeadingFrame
from .plan import Planner
from .validate import check_box, check_horizon

__all__ = ["MPCControllerBase", "input_box_for"]

Array = NDArray[np.float64]


def input_box_for(constraints: str, params: QuadrotorParams) -> Box:
    """The 4-input deviation box named by ``constraints`` ("table1" or "rotor")."""
    if constraints == "table1":
        return table_i_input_box()
    if constraints == "rotor":
        return rotor_input_box(params)
    raise ValueError(f"constraints must be 'table1' or 'rotor', got {constraints!r}")


class MPCControllerBase:
    """Shared parts of :class:`DecoupledMPC` and :class:`CoupledMPC`.

    Attributes
    ----------
    frame : HeadingFrame
        The heading rotation of the last step.
    planner : Planner
        Reference sampling and preview targets.
    """

    params: QuadrotorParams
    dt: float
    horizon: int
    mode: str
    state_box: Box
    input_box: Box

    def _init_common(self, params: QuadrotorParams | None, dt: float, horizon: int,
                     mode: str, heading_frame: bool, state_box: Box | None,
                     input_box: Box | None, constraints: str, terminal: Terminal) -> None:
        self.params = params or QuadrotorParams()
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive sample time in seconds, got {dt!r}")
        if mode not in ("paper", "preview"):
            raise ValueError(f"mode must be 'paper' or 'preview', got {mode!r}")
        self.horizon = check_horizon(horizon)
        self.dt = float(dt)
        self.mode = mode
        self._ubar = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        self.state_box = check_box(table_i_state_box() if state_box is None else state_box,
                                   NX, "state_box")
        self.input_box = check_box(input_box_for(constraints, self.params) if input_box
                                   is None else input_box, NU, "input_box")
        self.frame = HeadingFrame(self.params, self.state_box, self.input_box, heading_frame)
        self.heading_frame = self.frame.enabled
        self.planner = Planner(self.params, self.dt, self.horizon, mode, self.frame)
        self.constraints = constraints
        self.terminal = terminal
        self._info_make: Callable[[], StepInfo] | None = None
        self._info = StepInfo()

    def _set_info(self, make: Callable[[], StepInfo]) -> None:
        self._info_make = make

    @property
    def info(self) -> StepInfo:
        """Info of the last step (built on first access)."""
        if self._info_make is not None:
            self._info = self._info_make()
            self._info_make = None
        return self._info

    def _clear_info(self) -> None:
        self._info_make = None
        self._info = StepInfo()

    # ------------------------------------------------------------------ heading frame
    def to_heading_frame(self, x: ArrayLike, psi: float | None = None) -> Array:
        """State (12,) with roll/pitch and their rates rotated into the heading frame at
        ``psi`` [rad] (default ``x[ψ]``); a copy, the identity when the frame is off."""
        return self.frame.to_frame(x, psi)

    def from_heading_frame(self, x_w: ArrayLike, psi: float | None = None) -> Array:
        """Inverse of :meth:`to_heading_frame`."""
        return self.frame.from_frame(x_w, psi)

    def input_to_heading_frame(self, u: ArrayLike, psi: float) -> Array:
        """Input (4,) with ``(τx, τy)`` mapped into the heading frame (a copy)."""
        return self.frame.input_to_frame(u, psi)

    def input_from_heading_frame(self, u_w: ArrayLike, psi: float) -> Array:
        """Inverse of :meth:`input_to_heading_frame` (a copy)."""
        return self.frame.input_from_frame(u_w, psi)
