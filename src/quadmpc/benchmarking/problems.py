"""The benchmark's workload: a recorded closed-loop run and the QPs solved along it.

:func:`record_run` runs one of our MPC controllers in closed loop on the nonlinear plant and
keeps the states it saw. Every contender then replays those same states, so all of them
solve the same sequence of problems. :func:`capture_qp_inputs` gives, for every recorded
step, what each of the controller's QPs is made of — the (deviation) initial state and the
targets of the controller's public :meth:`~quadmpc.control.mpc.DecoupledMPC.plan` — so a
peer tool can be handed exactly the problem our QP engine solves. :class:`QPSpec` is the QP
written plainly (horizon, model, weights, nominal boxes, soft-constraint penalty, terminal
ingredient), which the peer modules turn into CVXPY / CasADi problems; the boxes are
parameters there, set per step from :class:`QPInputs` (the heading frame scales them with
the yaw).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, LinearMPC, StepPlan
from quadmpc.control.mpc.heading import torques_to_body
from quadmpc.experiments.scenario import Scenario, run_scenario
from quadmpc.references.sample import Reference

__all__ = ["QPInputs", "QPSpec", "RecordedRun", "body_input", "capture_plans",
           "capture_qp_inputs", "qp_parts", "qp_specs", "record_run", "step_boxes"]

Array = NDArray[np.float64]
MPCController = DecoupledMPC | CoupledMPC


@dataclass(frozen=True)
class QPSpec:
    """One MPC QP in plain (sparse) form, as a user of a modelling tool would write it::

        min  Σ_{k<N} (x_k−xr_k)ᵀQ(x_k−xr_k) + (u_k−ur_k)ᵀR(u_k−ur_k) + (x_N−xr_N)ᵀP(x_N−xr_N)
             + Σ_{k=1..N} (ρ s_k + ½ ε s_k²)
        s.t. x_0 = x0,  x_{k+1} = A x_k + B u_k,  u_lo ≤ u_k ≤ u_hi,  s_k ≥ 0,
             x_lo − s_k ≤ x_k ≤ x_hi + s_k  (k = 1..N, finite bounds only),
             A_f (x_N − xr_N) ≤ b_f + s_N   (terminal set, if any)

    Attributes
    ----------
    name : str
        ``"x"``, ``"y"``, ``"z"``, ``"yaw"`` or ``"full"``.
    A, B : ndarray, shapes (n, n), (n, m)
    N : int
    Q, R, P : ndarray, shapes (n, n), (m, m), (n, n)
        ``P`` is zero for ``terminal="none"``.
    x_lo, x_hi : ndarray, shape (n,)
        Soft state bounds (``±inf`` for none).
    u_lo, u_hi : ndarray, shape (m,)
        Hard input bounds.
    rho, eps : float
        Linear and quadratic slack weights.
    terminal_F, terminal_f : ndarray or None
        Terminal set rows ``(k, n)`` and ``(k,)``.
    soft : bool
        False when no state bound is finite (no slacks at all).
    """

    name: str
    A: Array
    B: Array
    N: int
    Q: Array
    R: Array
    P: Array
    x_lo: Array
    x_hi: Array
    u_lo: Array
    u_hi: Array
    rho: float
    eps: float
    terminal_F: Array | None
    terminal_f: Array | None
    soft: bool

    @property
    def n(self) -> int:
        """State dimension."""
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        """Input dimension."""
        return int(self.B.shape[1])

    @classmethod
    def from_mpc(cls, mpc: LinearMPC, name: str) -> QPSpec:
        """The QP that ``mpc`` condenses and solves."""
        P = np.zeros_like(mpc.P) if mpc.terminal == "none" else mpc.P
        ts = mpc.terminal_set if mpc.terminal == "set" else None
        return cls(name, mpc.A, mpc.B, mpc.N, mpc.Q, mpc.R, P, mpc.state_box.lower,
                   mpc.state_box.upper, mpc.input_box.lower, mpc.input_box.upper,
                   mpc.soft_penalty, mpc.soft_quadratic,
                   None if ts is None else ts.F, None if ts is None else ts.f,
                   bool(mpc.n_soft))


@dataclass(frozen=True)
class QPInputs:
    """The data of one QP at one step.

    Attributes
    ----------
    name : str
        Which QP (subsystem name or ``"full"``).
    x0 : ndarray, shape (n,)
        Initial deviation state (yaw unwrapped towards the reference, as the controller does).
    x_ref : ndarray, shape (N + 1, n)
        State target per stage (a constant target repeated in paper mode).
    u_ref : ndarray, shape (N, m)
        Input target per stage (deviation form).
    input_index : list of int
        Where the QP's inputs go in ``[δft, τx, τy, τz]``.
    heading : tuple of float
        ``(cos ψ, sin ψ, Ix/Iy)`` of the controller's heading frame at this step (the QP is
        written in it; ``(1, 0, ·)`` when the rotation is off or ψ = 0); see
        :func:`body_input`.
    kappa : tuple of float
        The heading frame's box scale at this step (tilt/rate, torque), 1 at ψ = 0.
    x_lo, x_hi : ndarray, shape (n,), or None
        This step's soft state bounds: the QP's nominal box with the rotated tilt/rate
        coordinates scaled by ``kappa[0]`` (``None``: the nominal box of :class:`QPSpec`).
    u_lo, u_hi : ndarray, shape (m,), or None
        This step's hard input bounds, the rotated torques scaled by ``kappa[1]``.
    """

    name: str
    x0: Array
    x_ref: Array
    u_ref: Array
    input_index: list[int]
    heading: tuple[float, float, float] = (1.0, 0.0, 1.0)
    kappa: tuple[float, float] = (1.0, 1.0)
    x_lo: Array | None = None
    x_hi: Array | None = None
    u_lo: Array | None = None
    u_hi: Array | None = None

    def boxes(self, spec: QPSpec) -> tuple[Array, Array, Array, Array]:
        """``(x_lo, x_hi, u_lo, u_hi)`` of this step (the spec's nominal box where unset)."""
        return (spec.x_lo if self.x_lo is None else self.x_lo,
                spec.x_hi if self.x_hi is None else self.x_hi,
                spec.u_lo if self.u_lo is None else self.u_lo,
                spec.u_hi if self.u_hi is None else self.u_hi)


def step_boxes(mpc: LinearMPC, kappa: tuple[float, float]
               ) -> tuple[Array, Array, Array, Array]:
    """``(x_lo, x_hi, u_lo, u_hi)`` (shapes (n,), (n,), (m,), (m,)) that ``mpc`` solves with
    at heading-frame box scale ``kappa`` (:meth:`LinearMPC.boxes`; ``mpc`` is not changed)."""
    return mpc.boxes(kappa)


def body_input(u: Array, inputs: list[QPInputs]) -> Array:
    """In place: the torques of an input assembled from the heading-frame QPs of one step
    mapped back to the body, as the controller does (identity at ψ = 0); returns ``u``."""
    c, s, ixy = inputs[0].heading
    if s != 0.0 or c != 1.0:
        torques_to_body(u, c, s, ixy)
    return u


def qp_specs(ctrl: MPCController) -> list[QPSpec]:
    """The QPs of a controller: four subsystems for :class:`DecoupledMPC`, one for
    :class:`CoupledMPC`, in the order of :func:`capture_qp_inputs`."""
    return [QPSpec.from_mpc(mpc, name) for name, mpc, _, _ in qp_parts(ctrl)]


def qp_parts(ctrl: MPCController) -> list[tuple[str, LinearMPC, list[int], list[int]]]:
    """``(name, mpc, input_index, state_index)`` of every QP of ``ctrl`` (the subsystems of a
    :class:`DecoupledMPC`, the full model of a :class:`CoupledMPC`)."""
    if isinstance(ctrl, DecoupledMPC):
        return [(name, mpc, [mpc.sub.input_index], list(mpc.sub.state_indices))
                for name, mpc in ctrl.mpcs.items()]
    if isinstance(ctrl, CoupledMPC):
        return [("full", ctrl.mpc, [0, 1, 2, 3], list(range(12)))]
    raise ValueError(f"expected a DecoupledMPC or CoupledMPC, got {type(ctrl).__name__}")


def capture_plans(ctrl: MPCController, run: RecordedRun) -> list[StepPlan]:
    """``ctrl.plan`` at every recorded step (the QP inputs of each step, no disturbance)."""
    return [ctrl.plan(float(run.t[k]), np.asarray(run.x[k], float), run.reference)
            for k in range(run.steps)]


def capture_qp_inputs(ctrl: MPCController, run: RecordedRun,
                      plans: list[StepPlan] | None = None) -> list[list[QPInputs]]:
    """What each QP of ``ctrl.step`` is solved with, at every recorded step.

    Uses the controller's public :meth:`~quadmpc.control.mpc.DecoupledMPC.plan` (reference
    sampling, heading frame, targets), as its ``step`` does, without disturbance. That these
    are the very QPs the controller solves is checked by the benchmark itself: the bare
    solver and every peer must reproduce the controller's first move.

    Parameters
    ----------
    ctrl : DecoupledMPC or CoupledMPC
    run : RecordedRun
    plans : list of StepPlan, optional
        :func:`capture_plans` of this run (computed if not given).

    Returns
    -------
    list of list of QPInputs
        ``inputs[k][i]``: QP ``i`` (order of :func:`qp_specs`) at step ``k``.
    """
    parts = qp_parts(ctrl)
    out: list[list[QPInputs]] = []
    for p in plans if plans is not None else capture_plans(ctrl, run):
        step: list[QPInputs] = []
        for name, mpc, index, idx in parts:
            xr = p.x_ref[:, idx] if p.x_ref.ndim == 2 else p.x_ref[idx]
            ur = p.u_ref[:, index] if p.u_ref.ndim == 2 else p.u_ref[index]
            step.append(_inputs(name, p.x0[idx], xr, ur, index, mpc, p.heading, p.kappa))
        out.append(step)
    return out


def _inputs(name: str, x0: Any, xr: Any, ur: Any, index: list[int],
            mpc: LinearMPC, heading: tuple[float, float, float],
            kappa: tuple[float, float]) -> QPInputs:
    """Copies, with constant targets repeated per stage and this step's boxes."""
    N, n, m = mpc.N, mpc.n, mpc.m
    xr_a = np.array(np.broadcast_to(np.asarray(xr, float), (N + 1, n)))
    ur_a = np.array(np.broadcast_to(np.asarray(ur, float), (N, m)))
    x_lo, x_hi, u_lo, u_hi = step_boxes(mpc, kappa)
    return QPInputs(name, np.array(x0, float), xr_a, ur_a, list(index), heading, kappa,
                    x_lo, x_hi, u_lo, u_hi)


@dataclass(frozen=True)
class RecordedRun:
    """States a controller saw in one closed-loop run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Step times [s].
    x : ndarray, shape (n, 12)
        States at those times.
    reference : Reference
    scenario : str
    exit_reason : str
    rmse_xyz : float
        [m].
    fallbacks, slack_steps : int
        Steps that used a fallback / active slack in the recorded run.
    """

    t: Array
    x: Array
    reference: Reference
    scenario: str
    exit_reason: str
    rmse_xyz: float
    fallbacks: int
    slack_steps: int

    @property
    def steps(self) -> int:
        """Number of recorded steps."""
        return int(self.t.size)

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {"scenario": self.scenario, "steps": self.steps,
                "exit_reason": self.exit_reason, "rmse_xyz": self.rmse_xyz,
                "fallbacks": self.fallbacks, "slack_steps": self.slack_steps}


def record_run(scenario: Scenario, ctrl: MPCController, steps: int) -> RecordedRun:
    """Run ``ctrl`` in closed loop on ``scenario`` for ``steps`` control steps.

    The scenario's duration is replaced by ``steps · dt``.

    Returns
    -------
    RecordedRun
    """
    import dataclasses

    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps!r}")
    sc = dataclasses.replace(scenario, duration=steps * scenario.dt)
    res = run_scenario(sc, ctrl)
    n = int(res.u_cmd.shape[0])
    return RecordedRun(res.t[:n].copy(), res.x[:n].copy(), sc.reference, sc.name,
                       res.exit_reason.value, float(res.metrics["rmse"]["xyz"]),
                       int(res.metrics["fallbacks"]), int(res.metrics["slack_steps"]))
