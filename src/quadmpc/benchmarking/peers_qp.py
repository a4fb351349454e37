"""QP-solver peers called directly on our condensed QP (no modelling layer): OSQP (sparse
ADMM, warm-started, ``eps_abs = eps_rel = 1e-8`` with solution polishing) and proxsuite's
dense ProxQP (warm-started from the previous result).

Each solves, per QP of a step, the **soft** condensed QP (always feasible; its optimum equals
the hard one's whenever that is feasible), with the vectors built beforehand from the
controller's plans, so the timed work is the solver's update, solve and read-out. Both are
in the ``bench`` extra; a missing one is skipped with the reason.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.benchmarking.contenders import Part, prepare
from quadmpc.benchmarking.problems import MPCController, QPInputs, body_input, qp_parts
from quadmpc.control.mpc import StepPlan

__all__ = ["SOLVERS", "OsqpQP", "PreparedQPPeer", "ProxsuiteQP", "missing"]

Array = NDArray[np.float64]
INSTALL_HINT = "pip install quadmpc[bench]"
_BIG = 1e20  # proxsuite wants finite bounds


def missing(solver: str) -> str | None:
    """Why ``solver`` ("osqp" or "proxsuite") cannot run here (None if it can)."""
    if solver not in SOLVERS:
        return f"unknown QP solver {solver!r}"
    if importlib.util.find_spec(solver) is None:
        return f"{solver} is not installed ({INSTALL_HINT})"
    return None


class OsqpQP:
    """OSQP on one QP in daqp's layout (``[I; A]`` rows), warm-started, 1e-8, polished."""

    def __init__(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> None:
        import osqp
        import scipy.sparse as sp

        n = H.shape[0]
        self.n = n
        self.solver = osqp.OSQP()
        self.solver.setup(sp.csc_matrix(np.triu(H)), f, sp.csc_matrix(np.vstack([np.eye(n), A])),
                          lower, upper, eps_abs=1e-8, eps_rel=1e-8, polishing=True,
                          warm_starting=True, verbose=False, max_iter=100000)
        self.failures = 0

    def solve(self, f: Array, upper: Array, lower: Array) -> Array:
        """First ``n`` entries of the solution (NaN on failure)."""
        self.solver.update(q=f, l=lower, u=upper)
        res = self.solver.solve(raise_error=False)
        x = res.x
        if x is None or not np.all(np.isfinite(x)):
            self.failures += 1
            return np.full(self.n, np.nan)
        return np.asarray(x, float)


class ProxsuiteQP:
    """proxsuite's dense ProxQP on one QP (bounds and rows as ``l ≤ [I; A] z ≤ u``),
    warm-started from the previous result."""

    def __init__(self, H: Array, f: Array, A: Array, upper: Array, lower: Array) -> None:
        import proxsuite

        n, k = H.shape[0], A.shape[0]
        self.n = n
        self.C = np.vstack([np.eye(n), A])
        self.qp = proxsuite.proxqp.dense.QP(n, 0, n + k)
        self.qp.settings.eps_abs = 1e-9
        self.qp.init(H, f, None, None, self.C, np.maximum(lower, -_BIG),
                     np.minimum(upper, _BIG))
        self.qp.solve()  # a first result to warm-start from (set the guess after it)
        self.qp.settings.initial_guess = (
            proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT)
        self.failures = 0

    def solve(self, f: Array, upper: Array, lower: Array) -> Array:
        """The solution (NaN on failure)."""
        self.qp.update(g=f, l=np.maximum(lower, -_BIG), u=np.minimum(upper, _BIG))
        self.qp.solve()
        x = np.asarray(self.qp.results.x, float)
        if not np.all(np.isfinite(x)):
            self.failures += 1
            return np.full(self.n, np.nan)
        return x


SOLVERS: dict[str, Any] = {"osqp": OsqpQP, "proxsuite": ProxsuiteQP}
"""QP solver name → wrapper class."""


class PreparedQPPeer:
    """A control step from a QP solver called directly on our soft condensed QPs.

    Parameters
    ----------
    name : str
    solver : {"osqp", "proxsuite"}
    ctrl : DecoupledMPC or CoupledMPC
    plans : list of StepPlan
    inputs : list of list of QPInputs
        Per-QP inputs of the same steps (heading of the read-out).
    u_bar : ndarray, shape (4,)
    """

    def __init__(self, name: str, solver: str, ctrl: MPCController, plans: list[StepPlan],
                 inputs: list[list[QPInputs]], u_bar: Array) -> None:
        self.name = name
        self.parts: list[Part] = [(mpc, index, idx, True)
                                  for _, mpc, index, idx in qp_parts(ctrl)]
        self.data = [[prepare(q, p) for q in self.parts] for p in plans]
        self.inputs = inputs
        self.u_bar = np.asarray(u_bar, float)
        self._cls = SOLVERS[solver]
        self.qps: list[Any] = []
        self.reset()

    @property
    def failures(self) -> int:
        """Solves that returned no finite solution."""
        return int(sum(q.failures for q in self.qps))

    def reset(self) -> None:
        """Set the solvers up afresh (no warm start carried over)."""
        self.qps = [self._cls(*d) for d in self.data[0]]

    def step(self, k: int) -> Array:
        """Solve the QPs of step ``k``; absolute input."""
        u = self.u_bar.copy()
        for (mpc, index, _, _), q, (_, f, _, up, lo) in zip(self.parts, self.qps, self.data[k],
                                                            strict=True):
            u[index] += q.solve(f, up, lo)[:mpc.m]
        return body_input(u, self.inputs[k])
