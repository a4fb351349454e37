"""Contenders that replay a recorded run: our controllers, the bare QP solver, the LQR law,
and a wrapper that turns any per-QP solve function (a peer tool) into a whole control step.

Every contender returns the absolute input ``[ft, τx, τy, τz]`` (4,) for recorded step
``k`` (see :class:`~quadmpc.benchmarking.timing.Contender`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..control.base import Controller
from ..control.lqr import reference_state
from ..model import PSI, wrap_angle
from .problems import MPCController, QPInputs, RecordedRun, _parts, body_input

__all__ = ["BareDAQP", "ControllerReplay", "LQRLaw", "QPPeer", "SolveFn"]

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


class BareDAQP:
    """The floor for our formulation: only the daqp calls on our prepared QP data.

    The QP matrices and vectors of every step are built beforehand with
    :meth:`~quadmpc.control.mpc.LinearMPC.qp_data`; the timed work per step is, for each
    QP, ``model.update(f, upper, lower)`` and ``model.solve()`` on a daqp model set up once
    (warm-started from the previous working set, as our backend does), or with
    ``cold=True`` the one-shot ``daqp.solve`` (set-up and factorization every call). Where
    our MPC tries the hard-constrained QP first (``hard_first``), so does this: the soft QP
    is solved only when the hard one fails, exactly as in the controller.

    Parameters
    ----------
    name : str
    ctrl : DecoupledMPC or CoupledMPC
        Whose QPs (and solver settings) to use.
    inputs : list of list of QPInputs
    u_bar : ndarray, shape (4,)
    cold : bool
    """

    def __init__(self, name: str, ctrl: MPCController, inputs: list[list[QPInputs]],
                 u_bar: Array, cold: bool = False) -> None:
        import daqp

        self.name = name
        self._daqp = daqp
        mpcs = [mpc for _, mpc, _ in _parts(ctrl)]
        self.m = [mpc.m for mpc in mpcs]
        self.index = [inp.input_index for inp in inputs[0]]
        self.hard = [getattr(mpc, "hard_solver", None) is not None for mpc in mpcs]
        self.inputs = inputs
        self.soft_data = []
        self.hard_data = []
        for step in inputs:  # the boxes of each step's heading frame, as the controller's
            soft, hard = [], []
            for mpc, inp, h in zip(mpcs, step, self.hard, strict=True):
                mpc._set_heading_scale(inp.kappa)
                soft.append(mpc.qp_data(inp.x0, inp.x_ref, inp.u_ref))
                hard.append(mpc.qp_data(inp.x0, inp.x_ref, inp.u_ref, soft=False) if h
                            else None)
            self.soft_data.append(soft)
            self.hard_data.append(hard)
        slv = mpcs[0].solver
        self.settings = {"primal_tol": float(getattr(slv, "primal_tol", 1e-9)),
                         "dual_tol": float(getattr(slv, "dual_tol", 1e-12)),
                         "iter_limit": int(getattr(slv, "iter_limit", 1000))}
        self.cold = bool(cold)
        self.u_bar = np.asarray(u_bar, float)
        self.soft_models: list[object] = []
        self.hard_models: list[object | None] = []
        self.failures = 0
        self.soft_solves = 0
        self.reset()

    def _model(self, data: tuple[Array, ...]) -> object:
        model = self._daqp.Model()
        model.settings = self.settings
        model.setup(*data)
        return model

    def reset(self) -> None:
        """Set the daqp models up afresh (no warm start carried over)."""
        self.soft_models = [self._model(d) for d in self.soft_data[0]]
        self.hard_models = [None if d is None else self._model(d) for d in self.hard_data[0]]

    def _solve(self, model: object | None, data: tuple[Array, ...]) -> tuple[Array, int]:
        if self.cold or model is None:
            z, _, flag, _ = self._daqp.solve(*data, **self.settings)
        else:
            _, f, _, up, lo = data
            model.update(f=f, bupper=up, blower=lo)  # type: ignore[attr-defined]
            z, _, flag, _ = model.solve()  # type: ignore[attr-defined]
        return z, int(flag)

    def step(self, k: int) -> Array:
        """The daqp solves of step ``k``; absolute input."""
        u = self.u_bar.copy()
        for i, soft in enumerate(self.soft_data[k]):
            hard = self.hard_data[k][i]
            flag = 0
            if hard is not None:
                z, flag = self._solve(self.hard_models[i], hard)
            if flag <= 0:
                self.soft_solves += 1
                z, flag = self._solve(self.soft_models[i], soft)
                if flag <= 0:
                    self.failures += 1
            u[self.index[i]] += z[: self.m[i]]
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
