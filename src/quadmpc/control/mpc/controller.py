"""What the decoupled and coupled controllers share: validation, the heading frame, the
planner and the step record."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.argcheck import all_finite
from quadmpc.constraints import Box, limited_box
from quadmpc.control.base import StepInfo, check_step_args
from quadmpc.control.mpc.clipping import ClipMonitor
from quadmpc.control.mpc.condensed import Terminal
from quadmpc.control.mpc.defaults import resolve_boxes, resolve_constraints, resolve_weights
from quadmpc.control.mpc.heading import HeadingFrame
from quadmpc.control.mpc.plan import Planner
from quadmpc.control.mpc.validate import check_box
from quadmpc.control.removed_names import removed_step_summary
from quadmpc.defaults import check_dt, check_horizon, check_params
from quadmpc.vehicles.model import NU, NX, PHI, THETA
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.presets import is_paper_vehicle

__all__ = ["MPCControllerBase", "input_box_for", "step_args"]

Array = NDArray[np.float64]

MIN_TILT_COS = 0.5
"""The tilt feed-forward divides the thrust by ``max(cos φ cos θ, 0.5)`` (at most ×2)."""


def step_args(t: float, x: Array) -> Array:
    """:func:`~quadmpc.control.base.check_step_args` with a fast path for the usual case (a
    float64 state of shape (12,) whose sum and ``t`` are finite: returned as is); anything
    else goes through the full check and its errors."""
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (NX,):
        try:
            if math.isfinite(t) and all_finite(x):
                return x
        except TypeError:
            pass
    return check_step_args(t, x)


def input_box_for(constraints: str, params: QuadrotorParams) -> Box:
    """The 4-input deviation box named by ``constraints`` ("table1", "rotor", "vehicle"
    or "auto")."""
    return resolve_boxes(resolve_constraints(constraints, params), params)[1]


def _box(default: Box, given: Box | Mapping[str, Any] | None, what: str) -> Box:
    """The box a controller uses: ``given`` (a Box), or the default with the bounds of the
    mapping ``given`` (:func:`~quadmpc.constraints.limited_box`), or the default."""
    if given is None or isinstance(given, Box):
        return default if given is None else given
    return limited_box(default, given, what)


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
                     mode: str, heading_frame: bool, state_box: Box | Mapping[str, Any] | None,
                     input_box: Box | Mapping[str, Any] | None, constraints: str,
                     terminal: Terminal,
                     tilt_feedforward: bool | None = None) -> None:
        self.params = check_params(params)
        self.dt = check_dt(dt)
        self.horizon = check_horizon(horizon)
        if mode not in ("paper", "preview"):
            raise ValueError(f"mode must be 'paper' or 'preview', got {mode!r}")
        self.mode = mode
        self._ubar = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        resolved = resolve_constraints(constraints, self.params)
        sdef, idef = resolve_boxes(resolved, self.params)
        self.state_box = check_box(_box(sdef, state_box, "state_box"), NX, "state_box")
        self.input_box = check_box(_box(idef, input_box, "input_box"), NU, "input_box")
        self.frame = HeadingFrame(self.params, self.state_box, self.input_box, heading_frame)
        self.heading_frame = self.frame.enabled
        self.planner = Planner(self.params, self.dt, self.horizon, mode, self.frame)
        self.constraints = resolved
        if tilt_feedforward is None:
            tilt_feedforward = not is_paper_vehicle(self.params)
        if not isinstance(tilt_feedforward, (bool, np.bool_)):
            raise ValueError(f"tilt_feedforward must be True, False or None, got "
                             f"{tilt_feedforward!r}")
        self.tilt_feedforward = bool(tilt_feedforward)
        self._thrust_range = (self.params.min_thrust, self.params.max_thrust)
        self.clips = ClipMonitor()
        self.terminal = terminal
        self._info = StepInfo()

    def _weights(self, weights: str, Q: Any, R: Any, coupled: bool,
                 lag_aware: bool = False) -> tuple[Any, Any]:
        """Resolve the weight design (sets :attr:`weights`)."""
        q, r, self.weights = resolve_weights(weights, Q, R, self.params, self.dt,
                                             self.state_box, self.input_box, coupled,
                                             lag_aware)
        return q, r

    def _tilt(self, u: Array, x: Array) -> None:
        """In place: with :attr:`tilt_feedforward`, the thrust ``u[0]`` divided by
        ``cos φ cos θ`` of the measured state ``x`` (the vertical force is then what the
        hover model asked for), kept in the rotors' thrust range."""
        if self.tilt_feedforward:
            c = max(math.cos(float(x[PHI])) * math.cos(float(x[THETA])), MIN_TILT_COS)
            lo, hi = self._thrust_range
            u[0] = min(max(float(u[0]) / c, lo), hi)

    step_summary = removed_step_summary

    @property
    def info(self) -> StepInfo:
        """The record of the last step (its ``qps`` and plans built when first read)."""
        return self._info

    def _clear_info(self) -> None:
        self._info = StepInfo()
        self.clips.reset()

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
