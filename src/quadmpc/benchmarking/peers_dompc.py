"""The same MPC QPs written as a do-mpc user writes them: a discrete ``Model`` and an
``MPC`` controller, solved by IPOPT (do-mpc's default) through ``make_step``.

The model is ``x⁺ = A x + B u`` with one extra input ``s ≥ 0``, the stage's slack, so that
the problem is :class:`~quadmpc.benchmarking.problems.QPSpec`'s exactly: stage cost
``(x−xr)ᵀQ(x−xr) + (u−ur)ᵀR(u−ur) + ρ s + ½ ε s²``, terminal cost ``(x_N−xr_N)ᵀP(x_N−xr_N)``,
and, as nonlinear constraints of stage ``k`` (do-mpc evaluates them at ``(x_k, u_k)``):

* the state bounds of the *next* state, ``x_lo − s_k ≤ A x_k + B u_k ≤ x_hi + s_k``, so that
  they cover ``x_1 … x_N`` as the QP's rows do (do-mpc's own state bounds would cover
  ``x_1 … x_{N-1}`` and the terminal state separately);
* the input bounds ``u_lo ≤ u_k ≤ u_hi``.

The targets and all four boxes are time-varying parameters (``tvp``), set before every
``make_step`` (the controller's heading frame scales the tilt/rate and torque boxes with
the yaw). do-mpc warm-starts each solve from the previous solution. Terminal sets are not
written (the benchmark's configurations use the DARE terminal cost).
"""

from __future__ import annotations

import contextlib
import importlib.util
import warnings
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.benchmarking.problems import QPInputs, QPSpec

__all__ = ["DoMPC", "missing"]

Array = NDArray[np.float64]

INSTALL_HINT = "pip install quadmpc[bench]"

IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                 "ipopt.tol": 1e-10}
"""IPOPT settings (silent; the tolerance of the ``casadi_ipopt`` contender)."""


def missing(solver: str = "ipopt") -> str | None:
    """Why do-mpc cannot run here (``None`` if it can)."""
    if solver != "ipopt":
        return f"the do-mpc contender solves with IPOPT only, not {solver!r}"
    if importlib.util.find_spec("do_mpc") is None:
        return f"do-mpc is not installed ({INSTALL_HINT})"
    return None


@contextlib.contextmanager
def _no_feature_warnings() -> Iterator[None]:
    """do-mpc warns at import about optional features it was installed without, and
    CasADi about numpy calls inside do-mpc: neither concerns the contender."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("ignore", FutureWarning)
        yield


class DoMPC:
    """One MPC QP as a do-mpc ``MPC`` controller.

    Parameters
    ----------
    spec : QPSpec
        The QP (no terminal set).
    dt : float
        Sample time [s] (do-mpc's ``t_step``; the model is discrete, so it only advances
        do-mpc's clock).

    Raises
    ------
    ValueError
        The QP has a terminal set.
    """

    def __init__(self, spec: QPSpec, dt: float = 0.05) -> None:
        if spec.terminal_F is not None:
            raise ValueError("the do-mpc contender does not write terminal sets "
                             "(terminal='set'); use terminal='cost'")
        with _no_feature_warnings():
            self._build(spec, dt)
        self.failures = 0
        self.reset()

    def _build(self, spec: QPSpec, dt: float) -> None:
        import casadi as ca
        import do_mpc

        self.spec = spec
        n, m, N = spec.n, spec.m, spec.N
        hi = np.flatnonzero(np.isfinite(spec.x_hi))
        lo = np.flatnonzero(np.isfinite(spec.x_lo))
        self._hi, self._lo = hi, lo
        model = do_mpc.model.Model("discrete")
        x = model.set_variable("_x", "x", shape=(n, 1))
        u = model.set_variable("_u", "u", shape=(m, 1))
        if spec.soft:
            model.set_variable("_u", "s", shape=(1, 1))
        for name, size in (("x_ref", n), ("u_ref", m), ("x_hi", max(hi.size, 1)),
                           ("x_lo", max(lo.size, 1)), ("u_hi", m), ("u_lo", m)):
            model.set_variable("_tvp", name, shape=(size, 1))
        A, B = ca.DM(spec.A), ca.DM(spec.B)
        model.set_rhs("x", A @ x + B @ u)
        model.setup()
        # the MPC's terms are written in the set-up model's variables
        x, u, tv = model.x["x"], model.u["u"], model.tvp
        s = model.u["s"] if spec.soft else None
        xr, ur, xh, xl, uh, ul = (tv[k] for k in ("x_ref", "u_ref", "x_hi", "x_lo", "u_hi",
                                                  "u_lo"))
        x_next = A @ x + B @ u
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = N
        mpc.settings.t_step = float(dt)
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = dict(IPOPT_OPTIONS)
        e, v = x - xr, u - ur
        lterm = ca.bilin(ca.DM(spec.Q), e, e) + ca.bilin(ca.DM(spec.R), v, v)
        if s is not None:
            lterm += float(spec.rho) * s + 0.5 * float(spec.eps) * s * s
        mterm = ca.bilin(ca.DM(spec.P), e, e)
        mpc.set_objective(mterm=mterm, lterm=lterm)
        mpc.set_rterm(u=0.0)  # no input-rate penalty (the QP has none)
        slack: Any = 0 if s is None else s
        if hi.size:
            mpc.set_nl_cons("x_hi", x_next[hi.tolist()] - slack - xh, ub=0.0)
        if lo.size:
            mpc.set_nl_cons("x_lo", xl - x_next[lo.tolist()] - slack, ub=0.0)
        mpc.set_nl_cons("u_hi", u - uh, ub=0.0)
        mpc.set_nl_cons("u_lo", ul - u, ub=0.0)
        if s is not None:
            mpc.bounds["lower", "_u", "s"] = 0.0
        tvp = mpc.get_tvp_template()
        self._tvp = tvp
        # the tvp values in do-mpc's order (per stage: x_ref, u_ref, x_hi, x_lo, u_hi, u_lo)
        self._cols = [n, m, max(hi.size, 1), max(lo.size, 1), m, m]
        self._vals = np.zeros((N + 1, sum(self._cols)))
        mpc.set_tvp_fun(lambda _t: self._tvp)
        mpc.setup()
        self.mpc = mpc
        self._ca = ca

    def reset(self) -> None:
        """Forget the warm start (the initial guess is zero) and do-mpc's history."""
        mpc = self.mpc
        mpc.x0 = np.zeros(self.spec.n)
        mpc.u0 = np.zeros(self.spec.m + (1 if self.spec.soft else 0))
        mpc.set_initial_guess()
        mpc.reset_history()

    def solve(self, inp: QPInputs) -> Array:
        """First move ``u_0`` (m,) for these QP data; NaN if IPOPT did not succeed."""
        spec, N = self.spec, self.spec.N
        x_lo, x_hi, u_lo, u_hi = inp.boxes(spec)
        vals = self._vals
        c = np.cumsum([0, *self._cols])
        vals[:, c[0]:c[1]] = inp.x_ref
        vals[:N, c[1]:c[2]] = inp.u_ref
        vals[N, c[1]:c[2]] = inp.u_ref[-1]  # not used: no stage cost at N
        vals[:, c[2]:c[3]] = x_hi[self._hi] if self._hi.size else 0.0
        vals[:, c[3]:c[4]] = x_lo[self._lo] if self._lo.size else 0.0
        vals[:, c[4]:c[5]] = u_hi
        vals[:, c[5]:c[6]] = u_lo
        self._tvp.master = self._ca.DM(vals.reshape(-1))
        try:
            with _no_feature_warnings():
                u = self.mpc.make_step(np.asarray(inp.x0, float).reshape(-1, 1))
        except RuntimeError:
            self.failures += 1
            return np.full(spec.m, np.nan)
        if not self.mpc.solver_stats.get("success", False):
            self.failures += 1
            return np.full(spec.m, np.nan)
        return np.asarray(u, float).reshape(-1)[:spec.m]
