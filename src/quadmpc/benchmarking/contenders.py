"""Contenders that replay a recorded run: our controllers, the bare QP solver, the LQR law,
and a wrapper that turns any per-QP solve function (a peer tool) into a whole control step.

Every contender returns the absolute input ``[ft, τx, τy, τz]`` (4,) for recorded step
``k`` (see :class:`~quadmpc.benchmarking.timing.Contender`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from quadmpc.benchmarking.problems import MPCController, QPInputs, RecordedRun, body_input, qp_parts
from quadmpc.control.base import Controller
from quadmpc.control.lqr import reference_state
from quadmpc.control.mpc import DecoupledMPC, LinearMPC, StepPlan
from quadmpc.vehicles.model import PSI, wrap_angle

__all__ = ["BareDAQP", "ControllerReplay", "LQRLaw", "QPPeer", "SolveFn", "prepare", "step_qps"]

Array = NDArray[np.float64]
SolveFn = Callable[[QPInputs], Array]
"""``solve(inputs) -> u_0 (m,)``: one QP's first move (deviation form); NaN on failure."""


class ControllerReplay:
    """A controller's full ``step`` (reference sampling, target selection, QP, checks) on the
    recorded states.

    Parameters
    ----------
    name : str
    controller : Controller
    run : RecordedRun
    """

    def __init__(self, name: str, controller: Controller, run: RecordedRun) -> None:
        self.name = name
        self.controller = controller
        self.t = [float(v) for v in run.t]
        self.x = [np.array(v) for v in run.x]
        self.reference = run.reference

    def reset(self) -> None:
        """Reset the controller (plans, warm starts)."""
        self.controller.reset()

    def step(self, k: int) -> Array:
        """``controller.step`` at recorded step ``k``."""
        return self.controller.step(self.t[k], self.x[k], self.reference)


class QPPeer:
    """A control step built from per-QP solve functions: the QP data (initial state and
    targets from our controller's target selection) are prepared beforehand, so the timed
    work is the tool's parameter update, solve and read-out of the first move.

    Parameters
    ----------
    name : str
    solvers : sequence of SolveFn
        One per QP, in the order of ``inputs[k]``.
    inputs : list of list of QPInputs
        ``inputs[k][i]``: QP ``i`` at step ``k``.
    u_bar : ndarray, shape (4,)
        Hover input added to the assembled deviation input.
    reset : callable, optional
        Clears the tools' warm starts.
    """

    def __init__(self, name: str, solvers: Sequence[SolveFn], inputs: list[list[QPInputs]],
                 u_bar: Array, reset: Callable[[], None] | None = None) -> None:
        self.name = name
        self.solvers = list(solvers)
        self.inputs = inputs
        self.u_bar = np.asarray(u_bar, float)
        self._reset = reset

    def reset(self) -> None:
        """Clear warm starts (if the tool keeps any)."""
        if self._reset is not None:
            self._reset()

    def step(self, k: int) -> Array:
        """Solve every QP of step ``k`` and assemble the absolute input."""
        u = self.u_bar.copy()
        for solve, inp in zip(self.solvers, self.inputs[k], strict=True):
            u[inp.input_index] += solve(inp)
        return body_input(u, self.inputs[k])


QPData = tuple[Array, Array, Array, Array, Array]
Part = tuple[LinearMPC, list[int], list[int], bool]
"""``(mpc, input_index, state_index, soft)``: one QP of a step and where its move goes."""


def step_qps(ctrl: MPCController) -> tuple[list[Part], list[Part]]:
    """The QPs a step of ``ctrl`` solves: ``(primary, backup)``, the backup solved only when
    a primary QP fails. The decoupled controller with its stacked QP: the stacked hard QP,
    backed by the four soft subsystem QPs; otherwise each QP's hard form (where the MPC tries
    it first) backed by its soft form."""
    if isinstance(ctrl, DecoupledMPC) and ctrl.stack is not None:
        soft = [(mpc, index, idx, True) for _, mpc, index, idx in qp_parts(ctrl)]
        return [(ctrl.stack.mpc, [0, 1, 2, 3], list(range(12)), False)], soft
    parts = qp_parts(ctrl)
    if all(mpc.hard_solver is not None for _, mpc, _, _ in parts):
        return ([(mpc, index, idx, False) for _, mpc, index, idx in parts],
                [(mpc, index, idx, True) for _, mpc, index, idx in parts])
    return [(mpc, index, idx, True) for _, mpc, index, idx in parts], []


def prepare(part: Part, plan: StepPlan, as_solved: bool = False) -> QPData:
    """The QP data of ``part`` at ``plan`` (this step's box scale), in daqp's form
    (``as_solved``: in the units the backend solves it, see ``LinearMPC.qp_data``)."""
    mpc, index, idx, soft = part
    xr = plan.x_ref[:, idx] if plan.x_ref.ndim == 2 else plan.x_ref[idx]
    ur = plan.u_ref[:, index] if plan.u_ref.ndim == 2 else plan.u_ref[index]
    kappa = mpc.kappa
    mpc.set_box_scale(plan.kappa)
    data = mpc.qp_data(plan.x0[idx], xr, ur, soft=soft, as_solved=as_solved)
    mpc.set_box_scale(kappa)
    return data


class BareDAQP:
    """The floor for our formulation: only the daqp calls of the QP(s) the step solves.

    The QPs are those of :func:`step_qps` (for the decoupled controller the **stacked** QP,
    one call, as its step solves it), their vectors built beforehand from the controller's
    plans with :meth:`~quadmpc.control.mpc.LinearMPC.qp_data` in the units the backend
    solves them (scaled where the MPC scales its QPs). The timed work per step is
    ``model.update(f, upper, lower)`` and ``model.solve()`` on daqp models set up once
    (warm-started, as our backend), or with ``cold=True`` the one-shot ``daqp.solve``. The
    backup QPs are solved only when a primary one fails, as in the controller. (The step
    itself skips the solver when the unconstrained optimum is feasible; this floor never
    does.)

    Parameters
    ----------
    name : str
    ctrl : DecoupledMPC or CoupledMPC
    plans : list of StepPlan
        The controller's plans of the recorded run.
    inputs : list of list of QPInputs
        The per-QP inputs of the same steps (for the heading of the read-out).
    u_bar : ndarray, shape (4,)
    cold : bool
    """

    def __init__(self, name: str, ctrl: MPCController, plans: list[StepPlan],
                 inputs: list[list[QPInputs]], u_bar: Array, cold: bool = False) -> None:
        import daqp

        self.name = name
        self._daqp = daqp
        self.primary, self.backup = step_qps(ctrl)
        self.inputs = inputs
        self.data = [([prepare(q, p, True) for q in self.primary],
                      [prepare(q, p, True) for q in self.backup]) for p in plans]
        slv = self.primary[0][0].solver
        self.settings = {"primal_tol": float(getattr(slv, "primal_tol", 1e-9)),
                         "dual_tol": float(getattr(slv, "dual_tol", 1e-12)),
                         "iter_limit": int(getattr(slv, "iter_limit", 1000))}
        self.cold = bool(cold)
        self.u_bar = np.asarray(u_bar, float)
        self.models: tuple[list[object], list[object]] = ([], [])
        self.failures = 0
        self.soft_solves = 0
        self.reset()

    def _model(self, data: QPData) -> object:
        model = self._daqp.Model()
        model.settings = self.settings
        model.setup(*data)
        return model

    def reset(self) -> None:
        """Set the daqp models up afresh (no warm start carried over)."""
        first = self.data[0]
        self.models = ([self._model(d) for d in first[0]], [self._model(d) for d in first[1]])

    def _solve(self, model: object, data: QPData) -> tuple[Array, int]:
        if self.cold:
            z, _, flag, _ = self._daqp.solve(*data, **self.settings)
        else:
            _, f, _, up, lo = data
            model.update(f=f, bupper=up, blower=lo)  # type: ignore[attr-defined]
            z, _, flag, _ = model.solve()  # type: ignore[attr-defined]
        return z, int(flag)

    def step(self, k: int) -> Array:
        """The daqp solves of step ``k``; absolute input."""
        u = self.u_bar.copy()
        prim, back = self.data[k]
        ok = True
        for (mpc, index, _, _), model, d in zip(self.primary, self.models[0], prim,
                                                 strict=True):
            z, flag = self._solve(model, d)
            ok = ok and flag > 0
            u[index] += z[:mpc.m] * mpc.z_scale[:mpc.m]
        if not ok and self.backup:
            u = self.u_bar.copy()
            self.soft_solves += 1
            for (mpc, index, _, _), model, d in zip(self.backup, self.models[1], back,
                                                     strict=True):
                z, flag = self._solve(model, d)
                if flag <= 0:
                    self.failures += 1
                u[index] += z[:mpc.m] * mpc.z_scale[:mpc.m]
        elif not ok:
            self.failures += 1
        return body_input(u, self.inputs[k])


class LQRLaw:
    """The unconstrained LQR law ``u = ū + K (x − x_ref)`` with the target computed
    beforehand: one matrix–vector product, the floor of any feedback law.

    Parameters
    ----------
    name : str
    K : ndarray, shape (4, 12)
        Gain (``u = K x`` convention).
    run : RecordedRun
    u_bar : ndarray, shape (4,)
    g : float
        Gravity [m/s²] (for the reference tilt).
    """

    def __init__(self, name: str, K: Array, run: RecordedRun, u_bar: Array, g: float) -> None:
        self.name = name
        self.K = np.asarray(K, float)
        self.u_bar = np.asarray(u_bar, float)
        s = run.reference.sample(run.t)
        self.x = [np.array(v) for v in run.x]
        self.x_ref = []
        for k in range(run.steps):
            xr = reference_state(np.asarray(s.position[k]), np.asarray(s.velocity[k]),
                                 np.asarray(s.acceleration[k]), float(s.yaw[k]), g)
            xr[PSI] = run.x[k][PSI] - float(wrap_angle(run.x[k][PSI] - xr[PSI]))
            self.x_ref.append(xr)

    def reset(self) -> None:
        """Stateless."""

    def step(self, k: int) -> Array:
        """``ū + K (x_k − x_ref,k)``."""
        return self.u_bar + self.K @ (self.x[k] - self.x_ref[k])
