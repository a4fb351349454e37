"""One MPC on the full 12-state hover linearization; ``step`` = :meth:`CoupledMPC.plan` →
solve → assemble."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.control.base import FALLBACK_NONE, StepInfo, check_step_args
from quadmpc.control.lqr import dlqr, validate_weights
from quadmpc.control.mpc.condensed import LinearMPC, Terminal
from quadmpc.control.mpc.controller import MPCControllerBase, step_args
from quadmpc.control.mpc.plan import Clip, StepPlan
from quadmpc.control.mpc.subsystem import compute_terminal_set
from quadmpc.control.target import TargetSelector
from quadmpc.defaults import DT, HORIZON
from quadmpc.linear.hover import linearize
from quadmpc.linear.lti import LinearSystem, discretize
from quadmpc.references.sample import Reference
from quadmpc.vehicles.model import NU, NX, PSI
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.presets import is_paper_vehicle

__all__ = ["CoupledMPC"]

Array = NDArray[np.float64]


class CoupledMPC(MPCControllerBase):
    """One MPC on the full 12-state hover linearization (same cost structure).

    Parameters
    ----------
    params, dt, horizon, mode, terminal, constraints, state_box, input_box
        As :class:`~quadmpc.control.mpc.DecoupledMPC`.
    Q : None, float, (12,) or (12, 12)
        State weight (None or a float: the ``weights`` design, scaled by the float).
    R : None, float, (4,) or (4, 4)
        Input weight (likewise).
    solver : None, "daqp", QPSolver or factory
    terminal_set : Polyhedron (dim 12), optional
        For ``terminal="set"`` (default: computed by :mod:`quadmpc.sets`).
    heading_frame, weights, tilt_feedforward
        As :class:`~quadmpc.control.mpc.DecoupledMPC`.
    lag_aware : bool or None
        Only None or False: this controller predicts without the motor lag.
    **kwargs
        Passed to :class:`LinearMPC` (``scaling``: the DARE and the QP in scaled units,
        default True on any vehicle but the paper's).

    Notes
    -----
    Disturbance: :meth:`set_disturbance` with a (12,) vector in ``x⁺ = A x + B u + d``.
    """

    qp_names: tuple[str, ...] = ("full",)

    def __init__(self, params: QuadrotorParams | None = None, dt: float = DT,
                 horizon: int = HORIZON, Q: Any = None, R: Any = None, mode: str = "preview",
                 terminal: Terminal = "cost", constraints: str = "auto",
                 solver: object | None = None,
                 state_box: Box | Mapping[str, Any] | None = None,
                 input_box: Box | Mapping[str, Any] | None = None,
                 terminal_set: Polyhedron | None = None,
                 heading_frame: bool = True, weights: str = "auto",
                 tilt_feedforward: bool | None = None, lag_aware: bool | None = None,
                 **kwargs: Any) -> None:
        if lag_aware:
            raise ValueError("lag_aware=True: the coupled MPC does not predict the motor "
                             "lag; use the decoupled one (coupled = false)")
        self.lag_aware = False
        self._init_common(params, dt, horizon, mode, heading_frame, state_box, input_box,
                          constraints, terminal, tilt_feedforward)
        Q, R = self._weights(weights, Q, R, coupled=True)
        sbox, ibox = self.state_box, self.input_box
        sysd: LinearSystem = discretize(linearize(self.params), self.dt)
        self.system = sysd
        if terminal == "set" and terminal_set is None:
            Qm, Rm = validate_weights(Q, R, NX, NU)
            K, _ = dlqr(sysd.A, sysd.B, Qm, Rm)
            terminal_set = compute_terminal_set(sysd.A, sysd.B, K, sbox, ibox, "full model")
        if not is_paper_vehicle(self.params):  # DARE and QP in units of the boxes
            kwargs.setdefault("scaling", True)
        self.mpc = LinearMPC(sysd.A, sysd.B, horizon, Q, R, sbox, ibox, terminal,
                             terminal_set, solver, **kwargs)
        self.selector = TargetSelector(sysd.A, sysd.B, sysd.C, sysd.D, sbox, ibox)
        self.output_index = [9, 10, 11, PSI]
        if self.heading_frame:
            self.mpc.set_heading_masks(self.frame.state_mask, self.frame.input_mask)
        self.mpc.prepare(("packed",) if self.mode == "preview" else ("const",))
        self._disturbance: Array | None = None

    def set_disturbance(self, disturbance: ArrayLike | None) -> None:
        """Constant additive disturbance ``d`` (12,) of ``x⁺ = A x + B u + d``; None clears.

        Used in the prediction and the target (see
        :meth:`~quadmpc.control.mpc.DecoupledMPC.set_disturbance`).
        """
        if disturbance is None:
            self._disturbance = None
            self.planner.set_offsets(np.zeros(NX), np.zeros(NU))
            return
        d = np.asarray(disturbance, float)
        if d.shape != (NX,) or not np.isfinite(d).all():
            raise ValueError(f"disturbance must be {NX} finite numbers, got {disturbance!r}")
        tgt = self.selector.select(np.zeros(4), d)
        self._disturbance = d
        self.planner.set_offsets(tgt.x, tgt.u)

    @property
    def disturbances(self) -> list[Array | None]:
        """This step's disturbance (one entry, None: zero)."""
        return [self._disturbance]

    def reset(self) -> None:
        """Clear the previous plan and the warm start (the disturbance is kept)."""
        self.mpc.reset()
        self._clear_info()

    @property
    def last_result(self) -> StepInfo | None:
        """The record of the last step's QP, with its plan (``info.qps["full"]``)."""
        qps = self._info.qps
        return None if qps is None else qps["full"]

    def plan(self, t: float, x: Array, reference: Reference) -> StepPlan:
        """The QP inputs of a step at ``t`` [s] from state ``x`` (12,) (nothing is solved)."""
        return self._plan(t, check_step_args(t, x), reference)

    def _plan(self, t: float, xa: Array, reference: Reference) -> StepPlan:
        x0, xs, us, clipped = self.planner.reference_targets(t, xa, reference)
        if self.mode == "paper":
            tgt = self.selector.select(xs[self.output_index], self._disturbance)
            if tgt.unreachable and self.planner.last_clip is None:
                self.planner.last_clip = Clip("full", math.nan, math.nan, float(t))
            return self.planner.make_plan(t, x0, tgt.x, tgt.u, (tgt.unreachable,))
        return self.planner.make_plan(t, x0, xs, us, (clipped is not None and
                                                      bool(clipped.any()),),
                                      self.planner.packed)

    def step(self, t: float, x: Array, reference: Reference,
             disturbance: ArrayLike | None = None) -> Array:
        """Absolute input ``u`` (4,) for state ``x`` (12,) at time ``t`` [s]."""
        t0 = time.perf_counter()
        xa = step_args(t, x)
        if disturbance is not None:
            self.set_disturbance(disturbance)
        p = self._plan(t, xa, reference)
        self.mpc.set_box_scale(p.kappa)
        d = self._disturbance
        qp = self.mpc.solve_step(p.x0, p.x_ref, p.u_ref, d, p.packed)
        u = self._ubar + qp.command
        self._tilt(u, xa)
        self.frame.command_to_body(u)
        clipped = self.clips.record(self.planner.last_clip)
        unr = p.unreachable[0] or clipped
        qp.target_unreachable = unr
        fb = qp.fallback
        self._info = StepInfo("ok" if fb == FALLBACK_NONE else "fallback", 0.0, fb, qp.slack,
                              qp.iterations, False, unr, None, qp.qp_time_s, command=u.copy(),
                              qps={"full": qp}, unconstrained=qp.status == "unconstrained",
                              clipped=clipped, clipped_steps=self.clips.count)
        self._info.step_time_s = time.perf_counter() - t0
        return u
