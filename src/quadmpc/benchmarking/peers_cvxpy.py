"""The same MPC QPs written as parametrized CVXPY problems — what a YALMIP user would write.

The problem is built once with ``cp.Parameter`` for the initial state, the per-stage
state and input targets and the state/input boxes (the controller's heading frame scales the
tilt/rate and torque boxes with the yaw, so each step's boxes are set from its
:class:`~quadmpc.benchmarking.problems.QPInputs`), so every solve after the first reuses
CVXPY's compiled problem (DPP). The stage errors are auxiliary variables
(``E = X − X_ref``), which is how CVXPY's documentation keeps a tracking cost
DPP-compliant for its QP path. Solved warm-started with CLARABEL at its defaults, or with
OSQP at 1e-8 with solution polishing (measured on the 60 first circle steps: at OSQP's
defaults the first move is off by up to 8e-3 decoupled / 4e-5 coupled; at 1e-6 with
polishing by ~6e-6). On the circle both agree with ours to ~3e-9 or better (100-step run,
all four configurations). When the exact-penalty slack is active (the hover start from 40°
roll) the objective is ~1e5 times its usual size and both fall short: CLARABEL by up to
~3e-5 in the first move, OSQP by failing to converge in 1e5 iterations on some steps;
CLARABEL at 1e-10 (``settings=``) and IPOPT agree to 1e-7 there.
The benchmark reports such disagreements rather than hiding them.
"""

from __future__ import annotations

import importlib.util
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.benchmarking.problems import QPInputs, QPSpec

__all__ = ["CVXPY_SOLVERS", "CvxpyMPC", "missing"]

Array = NDArray[np.float64]

CVXPY_SOLVERS: dict[str, dict[str, Any]] = {
    "OSQP": {"eps_abs": 1e-8, "eps_rel": 1e-8, "polishing": True, "polish_refine_iter": 10,
             "max_iter": 100000},
    "CLARABEL": {},
}
"""Solver name → keyword settings passed to ``Problem.solve``."""

INSTALL_HINT = "pip install quadmpc[bench]"


def missing(solver: str) -> str | None:
    """Why ``solver`` cannot run under CVXPY here (``None`` if it can)."""
    if importlib.util.find_spec("cvxpy") is None:
        return f"cvxpy is not installed ({INSTALL_HINT})"
    import cvxpy as cp

    if solver not in cp.installed_solvers():
        return f"CVXPY has no {solver} solver installed ({INSTALL_HINT})"
    return None


class CvxpyMPC:
    """One MPC QP (:class:`~quadmpc.benchmarking.problems.QPSpec`) as a CVXPY problem.

    Parameters
    ----------
    spec : QPSpec
    solver : {"OSQP", "CLARABEL"}
    settings : dict, optional
        Solver settings replacing :data:`CVXPY_SOLVERS` ``[solver]``.
    """

    def __init__(self, spec: QPSpec, solver: str, settings: dict[str, Any] | None = None
                 ) -> None:
        import cvxpy as cp

        if solver not in CVXPY_SOLVERS:
            raise ValueError(f"solver must be one of {sorted(CVXPY_SOLVERS)}, got {solver!r}")
        self.spec = spec
        self.solver = solver
        self.settings = dict(CVXPY_SOLVERS[solver] if settings is None else settings)
        n, m, N = spec.n, spec.m, spec.N
        self.x0 = cp.Parameter(n, name="x0")
        self.x_ref = cp.Parameter((N + 1, n), name="x_ref")
        self.u_ref = cp.Parameter((N, m), name="u_ref")
        X = cp.Variable((N + 1, n), name="x")
        U = cp.Variable((N, m), name="u")
        E = cp.Variable((N + 1, n), name="e")
        V = cp.Variable((N, m), name="v")
        self.u_lo = cp.Parameter(m, name="u_lo", value=spec.u_lo)
        self.u_hi = cp.Parameter(m, name="u_hi", value=spec.u_hi)
        self._hi = np.flatnonzero(np.isfinite(spec.x_hi))
        self._lo = np.flatnonzero(np.isfinite(spec.x_lo))
        self.x_hi = cp.Parameter(max(self._hi.size, 1), name="x_hi")
        self.x_lo = cp.Parameter(max(self._lo.size, 1), name="x_lo")
        self.x_hi.value = spec.x_hi[self._hi] if self._hi.size else np.zeros(1)
        self.x_lo.value = spec.x_lo[self._lo] if self._lo.size else np.zeros(1)
        cons = [X[0] == self.x0, E == X - self.x_ref, V == U - self.u_ref]
        cost: Any = 0
        for k in range(N):
            cons += [X[k + 1] == spec.A @ X[k] + spec.B @ U[k],
                     U[k] >= self.u_lo, U[k] <= self.u_hi]
            cost += cp.quad_form(E[k], spec.Q) + cp.quad_form(V[k], spec.R)
        if np.any(spec.P):
            cost += cp.quad_form(E[N], cp.psd_wrap(spec.P))
        if spec.soft:
            S = cp.Variable(N, name="s", nonneg=True)
            hi, lo = self._hi, self._lo
            for k in range(1, N + 1):
                if hi.size:
                    cons.append(X[k, hi] <= self.x_hi + S[k - 1])
                if lo.size:
                    cons.append(X[k, lo] >= self.x_lo - S[k - 1])
            if spec.terminal_F is not None and spec.terminal_f is not None:
                cons.append(spec.terminal_F @ E[N] <= spec.terminal_f + S[N - 1])
            cost += spec.rho * cp.sum(S) + 0.5 * spec.eps * cp.sum_squares(S)
        elif spec.terminal_F is not None and spec.terminal_f is not None:
            cons.append(spec.terminal_F @ E[N] <= spec.terminal_f)
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        if not self.problem.is_dpp():
            raise RuntimeError("the CVXPY MPC problem is not DPP; it would recompile per solve")
        self.U = U
        self.failures = 0
        self.inaccurate = 0
        self._cp = cp

    def reset(self) -> None:
        """Nothing to clear (CVXPY's warm start is kept by the solver interface)."""

    def solve(self, inp: QPInputs) -> Array:
        """First move ``u_0`` (m,) for these QP data; NaN if the solve failed."""
        self.x0.value = inp.x0
        self.x_ref.value = inp.x_ref
        self.u_ref.value = inp.u_ref
        x_lo, x_hi, u_lo, u_hi = inp.boxes(self.spec)
        self.u_lo.value = u_lo
        self.u_hi.value = u_hi
        if self._hi.size:
            self.x_hi.value = x_hi[self._hi]
        if self._lo.size:
            self.x_lo.value = x_lo[self._lo]
        try:
            with warnings.catch_warnings():  # "optimal_inaccurate" is counted, not printed
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=self.solver, warm_start=True, **self.settings)
        except self._cp.error.SolverError:
            self.failures += 1
            return np.full(self.spec.m, np.nan)
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.U.value is None:
            self.failures += 1
            return np.full(self.spec.m, np.nan)
        if self.problem.status == "optimal_inaccurate":
            self.inaccurate += 1
        return np.asarray(self.U.value[0], float)
