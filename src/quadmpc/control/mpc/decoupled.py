"""The paper's controller: four subsystem MPCs (x, y, z, yaw) assembled into
``[m g + δft, τx, τy, τz]``; ``step`` = :meth:`DecoupledMPC.plan` → solve → assemble."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.argcheck import all_finite
from quadmpc.constraints import Box, Polyhedron
from quadmpc.control.base import StepInfo, check_step_args
from quadmpc.control.mpc.condensed import Terminal
from quadmpc.control.mpc.controller import MPCControllerBase, step_args
from quadmpc.control.mpc.heading import torques_to_heading
from quadmpc.control.mpc.plan import Clip, StepPlan
from quadmpc.control.mpc.solve_decoupled import PerSubsystem, Stacked, Strategy
from quadmpc.control.mpc.stacked import StackedQP
from quadmpc.control.mpc.subsystem import SubsystemMPC, lagged
from quadmpc.control.qp import is_solver_instance
from quadmpc.defaults import DT, HORIZON
from quadmpc.linear.hover import subsystems
from quadmpc.references.sample import Reference
from quadmpc.vehicles.model import NU, NX
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.presets import is_paper_vehicle

__all__ = ["LAG_NEGLIGIBLE", "DecoupledMPC"]

Array = NDArray[np.float64]

LAG_NEGLIGIBLE = 0.1
"""``lag_aware=None`` predicts with the motor lag when ``motor_tau > 0.1 Ts``."""


class DecoupledMPC(MPCControllerBase):
    """Four subsystem MPCs (x, y, z, yaw), assembled into ``[m g + δft, τx, τy, τz]``.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Model parameters (default Bresciani 2008).
    dt : float
        Sample time [s].
    horizon : int
        ``N ≥ 1``.
    Q, R : None, float, array or dict
        Weights for every subsystem or ``{"x": Q_x, ...}``. None: the ``weights`` design; a
        float: that design scaled (``"paper"``: times identity).
    mode : {"preview", "paper"}
        ``"paper"``: one steady-state target per step from the current reference (eqs
        28–33), held over the horizon. ``"preview"``: a target per stage from the reference
        over the horizon with velocity, tilt and input feed-forward.
    terminal : {"none", "cost", "set"}
    constraints : {"auto", "table1", "rotor", "vehicle"}
        Limits (:mod:`~quadmpc.control.mpc.defaults`): ``"table1"`` the paper's Table I
        boxes, ``"rotor"`` Table I states with the rotor-speed input box, ``"vehicle"``
        both from the vehicle (no yaw box); ``"auto"``: ``"table1"`` on the paper's vehicle,
        else ``"vehicle"``.
    solver : None, "daqp", factory, or dict name → solver/factory
        QP backend per subsystem (an instance can only serve one subsystem).
    state_box : Box or mapping, optional
        12-state box (default: that of ``constraints``), or per-state bounds replacing the
        default's: ``{"vx": 2.0, "theta_deg": 30, "z": [-3, 0.5]}`` (a number ``b``: ``±b``;
        ``_deg`` keys for angles and body rates; :func:`~quadmpc.constraints.parse_limits`).
    input_box : Box or mapping, optional
        4-input deviation box, or per-input bounds (``delta_ft``, ``tau_x``, ``tau_y``,
        ``tau_z``) replacing those of ``constraints``.
    terminal_sets : dict name → Polyhedron, optional
        Terminal sets for ``terminal="set"`` (default: computed by :mod:`quadmpc.sets`).
    batched : bool
        Default backend only: solve the four hard QPs as one stacked QP
        (:class:`~quadmpc.control.mpc.stacked.StackedQP`); a failure there falls through
        to the per-subsystem solves (soft constraints, fallbacks), so only speed changes.
    heading_frame : bool
        Rotate roll/pitch, their rates and torques by the measured yaw every step (default;
        see :mod:`~quadmpc.control.mpc.heading`). False: the paper's yaw-0 model.
    weights : {"auto", "paper", "vehicle"}
        Weight design where ``Q``/``R`` are None or floats: ``"paper"`` ``Q = R = I``,
        ``"vehicle"`` :func:`~quadmpc.control.weights.vehicle_weights`; ``"auto"`` the
        paper's on the paper's vehicle, else the vehicle's.
    lag_aware : bool or None
        Predict with the first-order motor lag ``params.motor_tau`` (each subsystem gains
        the applied input as a state, :func:`~quadmpc.linear.lti.add_actuator_lag`; the decision is
        the commanded input; the applied one is tracked by running the lag on the commands).
        None: on when ``motor_tau > 0.1 dt`` (:data:`LAG_NEGLIGIBLE`). The stacked QP is
        not used then (``batched`` has no effect), and the offset-free wrapper needs False.
    tilt_feedforward : bool or None
        Divide the thrust by ``cos φ cos θ`` of the measured attitude (None: on except on
        the paper's vehicle, whose published numbers are without it).
    **kwargs
        Passed to each :class:`SubsystemMPC` (``soft_penalty``, ``soft_quadratic``,
        ``hard_first``, ``check_tol``, ``unconstrained_first``, ``scaling``: the DARE and
        the QPs, the stacked one included, in scaled units, default True on any vehicle but
        the paper's).

    Notes
    -----
    Predictions (:attr:`last_results`) are in the heading frame. Disturbances:
    :meth:`set_disturbance` or ``step(..., disturbance=...)`` (heading-frame coordinates).
    """

    qp_names: tuple[str, ...] = ("x", "y", "z", "yaw")

    def __init__(self, params: QuadrotorParams | None = None, dt: float = DT,
                 horizon: int = HORIZON, Q: Any = None, R: Any = None, mode: str = "preview",
                 terminal: Terminal = "cost", constraints: str = "auto",
                 solver: object | None = None,
                 state_box: Box | Mapping[str, Any] | None = None,
                 input_box: Box | Mapping[str, Any] | None = None,
                 terminal_sets: dict[str, Polyhedron] | None = None, batched: bool = True,
                 heading_frame: bool = True, weights: str = "auto",
                 tilt_feedforward: bool | None = None, lag_aware: bool | None = None,
                 **kwargs: Any) -> None:
        self._init_common(params, dt, horizon, mode, heading_frame, state_box, input_box,
                          constraints, terminal, tilt_feedforward)
        sbox, ibox = self.state_box, self.input_box
        tau = self.params.motor_tau
        if lag_aware is None:
            lag_aware = tau is not None and tau > LAG_NEGLIGIBLE * self.dt
        if not isinstance(lag_aware, (bool, np.bool_)):
            raise ValueError(f"lag_aware must be True, False or None, got {lag_aware!r}")
        if lag_aware and tau is None:
            raise ValueError("lag_aware=True needs params.motor_tau (the motor lag [s])")
        self.lag_aware = bool(lag_aware)
        Q, R = self._weights(weights, Q, R, False, self.lag_aware)
        self._lag = math.exp(-self.dt / tau) if self.lag_aware and tau else 0.0
        self._u_applied = np.zeros(NU)  # the lag's state: applied input deviation (body)
        if not is_paper_vehicle(self.params):  # DARE and QPs in units of the boxes
            kwargs.setdefault("scaling", True)
        subs = subsystems(self.params, self.dt)
        cont = subsystems(self.params) if self.lag_aware else {}
        self.subsystems = subs
        if is_solver_instance(solver):
            raise ValueError("solver: one QPSolver instance would be shared by the four "
                             "subsystem QPs (each needs its own set-up); pass a factory (a "
                             "callable returning a new solver) or a dict name -> solver")
        self.mpcs: dict[str, SubsystemMPC] = {}
        for name, sub in subs.items():
            q = Q[name] if isinstance(Q, dict) else Q
            r = R[name] if isinstance(R, dict) else R
            slv = solver.get(name) if isinstance(solver, dict) else solver
            ts = terminal_sets.get(name) if terminal_sets else None
            sb = sbox.select(sub.state_indices)
            try:
                if self.lag_aware:
                    sub, sb, q = lagged(cont[name], float(tau), self.dt, sb, q)  # type: ignore[arg-type]
                self.mpcs[name] = SubsystemMPC(
                    sub, horizon, q, r, sb, ibox.select([sub.input_index]), terminal, ts,
                    slv, **kwargs)
            except ValueError as exc:
                raise ValueError(f"subsystem {name}: {exc}") from exc
        self.qp_names = tuple(self.mpcs)
        # state columns of each QP in the plan: the 12-state indices, then (lag-aware) the
        # applied input at NX + j
        # (index arrays: a step indexes the plan with them, cheaper than with lists)
        self.parts = [(mpc, np.array(list(mpc.sub.state_indices)
                                     + ([NX + mpc.sub.input_index] if self.lag_aware else []),
                                     dtype=np.intp),
                       mpc.sub.input_index, mpc.sub.state_indices[mpc.sub.output_index])
                      for mpc in self.mpcs.values()]
        fr = self.frame
        if self.heading_frame:
            smask = np.concatenate([fr.state_mask, np.zeros(NU, dtype=bool)])
            for mpc, idx, j, _ in self.parts:
                mpc.set_heading_masks(smask[idx], fr.input_mask[[j]])
        default_backend = solver is None or (isinstance(solver, str) and solver == "daqp")
        self.stack: StackedQP | None = None
        if (batched and default_backend and not self.lag_aware
                and all(m.hard_first for m in self.mpcs.values())):
            self.stack = StackedQP(list(self.mpcs.values()), self.horizon, terminal,
                                   kwargs.get("check_tol", 1e-6),
                                   kwargs.get("unconstrained_first"))
            if self.heading_frame:
                self.stack.mpc.set_heading_masks(fr.state_mask, fr.input_mask)
        self.strategy: Strategy = (PerSubsystem() if self.stack is None
                                   else Stacked(self.stack))
        preview = self.mode == "preview"  # the unconstrained check's maps, built now
        for mpc in self.mpcs.values():
            mpc.prepare(("stage",) if preview else ("const",))
        if self.stack is not None:
            self.stack.mpc.prepare(("packed",) if preview else ("const",))
        self._dist: dict[str, Array | None] | None = dict.fromkeys(subs)
        self._dist_full = np.zeros(NX)  # what _dist is made of when it is None

    # ------------------------------------------------------------------ disturbance
    def set_disturbance(self, disturbance: Mapping[str, ArrayLike] | None,
                        offsets: tuple[Array, Array] | None = None,
                        full: Array | None = None) -> None:
        """Constant additive disturbances per subsystem for the prediction and the target.

        Parameters
        ----------
        disturbance : dict or None
            ``{"x": d_x (4,), "y": d_y (4,), "z": d_z (2,), "yaw": d_yaw (2,)}`` in the
            discrete model ``x⁺ = A x + B u + d`` (subsystem state units per step); missing
            names keep their value, ``None`` clears all. Holds until changed.
        offsets : (x_off (12,), u_off (4,)), optional
            The compensation of the resulting disturbances (each subsystem's selector target
            for ``r = 0``), from a caller that has computed it; skips the selector calls.
        full : ndarray, shape (12,), optional
            With ``offsets`` and every subsystem given: the 12-state vector whose entries
            the per-subsystem disturbances are (``disturbance[name] = full[indices]``, a
            finite float64 array): then this is :meth:`set_disturbance_vector`, the parts
            made from ``full`` when read. Not with the lag-aware MPC (the entries are
            checked).

        Notes
        -----
        Paper mode passes ``d`` to each subsystem's target selector; preview mode adds the
        steady-state compensation (the selector's target for ``r = 0`` and this ``d``) to
        every stage's target. Both modes use ``d`` in the prediction.
        """
        if (full is not None and offsets is not None and disturbance is not None
                and disturbance.keys() == self.mpcs.keys()
                and self.set_disturbance_vector(full, offsets)):
            return
        new = dict(self._disturbances())
        if disturbance is None:
            new = dict.fromkeys(self.mpcs)
        else:
            for name, d in disturbance.items():
                sub = self.mpcs.get(name)
                if sub is None:
                    raise ValueError(f"unknown subsystem {name!r}; expected one of "
                                     f"{list(self.mpcs)}")
                if d is None:
                    new[name] = None
                    continue
                n = sub.n
                if (type(d) is np.ndarray and d.dtype == np.float64 and d.shape == (n,)
                        and all_finite(d)):
                    new[name] = d  # the usual case (what np.asarray would return)
                    continue
                da = np.asarray(d, float)
                if self.lag_aware and da.shape == (n - 1,):  # none on the applied input
                    da = np.append(da, 0.0)
                if da.shape != (n,) or not np.isfinite(da).all():
                    raise ValueError(f"disturbance[{name!r}] must be {n} finite numbers, "
                                     f"got {d!r}")
                new[name] = da
        if offsets is None:
            x_off, u_off = np.zeros(NX), np.zeros(NU)
            for (mpc, idx, j, _), name in zip(self.parts, self.mpcs, strict=True):
                dn = new[name]
                if dn is not None:
                    tgt = mpc.selector.select(np.zeros(1), dn)
                    k = len(mpc.sub.state_indices)
                    x_off[idx[:k]] = tgt.x[:k]
                    u_off[j] = tgt.u[0]
        else:
            x_off, u_off = offsets
        self._dist = new
        self.planner.set_offsets(x_off, u_off)
        if self.stack is not None:
            self.stack.set_disturbance(list(new.values()))

    def set_disturbance_vector(self, full: Array, offsets: tuple[Array, Array]) -> bool:
        """:meth:`set_disturbance` for a caller that holds the disturbance as one vector
        and has computed its compensation (the offset-free MPC): each subsystem's
        disturbance is ``full[indices]``, made only when it is read.

        Parameters
        ----------
        full : ndarray, shape (12,)
            Finite float64 disturbance of the discrete model ``x⁺ = A x + B u + d``
            (heading-frame state units per sample); copied.
        offsets : (x_off (12,), u_off (4,))
            Each subsystem's selector target for ``r = 0`` under ``full``.

        Returns
        -------
        bool
            False, with nothing changed, when it does not apply (the lag-aware MPC, whose
            subsystems have an applied-input state, or ``full`` not as described): then call
            :meth:`set_disturbance`.
        """
        if (self.lag_aware or type(full) is not np.ndarray or full.dtype != np.float64
                or full.shape != (NX,) or not all_finite(full)):
            return False
        self._dist = None
        self._dist_full = full.copy()
        self.planner.set_offsets(*offsets)
        if self.stack is not None:
            self.stack.set_full_disturbance(full)
        return True

    def _disturbances(self) -> dict[str, Array | None]:
        """The disturbance per subsystem (made from the vector of
        :meth:`set_disturbance_vector` when that set it)."""
        d = self._dist
        if d is None:
            full = self._dist_full
            d = self._dist = {name: full[idx] for name, (_, idx, _, _)
                              in zip(self.mpcs, self.parts, strict=True)}
        return d

    @property
    def disturbances(self) -> list[Array | None]:
        """This step's disturbance per subsystem (``qp_names`` order; None: zero)."""
        return list(self._disturbances().values())

    def reset(self) -> None:
        """Clear previous plans and warm starts (disturbances are kept)."""
        for mpc in self.mpcs.values():
            mpc.reset()
        if self.stack is not None:
            self.stack.mpc.reset()
        if isinstance(self.strategy, Stacked):
            self.strategy.reset()
        self._u_applied = np.zeros(NU)
        self._clear_info()

    # ------------------------------------------------------------------ the step
    def plan(self, t: float, x: Array, reference: Reference) -> StepPlan:
        """The QP inputs of a step at ``t`` [s] from state ``x`` (12,) (nothing is solved;
        the heading frame's rotation is set as by :meth:`step`)."""
        return self._plan(t, check_step_args(t, x), reference)

    def _plan(self, t: float, xa: Array, reference: Reference) -> StepPlan:
        x0, xs, us, clipped = self.planner.reference_targets(t, xa, reference)
        if self.lag_aware:  # the applied inputs (heading frame) join the state
            fr = self.frame
            ua = self._u_applied.copy()
            if fr.s != 0.0 or fr.c != 1.0:
                torques_to_heading(ua, fr.c, fr.s, fr.ixy)
            x0 = np.concatenate([x0, ua])
            if self.mode == "preview":
                xs = np.hstack([xs, np.vstack([us, us[-1:]])])
        if self.mode == "preview":
            unr = ((False,) * 4 if clipped is None else
                   tuple(bool(clipped[idx].any() or clipped[NX + j])
                         for _, idx, j, _ in self.parts))
            return self.planner.make_plan(t, x0, xs, us, unr,
                                          None if self.lag_aware else self.planner.packed)
        fast = self.stack.targets(xs) if self.stack is not None else None
        if fast is not None:
            return self.planner.make_plan(t, x0, fast[0], fast[1], (False,) * 4)
        xr, ur = np.zeros(NX + (NU if self.lag_aware else 0)), np.zeros(NU)
        flags = []
        for (mpc, idx, j, out), d in zip(self.parts, self._disturbances().values(),
                                         strict=True):
            tgt = mpc.selector.select(xs[out:out + 1], d)
            xr[idx], ur[j] = tgt.x, tgt.u[0]
            flags.append(tgt.unreachable)
            if tgt.unreachable and self.planner.last_clip is None:
                self.planner.last_clip = Clip(mpc.name, math.nan, math.nan, float(t))
        return self.planner.make_plan(t, x0, xr, ur, tuple(flags))

    def step(self, t: float, x: Array, reference: Reference,
             disturbance: dict[str, ArrayLike] | None = None) -> Array:
        """Absolute input ``u = [ft, τx, τy, τz]`` (4,) for state ``x`` (12,) at ``t`` [s].

        ``disturbance`` (optional) is applied as :meth:`set_disturbance` before solving.
        """
        t0 = time.perf_counter()
        xa = step_args(t, x)
        if disturbance is not None:
            self.set_disturbance(disturbance)
        p = self._plan(t, xa, reference)
        du, rec = self.strategy.solve(self, p)
        u = self._ubar + du
        self._tilt(u, xa)
        self.frame.command_to_body(u)
        if self.lag_aware:  # the lag's state after this command is held for one sample
            a = self._lag
            self._u_applied = a * self._u_applied + (1.0 - a) * (u - self._ubar)
        clipped = self.clips.record(self.planner.last_clip)
        rec.command = u.copy()
        rec.target_unreachable = any(p.unreachable) or clipped
        rec.clipped = clipped
        rec.clipped_steps = self.clips.count
        rec.step_time_s = time.perf_counter() - t0
        self._info = rec
        return u

    @property
    def last_results(self) -> dict[str, StepInfo]:
        """Per-subsystem records of the last step with their plans (``info.qps``; built on
        demand), empty before a step."""
        qps = self._info.qps
        return {} if qps is None else qps
