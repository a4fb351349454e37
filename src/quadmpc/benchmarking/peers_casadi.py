"""The same MPC QPs through CasADi's ``Opti`` stack — the engine under do-mpc.

The problem is written once with ``opti.parameter`` for the initial state, the per-stage
targets and the state/input boxes (set per step from
:class:`~quadmpc.benchmarking.problems.QPInputs`: the controller's heading frame scales the
tilt/rate and torque boxes with the yaw), in the same plain form as
:class:`~quadmpc.benchmarking.problems.QPSpec`, and solved either with IPOPT (the NLP
solver a do-mpc user gets by default) or with a QP solver from the CasADi wheel (qpOASES,
CasADi's ``conic`` interface). Each solve is warm-started
from the previous solution (``set_initial``), as do-mpc does.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.benchmarking.problems import QPInputs, QPSpec

__all__ = ["CASADI_SOLVERS", "CasadiMPC", "missing"]

Array = NDArray[np.float64]

CASADI_SOLVERS: dict[str, tuple[str, dict[str, Any], dict[str, Any]]] = {
    "ipopt": ("nlp", {"print_time": False},
              {"print_level": 0, "sb": "yes", "tol": 1e-10}),
    "qpoases": ("conic", {"print_time": False, "printLevel": "none", "sparse": True,
                          "error_on_fail": False}, {}),
}
"""Name → (Opti problem type, solver options, plugin options)."""

INSTALL_HINT = "pip install quadmpc[bench]"


def missing(solver: str) -> str | None:
    """Why ``solver`` cannot run under CasADi here (``None`` if it can)."""
    if importlib.util.find_spec("casadi") is None:
        return f"casadi is not installed ({INSTALL_HINT})"
    import casadi as ca

    kind = CASADI_SOLVERS.get(solver, ("", {}, {}))[0]
    has = ca.has_nlpsol if kind == "nlp" else ca.has_conic
    if not kind or not has(solver):
        return f"this CasADi build has no {solver} plugin ({INSTALL_HINT})"
    return None


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence C-level stdout (qpOASES prints a licence banner on construction)."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real stdout (e.g. captured)
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            try:
                yield
            finally:
                sys.stdout.flush()
                os.dup2(saved, fd)
    finally:
        os.close(saved)


class CasadiMPC:
    """One MPC QP as a CasADi ``Opti`` problem.

    Parameters
    ----------
    spec : QPSpec
    solver : {"ipopt", "qpoases"}
    """

    def __init__(self, spec: QPSpec, solver: str) -> None:
        import casadi as ca

        if solver not in CASADI_SOLVERS:
            raise ValueError(f"solver must be one of {sorted(CASADI_SOLVERS)}, got {solver!r}")
        kind, opts, plugin = CASADI_SOLVERS[solver]
        self.spec = spec
        self.solver = solver
        n, m, N = spec.n, spec.m, spec.N
        opti = ca.Opti("conic") if kind == "conic" else ca.Opti()
        X = opti.variable(n, N + 1)
        U = opti.variable(m, N)
        self.x0 = opti.parameter(n)
        self.x_ref = opti.parameter(n, N + 1)
        self.u_ref = opti.parameter(m, N)
        hi = np.flatnonzero(np.isfinite(spec.x_hi)).tolist()
        lo = np.flatnonzero(np.isfinite(spec.x_lo)).tolist()
        self._hi, self._lo = hi, lo
        self.u_lo = opti.parameter(m)
        self.u_hi = opti.parameter(m)
        self.x_hi = opti.parameter(max(len(hi), 1))
        self.x_lo = opti.parameter(max(len(lo), 1))
        A, B = ca.DM(spec.A), ca.DM(spec.B)
        Q, R, P = ca.DM(spec.Q), ca.DM(spec.R), ca.DM(spec.P)
        opti.subject_to(X[:, 0] == self.x0)
        cost: Any = 0
        for k in range(N):
            opti.subject_to(X[:, k + 1] == A @ X[:, k] + B @ U[:, k])
            opti.subject_to(U[:, k] >= self.u_lo)
            opti.subject_to(U[:, k] <= self.u_hi)
            e = X[:, k] - self.x_ref[:, k]
            v = U[:, k] - self.u_ref[:, k]
            cost += ca.bilin(Q, e, e) + ca.bilin(R, v, v)
        eN = X[:, N] - self.x_ref[:, N]
        if np.any(spec.P):
            cost += ca.bilin(P, eN, eN)
        Ft, ft_ = spec.terminal_F, spec.terminal_f
        if spec.soft:
            S = opti.variable(N)
            opti.subject_to(S >= 0)
            for k in range(1, N + 1):
                if hi:
                    opti.subject_to(X[hi, k] <= self.x_hi + S[k - 1])
                if lo:
                    opti.subject_to(X[lo, k] >= self.x_lo - S[k - 1])
            if Ft is not None and ft_ is not None:
                opti.subject_to(ca.DM(Ft) @ eN <= ca.DM(ft_) + S[N - 1])
            cost += spec.rho * ca.sum1(S) + 0.5 * spec.eps * ca.sumsqr(S)
        elif Ft is not None and ft_ is not None:
            opti.subject_to(ca.DM(Ft) @ eN <= ca.DM(ft_))
        opti.minimize(cost)
        opti.solver(solver, opts, plugin) if plugin else opti.solver(solver, opts)
        self.opti = opti
        self.U = U
        self.failures = 0
        self._warm: Any = None
        self._ca = ca
        self._first = True

    def reset(self) -> None:
        """Forget the warm start."""
        self._warm = None
        self.opti.set_initial(self.opti.x, 0)

    def solve(self, inp: QPInputs) -> Array:
        """First move ``u_0`` (m,) for these QP data; NaN if the solve failed."""
        opti = self.opti
        opti.set_value(self.x0, inp.x0)
        opti.set_value(self.x_ref, inp.x_ref.T)
        opti.set_value(self.u_ref, inp.u_ref.T)
        x_lo, x_hi, u_lo, u_hi = inp.boxes(self.spec)
        opti.set_value(self.u_lo, u_lo)
        opti.set_value(self.u_hi, u_hi)
        opti.set_value(self.x_hi, x_hi[self._hi] if self._hi else np.zeros(1))
        opti.set_value(self.x_lo, x_lo[self._lo] if self._lo else np.zeros(1))
        if self._warm is not None:
            opti.set_initial(opti.x, self._warm)
        try:
            if self._first:  # construction of the solver prints (qpOASES banner)
                with _quiet():
                    sol = opti.solve()
                self._first = False
            else:
                sol = opti.solve()
        except RuntimeError:
            self.failures += 1
            self._warm = None
            return np.full(self.spec.m, np.nan)
        if not sol.stats().get("success", False):
            self.failures += 1
            return np.full(self.spec.m, np.nan)
        self._warm = sol.value(opti.x)
        return np.atleast_1d(np.asarray(sol.value(self.U[:, 0]), float)).reshape(-1)
