"""Closed-loop check of one subsystem's terminal-set MPC: recursive feasibility and cost
decrease along simulated trajectories of the linear subsystem.

Used by :func:`quadmpc.analysis.stability.certify_subsystem`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.linear.hover import Subsystem

__all__ = ["ClosedLoopSolver", "closed_loop_check", "default_mpc_solver"]

Array = NDArray[np.float64]


ClosedLoopSolver = Callable[[Array], tuple[bool, float, float]]
"""``solve(x) -> (feasible, optimal cost, first input)`` of one MPC problem."""


def default_mpc_solver(sub: Subsystem, N: int, Q: Array, R: Array, X: Box, U: Box,
                        Xf: Polyhedron) -> tuple[ClosedLoopSolver | None, str]:
    try:
        from quadmpc.control.mpc import SubsystemMPC
    except ImportError as exc:  # the MPC lives in another module of the package
        return None, f"quadmpc.control.mpc.SubsystemMPC unavailable ({exc})"
    mpc = SubsystemMPC(sub, N, Q, R, X, U, terminal="set", terminal_set=Xf)
    n = sub.system.n
    P = mpc.P

    def solve(x: Array) -> tuple[bool, float, float]:
        mpc.reset()
        sol = mpc.solve(x, np.zeros(n), np.zeros(1))
        xs, us = np.asarray(sol.x_plan, float), np.asarray(sol.u_plan, float)
        ok = (sol.fallback == "none" and float(sol.slack) <= 1e-7
              and bool(np.all(np.isfinite(xs))) and bool(np.all(np.isfinite(us))))
        # optimal cost of the plan, paper eq. 34 convention (independent of the MPC's own
        # bookkeeping): sum_{k<N} x_k'Q x_k + u_k'R u_k + x_N'P x_N
        cost = float(np.einsum("ki,ij,kj->", xs[:N], Q, xs[:N])
                     + np.einsum("ki,ij,kj->", us, R, us) + xs[N] @ P @ xs[N])
        return ok, cost, float(np.asarray(sol.command, float).reshape(-1)[0])

    return solve, "quadmpc.control.mpc.SubsystemMPC (terminal='set')"


def closed_loop_check(A: Array, B: Array, Q: Array, R: Array, starts: Array,
                      solve: ClosedLoopSolver, steps: int, rel_tol: float = 1e-6,
                      ) -> dict[str, Any]:
    """Linear closed loop under the MPC from each start: feasibility and cost decrease.

    The empirical Lyapunov condition checked every step is
    ``V_N(x⁺) − V_N(x) ≤ −ℓ(x, u₀) + rel_tol·max(1, V_N(x))``, which implies the plain
    decrease ``V_N(x⁺) < V_N(x)`` away from the origin.

    Returns
    -------
    dict
        Counts of starts, steps, infeasible steps, steps violating the decrease, and the
        largest relative violation.
    """
    infeasible = violations = total = 0
    worst = -np.inf
    best = np.inf
    for x0 in starts:
        x = np.array(x0, float)
        ok, V, u0 = solve(x)
        if not ok:
            infeasible += 1
            continue
        for _ in range(steps):
            ell = float(x @ Q @ x + u0 * R[0, 0] * u0) if R.size == 1 else float(
                x @ Q @ x + np.atleast_1d(u0) @ R @ np.atleast_1d(u0))
            x = A @ x + (B * u0).ravel()
            ok, V_next, u0_next = solve(x)
            total += 1
            if not ok:
                infeasible += 1
                break
            resid = (V_next - V + ell) / max(1.0, V)
            worst = max(worst, resid)
            best = min(best, resid)
            if resid > rel_tol:
                violations += 1
            V, u0 = V_next, u0_next
    return {
        "passed": bool(infeasible == 0 and violations == 0 and len(starts) > 0),
        "starts": len(starts),
        "steps_per_start": int(steps),
        "steps_checked": int(total),
        "infeasible_steps": int(infeasible),
        "cost_decrease_violations": int(violations),
        "max_relative_decrease_residual": float(worst) if np.isfinite(worst) else None,
        "min_relative_decrease_residual": float(best) if np.isfinite(best) else None,
        "condition": "V_N(x+) - V_N(x) <= -l(x, u0) (relative tolerance "
                     f"{rel_tol:g}) and the MPC stays feasible",
    }
