"""Linear MPC (paper §III): subsystem MPC, the decoupled four-subsystem controller and a
coupled 12-state controller.

Problem solved at every step (deviation coordinates around hover, eqs 18–27)::

    min   Σ_{k=0}^{N−1} (x_k − x_ref,k)ᵀQ(x_k − x_ref,k) + (u_k − u_ref,k)ᵀR(u_k − u_ref,k)
          + (x_N − x_ref,N)ᵀ P (x_N − x_ref,N)                       (terminal "cost"/"set")
          + Σ_{k=1}^{N} (ρ s_k + ½ ε s_k²)                            (soft state constraints)
    s.t.  x_{k+1} = A x_k + B u_k + d                                 (eq. 23, d: disturbance)
          lower_u ≤ u_k ≤ upper_u                       (hard)         (eq. 25)
          lower_x − s_k ≤ x_k ≤ upper_x + s_k,  s_k ≥ 0 (soft)         (eq. 24)
          A_f (x_N − x_ref,N) ≤ b_f + s_N                (terminal "set" only)

``P`` solves the DARE (eq. 22) for ``(A, B, Q, R)``; with ``terminal="none"`` it is zero.
The problem is condensed once at construction (``x`` eliminated, decision vector
``z = [u_0 … u_{N−1}, s_1 … s_N]``), handed to a :class:`~quadmpc.control.qp.QPSolver` once,
and per step only the linear term and the bounds are recomputed.

The slack penalty is exact: ``ρ`` (default 1e5) exceeds the constraint multipliers met
on this model, so the soft problem equals the hard one whenever the hard one is feasible
(checked in the tests); ``ε`` (default 1) keeps the Hessian positive definite.

A solution is used only if the solver says solved, every entry is finite and it satisfies
the input bounds, the slack signs and the softened rows to a tolerance. Otherwise the
**shifted previous plan** is applied (while one is left), then the **saturated LQR law**
``u = clip(u_ref + K (x − x_ref))``; the result records which.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..constraints import Box, Polyhedron, rotor_input_box, table_i_input_box, table_i_state_box
from ..linear import LinearSystem, Subsystem, discretize, linearize, subsystems
from ..model import NU, NX, PSI, wrap_angle
from ..params import QuadrotorParams
from ..references import Reference
from .base import FALLBACK_LQR, FALLBACK_NONE, FALLBACK_SHIFTED, StepInfo, check_step_args
from .lqr import dlqr, validate_weights
from .qp import QPSolver, make_solver
from .target import FlatTargets, TargetSelector

__all__ = ["CoupledMPC", "DecoupledMPC", "LinearMPC", "MPCResult", "SubsystemMPC",
           "from_config"]

Array = NDArray[np.float64]
Terminal = Literal["none", "cost", "set"]
_FALLBACK_RANK = {FALLBACK_NONE: 0, FALLBACK_SHIFTED: 1, FALLBACK_LQR: 2}


@dataclass
class MPCResult:
    """Outcome of one MPC solve.

    Attributes
    ----------
    u0 : ndarray, shape (m,)
        First move (deviation input) — the one to apply.
    u : ndarray, shape (N, m)
        The input plan.
    x : ndarray, shape (N + 1, n)
        Predicted states (``x[0] = x0``) under ``u`` and the model.
    status : str
        Solver status (``"solved"``, ``"iteration_limit"``, ``"not_finite"``, …).
    solve_time_s : float
        Wall time of the QP solve [s].
    slack : float
        Largest state-constraint slack in the plan [constraint units].
    iterations : int
        Solver iterations.
    fallback : str
        ``"none"``, ``"shifted_plan"`` or ``"saturated_lqr"``.
    solved : bool
        True if the QP solution passed every check and was used.
    """

    u0: Array
    u: Array
    x: Array
    status: str
    solve_time_s: float
    slack: float
    iterations: int
    fallback: str
    solved: bool
    _cost: tuple[Any, ...] = field(default=(), repr=False)

    @property
    def cost(self) -> float:
        """Value of the MPC objective (incl. the slack penalty) for the returned plan."""
        mpc, x_ref, u_ref, s = self._cost
        return float(mpc._objective(self.x, self.u, x_ref, u_ref, s))


def _box_like(box: Box | None, default: Box, n: int, name: str) -> Box:
    b = default if box is None else box
    if not isinstance(b, Box):
        raise ValueError(f"{name} must be a Box, got {type(b).__name__}")
    if b.dim != n:
        raise ValueError(f"{name} has dimension {b.dim} but should be {n}")
    if not bool(b.contains(np.zeros(n), tol=0.0)):
        bad = [b.names[i] for i in range(n) if not (b.lower[i] <= 0.0 <= b.upper[i])]
        raise ValueError(f"{name} does not contain the hover point (0 in deviation "
                         f"coordinates) for {bad}")
    return b


class LinearMPC:
    """Condensed linear MPC for a discrete system ``x⁺ = A x + B u + d``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
        Discrete model (deviation coordinates).
    horizon : int
        ``N ≥ 1``.
    Q : array_like
        State weight: scalar, (n,) diagonal or (n, n); symmetric PSD, with (A, B, Q, R) giving
        a stabilizing DARE solution.
    R : array_like
        Input weight: scalar, (m,) or (m, m); symmetric PD.
    state_box : Box, dim n
        Soft state bounds (``±inf`` allowed). Must contain 0.
    input_box : Box, dim m
        Hard input bounds. Must contain 0.
    terminal : {"none", "cost", "set"}
        Terminal ingredient: nothing, the DARE cost ``P``, or ``P`` plus ``terminal_set``.
    terminal_set : Polyhedron, dim n, optional
        ``{e : A_f e ≤ b_f}`` imposed on ``e = x_N − x_ref,N`` (required for ``"set"``; must
        contain 0).
    solver : QPSolver, factory or "daqp", optional
        QP backend (default :class:`~quadmpc.control.qp.DAQPSolver`).
    P : array_like, shape (n, n), optional
        Terminal weight overriding the DARE solution (symmetric positive definite).
    soft_penalty : float
        Linear (L1) slack weight ``ρ`` per stage.
    soft_quadratic : float
        Quadratic slack weight ``ε`` (> 0).
    check_tol : float
        Tolerance of the solution checks.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        LQR gain, ``u = K x``.
    P : ndarray, shape (n, n)
        Terminal weight.
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, horizon: int, Q: ArrayLike, R: ArrayLike,
                 state_box: Box, input_box: Box, terminal: Terminal = "cost",
                 terminal_set: Polyhedron | None = None, solver: object | None = None,
                 P: ArrayLike | None = None, soft_penalty: float = 1e5,
                 soft_quadratic: float = 1.0, check_tol: float = 1e-6) -> None:
        A = np.asarray(A, float)
        B = np.asarray(B, float)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError(f"A has shape {A.shape} but should be (n, n)")
        n = A.shape[0]
        if B.ndim != 2 or B.shape[0] != n:
            raise ValueError(f"B has shape {B.shape} but should be ({n}, m)")
        m = B.shape[1]
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)):
            raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if terminal not in ("none", "cost", "set"):
            raise ValueError(f"terminal must be 'none', 'cost' or 'set', got {terminal!r}")
        if not (np.isfinite(soft_penalty) and soft_penalty > 0):
            raise ValueError(f"soft_penalty must be > 0, got {soft_penalty!r}")
        if not (np.isfinite(soft_quadratic) and soft_quadratic > 0):
            raise ValueError(f"soft_quadratic must be > 0, got {soft_quadratic!r}")
        N = int(horizon)
        self.n, self.m, self.N = n, m, N
        self.A, self.B = A, B
        self.Q, self.R = validate_weights(Q, R, n, m)
        self.K, P_dare = dlqr(A, B, self.Q, self.R)
        if P is not None:
            Pm = np.asarray(P, float)
            if Pm.shape != (n, n):
                raise ValueError(f"P has shape {Pm.shape} but should be ({n}, {n})")
            if not np.all(np.isfinite(Pm)):
                raise ValueError("P must be finite")
            if not np.allclose(Pm, Pm.T, atol=1e-12 * max(1.0, np.abs(Pm).max())):
                raise ValueError("P must be symmetric")
            if float(np.linalg.eigvalsh(Pm).min()) <= 0:
                raise ValueError("P must be positive definite")
            P_dare = Pm
        self.P = P_dare
        self.terminal: Terminal = terminal
        self.state_box = _box_like(state_box, state_box, n, "state_box")
        self.input_box = _box_like(input_box, input_box, m, "input_box")
        if terminal == "set":
            if terminal_set is None:
                raise ValueError("terminal='set' needs a terminal_set (a Polyhedron)")
            if not isinstance(terminal_set, Polyhedron):
                raise ValueError(f"terminal_set must be a Polyhedron, got "
                                 f"{type(terminal_set).__name__}")
            if terminal_set.dim != n:
                raise ValueError(f"terminal_set has dimension {terminal_set.dim} but should "
                                 f"be {n}")
            if terminal_set.F.shape[0] == 0:
                raise ValueError("terminal_set has no rows")
            if not np.all(terminal_set.f >= 0):
                raise ValueError("terminal_set does not contain the origin (some b_f < 0), "
                                 "so it cannot contain the hover point")
        elif terminal_set is not None:
            raise ValueError(f"terminal_set given but terminal={terminal!r}; use 'set'")
        self.terminal_set = terminal_set
        self.soft_penalty = float(soft_penalty)
        self.soft_quadratic = float(soft_quadratic)
        self.check_tol = float(check_tol)
        self._build()
        self._solver_spec = solver
        self.solver: QPSolver = make_solver(solver)
        self._setup_solver()
        self.reset()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        n, m, N, A, B = self.n, self.m, self.N, self.A, self.B
        Apow = [np.eye(n)]
        for _ in range(N):
            Apow.append(A @ Apow[-1])
        Phi = np.vstack(Apow[1:])  # (N n, n): x_k = A^k x0 ...
        Gam = np.zeros((N * n, N * m))
        Lam = np.zeros((N * n, n))
        acc = np.zeros((n, n))
        for k in range(1, N + 1):
            acc = acc + Apow[k - 1]
            Lam[(k - 1) * n:k * n] = acc
            for j in range(k):
                Gam[(k - 1) * n:k * n, j * m:(j + 1) * m] = Apow[k - 1 - j] @ B
        Pt = np.zeros((n, n)) if self.terminal == "none" else self.P
        Qbar = np.zeros((N * n, N * n))
        for k in range(N - 1):
            Qbar[k * n:(k + 1) * n, k * n:(k + 1) * n] = self.Q
        Qbar[(N - 1) * n:, (N - 1) * n:] = Pt
        Rbar = np.kron(np.eye(N), self.R)
        self._Phi, self._Gam, self._Lam, self._Qbar, self._Rbar = Phi, Gam, Lam, Qbar, Rbar
        H_u = 2.0 * (Gam.T @ Qbar @ Gam + Rbar)
        self._GQ2 = 2.0 * Gam.T @ Qbar  # f_u = GQ2 (free - Xr) - 2 Rbar Ur
        self._R2 = 2.0 * Rbar
        # soft rows: for each stage k = 1..N, finite upper and lower state bounds
        lo, hi = self.state_box.lower, self.state_box.upper
        up_idx = [k * n + i for k in range(N) for i in range(n) if np.isfinite(hi[i])]
        lo_idx = [k * n + i for k in range(N) for i in range(n) if np.isfinite(lo[i])]
        self._up_idx = np.array(up_idx, dtype=int)
        self._lo_idx = np.array(lo_idx, dtype=int)
        self._up_b = np.tile(hi, N)[self._up_idx]
        self._lo_b = -np.tile(lo, N)[self._lo_idx]
        rows_u = [Gam[self._up_idx], -Gam[self._lo_idx]]
        stage_of = [self._up_idx // n, self._lo_idx // n]
        if self.terminal == "set" and self.terminal_set is not None:
            Af = self.terminal_set.F
            rows_u.append(Af @ Gam[(N - 1) * n:])
            stage_of.append(np.full(Af.shape[0], N - 1))
        Au = np.vstack(rows_u) if rows_u else np.zeros((0, N * m))
        stages = np.concatenate(stage_of).astype(int)
        n_rows = Au.shape[0]
        As = np.zeros((n_rows, N))
        As[np.arange(n_rows), stages] = -1.0
        self.n_soft = N if n_rows else 0
        if not n_rows:
            As = np.zeros((0, 0))
        self.n_vars = N * m + self.n_soft
        self._A = np.hstack([Au, As]) if n_rows else np.zeros((0, N * m))
        self.n_rows = n_rows
        H = np.zeros((self.n_vars, self.n_vars))
        H[:N * m, :N * m] = H_u
        if self.n_soft:
            H[N * m:, N * m:] = self.soft_quadratic * np.eye(N)
        self._H = 0.5 * (H + H.T)
        self._f = np.zeros(self.n_vars)
        self._f[N * m:] = self.soft_penalty
        nb = self.n_vars
        self._upper = np.full(nb + n_rows, np.inf)
        self._lower = np.full(nb + n_rows, -np.inf)
        self._upper[:N * m] = np.tile(self.input_box.upper, N)
        self._lower[:N * m] = np.tile(self.input_box.lower, N)
        self._lower[N * m:nb] = 0.0
        self._n_up, self._n_lo = self._up_idx.size, self._lo_idx.size

    def _setup_solver(self) -> None:
        self.solver.setup(self._H, self._f.copy(), self._A, self._upper.copy(),
                          self._lower.copy())

    def reset(self) -> None:
        """Forget the previous plan and the solver's warm start."""
        self._plan: Array | None = None
        self._plan_age = 0
        self._setup_solver()

    # ------------------------------------------------------------------ per step
    def _prepare(self, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
                 disturbance: ArrayLike | None) -> tuple[Array, Array, Array, Array]:
        n, m, N = self.n, self.m, self.N
        x0a = np.asarray(x0, float)
        if x0a.shape != (n,):
            raise ValueError(f"x0 has shape {x0a.shape} but should be ({n},)")
        xr = np.asarray(x_ref, float)
        if xr.shape == (n,):
            xr = np.broadcast_to(xr, (N + 1, n))
        elif xr.shape != (N + 1, n):
            raise ValueError(f"x_ref has shape {xr.shape} but should be ({n},) or ({N + 1}, {n})")
        ur = np.asarray(u_ref, float)
        if ur.shape == (m,):
            ur = np.broadcast_to(ur, (N, m))
        elif ur.shape != (N, m):
            raise ValueError(f"u_ref has shape {ur.shape} but should be ({m},) or ({N}, {m})")
        if not np.all(np.isfinite(x0a)):
            raise ValueError(f"x0 has non-finite entries: {x0a}")
        if not (np.all(np.isfinite(xr)) and np.all(np.isfinite(ur))):
            raise ValueError("x_ref and u_ref must be finite (found NaN or inf)")
        if disturbance is None:
            d = None
        else:
            d = np.asarray(disturbance, float)
            if d.shape != (n,) or not np.all(np.isfinite(d)):
                raise ValueError(f"disturbance must be {n} finite numbers, got {disturbance!r}")
        return x0a, xr, ur, d  # type: ignore[return-value]

    def _vectors(self, x0: Array, xr: Array, ur: Array, d: Array | None
                 ) -> tuple[Array, Array, Array, Array]:
        N, m, n = self.N, self.m, self.n
        free = self._Phi @ x0
        if d is not None:
            free = free + self._Lam @ d
        f = self._f
        f[:N * m] = self._GQ2 @ (free - xr[1:].reshape(-1)) - self._R2 @ ur.reshape(-1)
        nb = self.n_vars
        up = self._upper
        nu, nl = self._n_up, self._n_lo
        if self.n_rows:
            up[nb:nb + nu] = self._up_b - free[self._up_idx]
            up[nb + nu:nb + nu + nl] = self._lo_b + free[self._lo_idx]
            if self.terminal == "set" and self.terminal_set is not None:
                Af, bf = self.terminal_set.F, self.terminal_set.f
                up[nb + nu + nl:] = bf + Af @ (xr[N] - free[(N - 1) * n:])
        return f, up, self._lower, free

    def qp_data(self, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
                disturbance: ArrayLike | None = None
                ) -> tuple[Array, Array, Array, Array, Array]:
        """The condensed QP for these data, in daqp's form (copies).

        Returns
        -------
        H : ndarray, shape (n_vars, n_vars)
        f : ndarray, shape (n_vars,)
        A : ndarray, shape (n_rows, n_vars)
        upper, lower : ndarray, shape (n_vars + n_rows,)
            Simple bounds on ``z = [u_0 … u_{N−1}, s_1 … s_N]`` first, then the rows.
        """
        x0a, xr, ur, d = self._prepare(x0, x_ref, u_ref, disturbance)
        f, up, lo, _ = self._vectors(x0a, xr, ur, d)
        return self._H.copy(), f.copy(), self._A.copy(), up.copy(), lo.copy()

    def _check(self, z: Array, up: Array) -> bool:
        if z.shape != (self.n_vars,) or not np.all(np.isfinite(z)):
            return False
        nb = self.n_vars
        tol = self.check_tol
        lo, hi = self._lower[:nb], self._upper[:nb]
        scale = tol * (1.0 + np.abs(z))
        if np.any(z < lo - scale) or np.any(z > hi + scale):
            return False
        if self.n_rows:
            b = up[nb:]
            if np.any(self._A @ z > b + tol * (1.0 + np.abs(b))):
                return False
        return True

    def solve(self, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
              disturbance: ArrayLike | None = None) -> MPCResult:
        """Solve the MPC problem from ``x0``.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Current (deviation) state.
        x_ref : array_like, shape (n,) or (N + 1, n)
            State target, constant or per stage ``k = 0..N``.
        u_ref : array_like, shape (m,) or (N, m)
            Input target, constant or per stage ``k = 0..N−1``.
        disturbance : array_like, shape (n,), optional
            Constant additive disturbance ``d`` in the prediction ``x⁺ = A x + B u + d``.

        Returns
        -------
        MPCResult
        """
        x0a, xr, ur, d = self._prepare(x0, x_ref, u_ref, disturbance)
        f, up, lo, free = self._vectors(x0a, xr, ur, d)
        N, m, n = self.N, self.m, self.n
        t0 = time.perf_counter()
        try:
            res = self.solver.solve(f, up, lo)
            status, claimed, iters = res.status, bool(res.solved), int(res.iterations)
            z = np.asarray(res.z, float).reshape(-1)
        except Exception as exc:  # a backend must never take the controller down
            status, claimed, iters, z = f"error: {exc}", False, 0, np.full(self.n_vars, np.nan)
        dt = time.perf_counter() - t0
        if claimed and self._check(z, up):
            U = z[:N * m].reshape(N, m)
            s = z[N * m:]
            X = np.empty((N + 1, n))
            X[0] = x0a
            X[1:] = (free + self._Gam @ z[:N * m]).reshape(N, n)
            self._plan = U.copy()
            self._plan_age = 0
            slack = float(s.max()) if s.size else 0.0
            return MPCResult(U[0].copy(), U, X, status, dt, max(slack, 0.0), iters,
                             FALLBACK_NONE, True, (self, xr, ur, s))
        if claimed:
            status = f"{status}_rejected" if status else "rejected"
            if not np.all(np.isfinite(z)):
                status = "not_finite"
        return self._fallback(x0a, xr, ur, d, status, dt, iters)

    def _fallback(self, x0: Array, xr: Array, ur: Array, d: Array | None, status: str,
                  dt: float, iters: int) -> MPCResult:
        N, m = self.N, self.m
        lo, hi = self.input_box.lower, self.input_box.upper
        if self._plan is not None and self._plan_age + 1 < N:
            self._plan_age += 1
            U = np.empty((N, m))
            rest = self._plan[self._plan_age:]
            U[:rest.shape[0]] = rest
            U[rest.shape[0]:] = rest[-1]
            fb = FALLBACK_SHIFTED
        else:
            self._plan = None
            U = np.empty((N, m))
            x = x0.copy()
            for k in range(N):
                U[k] = np.clip(ur[k] + self.K @ (x - xr[k]), lo, hi)
                x = self.A @ x + self.B @ U[k] + (0.0 if d is None else d)
            fb = FALLBACK_LQR
        X = self.rollout(x0, U, d)
        viol = np.maximum(np.maximum(X[1:] - self.state_box.upper,
                                     self.state_box.lower - X[1:]), 0.0)
        slack = float(viol.max()) if viol.size else 0.0
        s = np.max(viol, axis=1) if viol.size else np.zeros(N)
        return MPCResult(U[0].copy(), U, X, status, dt, slack, iters, fb, False,
                         (self, xr, ur, s))

    def rollout(self, x0: ArrayLike, U: ArrayLike, disturbance: ArrayLike | None = None
                ) -> Array:
        """Predicted states (N + 1, n) of the model under the input plan ``U`` (N, m)."""
        Ua = np.asarray(U, float).reshape(self.N, self.m)
        free = self._Phi @ np.asarray(x0, float)
        if disturbance is not None:
            free = free + self._Lam @ np.asarray(disturbance, float)
        X = np.empty((self.N + 1, self.n))
        X[0] = x0
        X[1:] = (free + self._Gam @ Ua.reshape(-1)).reshape(self.N, self.n)
        return X

    def _objective(self, X: Array, U: Array, xr: Array, ur: Array, s: Array) -> float:
        e = X - xr
        du = U - ur
        N = self.N
        J = float(np.einsum("ki,ij,kj->", e[:N], self.Q, e[:N]))
        J += float(np.einsum("ki,ij,kj->", du, self.R, du))
        if self.terminal != "none":
            J += float(e[N] @ self.P @ e[N])
        s = np.maximum(np.asarray(s, float), 0.0)
        return J + float(self.soft_penalty * s.sum() + 0.5 * self.soft_quadratic * s @ s)


class SubsystemMPC(LinearMPC):
    """MPC for one decoupled subsystem (paper §III, System-X/Y/Z/Yaw).

    Parameters
    ----------
    sub : Subsystem
        A **discrete** subsystem (``subsystems(params, dt)``).
    horizon : int
    Q, R : array_like
        Weights (scalar, diagonal or matrix).
    state_box : Box
        Soft bounds on the subsystem state (dimension ``n_s``).
    input_box : Box
        Hard bounds on its input (dimension 1, deviation form).
    terminal : {"none", "cost", "set"}
    terminal_set : Polyhedron, optional
        For ``"set"``: ``{e : A_f e ≤ b_f}`` on ``e = x_N − x_ref,N``. If omitted, the maximal
        positively invariant set of ``A + B K`` inside the boxes is computed with
        :func:`quadmpc.sets.terminal_set`.
    solver : QPSolver, factory or "daqp", optional
    **kwargs
        Passed to :class:`LinearMPC` (``P``, ``soft_penalty``, ``soft_quadratic``).

    Attributes
    ----------
    selector : TargetSelector
        The subsystem's steady-state target selector (eqs 28–33).
    """

    def __init__(self, sub: Subsystem, horizon: int, Q: ArrayLike, R: ArrayLike,
                 state_box: Box, input_box: Box, terminal: Terminal = "cost",
                 terminal_set: Polyhedron | None = None, solver: object | None = None,
                 **kwargs: Any) -> None:
        if not isinstance(sub, Subsystem):
            raise ValueError(f"sub must be a Subsystem, got {type(sub).__name__}")
        if not sub.system.is_discrete:
            raise ValueError(f"subsystem {sub.name!r} is continuous; pass subsystems(params, dt)")
        self.sub = sub
        self.name = sub.name
        A, B = sub.system.A, sub.system.B
        if terminal == "set" and terminal_set is None:
            Qm, Rm = validate_weights(Q, R, A.shape[0], B.shape[1])
            K, _ = dlqr(A, B, Qm, Rm)
            terminal_set = compute_terminal_set(A, B, K, state_box, input_box, sub.name)
        super().__init__(A, B, horizon, Q, R, state_box, input_box, terminal, terminal_set,
                         solver, **kwargs)
        self.selector = TargetSelector(A, B, sub.system.C, sub.system.D, state_box, input_box)


def compute_terminal_set(A: Array, B: Array, K: Array, state_box: Box, input_box: Box,
                         name: str = "") -> Polyhedron:
    """Maximal positively invariant set of ``A + B K`` in ``{x ∈ X, K x ∈ U}`` via
    :func:`quadmpc.sets.terminal_set` (imported lazily).

    Raises
    ------
    ValueError
        If the sets module is not available or the iteration did not converge.
    """
    try:
        from .. import sets
    except ImportError as exc:
        raise ValueError("terminal='set' without a terminal_set needs quadmpc.sets "
                         f"(not available: {exc}); pass terminal_set explicitly") from exc
    res = sets.terminal_set(A, B, K, state_box, input_box)
    if not res.converged:
        raise ValueError(f"terminal set{' of ' + name if name else ''} did not converge in "
                         f"{res.iterations} iterations")
    return res.polyhedron


# ---------------------------------------------------------------------- controllers
def _input_box_for(constraints: str, params: QuadrotorParams) -> Box:
    if constraints == "table1":
        return table_i_input_box()
    if constraints == "rotor":
        return rotor_input_box(params)
    raise ValueError(f"constraints must be 'table1' or 'rotor', got {constraints!r}")


def _sample(reference: Reference, times: Array, t: float) -> tuple[Array, ...]:
    s = reference.sample(times)
    pos = np.asarray(s.position, float).reshape(-1, 3)
    vel = np.asarray(s.velocity, float).reshape(-1, 3)
    acc = np.asarray(s.acceleration, float).reshape(-1, 3)
    yaw = np.asarray(s.yaw, float).reshape(-1)
    yaw_rate = np.asarray(s.yaw_rate, float).reshape(-1)
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(acc))
            and np.all(np.isfinite(yaw)) and np.all(np.isfinite(yaw_rate))):
        raise ValueError(f"reference at t={t} (over the horizon) is not finite; "
                         "refusing to command")
    return pos, vel, acc, yaw, yaw_rate


class _MPCController:
    """Shared parts of the decoupled and coupled controllers."""

    params: QuadrotorParams
    dt: float
    horizon: int
    mode: str
    _info: StepInfo

    def _init_common(self, params: QuadrotorParams | None, dt: float, horizon: int,
                     mode: str) -> None:
        self.params = params or QuadrotorParams()
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive sample time in seconds, got {dt!r}")
        if mode not in ("paper", "preview"):
            raise ValueError(f"mode must be 'paper' or 'preview', got {mode!r}")
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)):
            raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        self.dt = float(dt)
        self.horizon = int(horizon)
        self.mode = mode
        self._ubar = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        self._offsets = np.arange(self.horizon + 1) * self.dt
        self._flat = FlatTargets(self.params, self.dt, self.horizon + 1)
        self._info = StepInfo()

    @property
    def info(self) -> StepInfo:
        """Info of the last step."""
        return self._info

    def _references(self, t: float, x: Array, reference: Reference
                    ) -> tuple[Array, Array | None, Array | None]:
        """Sampled reference: (x_meas with wrapped yaw, full-state targets, input targets).

        Paper mode returns the single current sample as a (1, 12) 'state' holding position
        and yaw (the selector only uses those), preview mode the flat targets per stage.
        """
        if self.mode == "paper":
            pos, vel, acc, yaw, yaw_rate = _sample(reference, np.array([t]), t)
            xs = np.zeros((1, NX))
            xs[0, 9:12] = pos[0]
            xs[0, PSI] = yaw[0]
            us = None
        else:
            pos, vel, acc, yaw, yaw_rate = _sample(reference, t + self._offsets, t)
            yaw = np.unwrap(yaw)
            xs, us = self._flat(pos, vel, acc, yaw, yaw_rate)
        xm = x.copy()
        xm[PSI] = xs[0, PSI] + wrap_angle(x[PSI] - xs[0, PSI])  # shortest way round
        return xm, xs, us


class DecoupledMPC(_MPCController):
    """The paper's controller: four subsystem MPCs (x, y, z, yaw), assembled into
    ``[m g + δft, τx, τy, τz]``.

    Parameters
    ----------
    params : QuadrotorParams, optional
        Model parameters (default Bresciani 2008).
    dt : float
        Sample time [s].
    horizon : int
        ``N ≥ 1``.
    Q, R : float, array or dict
        Weights for every subsystem (scalar → times identity) or ``{"x": Q_x, ...}``.
    mode : {"preview", "paper"}
        ``"paper"``: one steady-state target per step from the current reference (eqs
        28–33), held over the horizon (lags moving references, design erratum 7).
        ``"preview"``: a target per stage from the reference over the horizon with velocity,
        tilt and input feed-forward.
    terminal : {"none", "cost", "set"}
    constraints : {"table1", "rotor"}
        Input bounds from Table I (thrust as a deviation from hover) or from the rotor limits
        (:func:`~quadmpc.constraints.rotor_input_box`). The state box is Table I either way.
    solver : None, "daqp", factory, or dict name → solver/factory
        QP backend per subsystem (an instance can only serve one subsystem: use a factory or
        a dict to inject several).
    state_box : Box, optional
        12-state box (default Table I).
    input_box : Box, optional
        4-input deviation box (overrides ``constraints``).
    terminal_sets : dict name → Polyhedron, optional
        Terminal sets for ``terminal="set"`` (default: computed by :mod:`quadmpc.sets`).
    **kwargs
        Passed to each :class:`SubsystemMPC` (``soft_penalty``, ``soft_quadratic``).

    Notes
    -----
    The subsystems are the yaw-0 linearization; horizontal errors are **not** rotated into the
    current yaw frame, so the model is accurate for small yaw (every built-in scenario holds
    ψ = 0). Disturbances: :meth:`set_disturbance` or ``step(..., disturbance=...)``.
    """

    def __init__(self, params: QuadrotorParams | None = None, dt: float = 0.05,
                 horizon: int = 20, Q: Any = 1.0, R: Any = 1.0, mode: str = "preview",
                 terminal: Terminal = "cost", constraints: str = "table1",
                 solver: object | None = None, state_box: Box | None = None,
                 input_box: Box | None = None,
                 terminal_sets: dict[str, Polyhedron] | None = None, **kwargs: Any) -> None:
        self._init_common(params, dt, horizon, mode)
        sbox = _box_like(state_box, table_i_state_box(), NX, "state_box")
        ibox = _box_like(input_box, _input_box_for(constraints, self.params), NU, "input_box")
        self.state_box, self.input_box = sbox, ibox
        self.constraints = constraints
        self.terminal = terminal
        subs = subsystems(self.params, self.dt)
        self.subsystems = subs
        self.mpcs: dict[str, SubsystemMPC] = {}
        for name, sub in subs.items():
            q = Q[name] if isinstance(Q, dict) else Q
            r = R[name] if isinstance(R, dict) else R
            slv = solver.get(name) if isinstance(solver, dict) else solver
            ts = terminal_sets.get(name) if terminal_sets else None
            try:
                self.mpcs[name] = SubsystemMPC(
                    sub, horizon, q, r, sbox.select(sub.state_indices),
                    ibox.select([sub.input_index]), terminal, ts, slv, **kwargs)
            except ValueError as exc:
                raise ValueError(f"subsystem {name}: {exc}") from exc
        self._idx = {name: list(sub.state_indices) for name, sub in subs.items()}
        self._disturbance: dict[str, Array | None] = {name: None for name in subs}
        self.last_results: dict[str, MPCResult] = {}

    def set_disturbance(self, disturbance: dict[str, ArrayLike] | None) -> None:
        """Constant additive disturbances per subsystem for the prediction and the target.

        Parameters
        ----------
        disturbance : dict or None
            ``{"x": d_x (4,), "y": d_y (4,), "z": d_z (2,), "yaw": d_yaw (2,)}`` in the
            discrete model ``x⁺ = A x + B u + d`` (subsystem state units per step); missing
            names keep their value, ``None`` clears all. Holds until changed.
        """
        if disturbance is None:
            self._disturbance = {name: None for name in self.mpcs}
            return
        for name, d in disturbance.items():
            if name not in self.mpcs:
                raise ValueError(f"unknown subsystem {name!r}; expected one of "
                                 f"{list(self.mpcs)}")
            if d is None:
                self._disturbance[name] = None
                continue
            da = np.asarray(d, float)
            n = self.mpcs[name].n
            if da.shape != (n,) or not np.all(np.isfinite(da)):
                raise ValueError(f"disturbance[{name!r}] must be {n} finite numbers, got {d!r}")
            self._disturbance[name] = da

    def reset(self) -> None:
        """Clear previous plans and warm starts (disturbances are kept)."""
        for mpc in self.mpcs.values():
            mpc.reset()
        self.last_results = {}
        self._info = StepInfo()

    def step(self, t: float, x: Array, reference: Reference,
             disturbance: dict[str, ArrayLike] | None = None) -> Array:
        """Absolute input ``u = [ft, τx, τy, τz]`` (4,) for state ``x`` (12,) at ``t`` [s].

        ``disturbance`` (optional) is applied as :meth:`set_disturbance` before solving.
        """
        t0 = time.perf_counter()
        xa = check_step_args(t, x)
        if disturbance is not None:
            self.set_disturbance(disturbance)
        xm, xs, us = self._references(t, xa, reference)
        du = np.zeros(NU)
        extra: dict[str, Any] = {}
        fb, slack, iters, unreachable, ok, qp_time = FALLBACK_NONE, 0.0, 0, False, True, 0.0
        for name, mpc in self.mpcs.items():
            idx = self._idx[name]
            d = self._disturbance[name]
            j = mpc.sub.input_index
            if self.mode == "paper":
                r = xs[0, idx[mpc.sub.output_index]]
                tgt = mpc.selector.select(np.array([r]), d)
                xr, ur, unr = tgt.x, tgt.u, tgt.unreachable
            else:
                xr, ur, unr = _project(xs[:, idx], us[:-1, j:j + 1], mpc, d)  # type: ignore[index]
            res = mpc.solve(xm[idx], xr, ur, d)
            self.last_results[name] = res
            du[j] = res.u0[0]
            if _FALLBACK_RANK[res.fallback] > _FALLBACK_RANK[fb]:
                fb = res.fallback
            slack = max(slack, res.slack)
            iters += res.iterations
            unreachable = unreachable or unr
            ok = ok and res.solved
            qp_time += res.solve_time_s
            extra[name] = {"status": res.status, "fallback": res.fallback,
                           "slack": res.slack, "iterations": res.iterations,
                           "target_unreachable": bool(unr)}
        extra["qp_time_s"] = qp_time
        self._info = StepInfo(status="ok" if ok else "fallback",
                              solve_time_s=time.perf_counter() - t0, fallback=fb,
                              slack=slack, iterations=iters, saturated=False,
                              target_unreachable=unreachable, extra=extra)
        return self._ubar + du


def _project(xr: Array, ur: Array, mpc: LinearMPC, d: Array | None,
             selector: TargetSelector | None = None) -> tuple[Array, Array, bool]:
    """Clip per-stage targets into the boxes (flag if clipped); add the steady-state
    disturbance compensation (the selector's target for r = 0 and this d)."""
    if d is not None:
        sel = selector if selector is not None else getattr(mpc, "selector", None)
        if sel is not None:
            tgt = sel.select(np.zeros(sel.p), d)
            xr = xr + tgt.x
            ur = ur + tgt.u
    sb, ib = mpc.state_box, mpc.input_box
    xc = np.clip(xr, sb.lower, sb.upper)
    uc = np.clip(ur, ib.lower, ib.upper)
    unr = bool(np.any(np.abs(xc - xr) > 1e-9) or np.any(np.abs(uc - ur) > 1e-9))
    return xc, uc, unr


class CoupledMPC(_MPCController):
    """One MPC on the full 12-state hover linearization (same cost structure).

    Parameters
    ----------
    params, dt, horizon, mode, terminal, constraints, state_box, input_box
        As :class:`DecoupledMPC`.
    Q : float, (12,) or (12, 12)
        State weight.
    R : float, (4,) or (4, 4)
        Input weight.
    solver : None, "daqp", QPSolver or factory
    terminal_set : Polyhedron (dim 12), optional
        For ``terminal="set"`` (default: computed by :mod:`quadmpc.sets`).
    **kwargs
        Passed to :class:`LinearMPC`.

    Notes
    -----
    Disturbance: :meth:`set_disturbance` with a (12,) vector in ``x⁺ = A x + B u + d``.
    """

    def __init__(self, params: QuadrotorParams | None = None, dt: float = 0.05,
                 horizon: int = 20, Q: Any = 1.0, R: Any = 1.0, mode: str = "preview",
                 terminal: Terminal = "cost", constraints: str = "table1",
                 solver: object | None = None, state_box: Box | None = None,
                 input_box: Box | None = None, terminal_set: Polyhedron | None = None,
                 **kwargs: Any) -> None:
        self._init_common(params, dt, horizon, mode)
        sbox = _box_like(state_box, table_i_state_box(), NX, "state_box")
        ibox = _box_like(input_box, _input_box_for(constraints, self.params), NU, "input_box")
        self.state_box, self.input_box = sbox, ibox
        self.constraints = constraints
        self.terminal = terminal
        sysd: LinearSystem = discretize(linearize(self.params), self.dt)
        self.system = sysd
        if terminal == "set" and terminal_set is None:
            Qm, Rm = validate_weights(Q, R, NX, NU)
            K, _ = dlqr(sysd.A, sysd.B, Qm, Rm)
            terminal_set = compute_terminal_set(sysd.A, sysd.B, K, sbox, ibox, "full model")
        self.mpc = LinearMPC(sysd.A, sysd.B, horizon, Q, R, sbox, ibox, terminal,
                             terminal_set, solver, **kwargs)
        self.selector = TargetSelector(sysd.A, sysd.B, sysd.C, sysd.D, sbox, ibox)
        self._out_idx = [9, 10, 11, PSI]
        self._disturbance: Array | None = None
        self.last_result: MPCResult | None = None

    def set_disturbance(self, disturbance: ArrayLike | None) -> None:
        """Constant additive disturbance ``d`` (12,) of ``x⁺ = A x + B u + d``; None clears."""
        if disturbance is None:
            self._disturbance = None
            return
        d = np.asarray(disturbance, float)
        if d.shape != (NX,) or not np.all(np.isfinite(d)):
            raise ValueError(f"disturbance must be {NX} finite numbers, got {disturbance!r}")
        self._disturbance = d

    def reset(self) -> None:
        """Clear the previous plan and the warm start (the disturbance is kept)."""
        self.mpc.reset()
        self.last_result = None
        self._info = StepInfo()

    def step(self, t: float, x: Array, reference: Reference,
             disturbance: ArrayLike | None = None) -> Array:
        """Absolute input ``u`` (4,) for state ``x`` (12,) at time ``t`` [s]."""
        t0 = time.perf_counter()
        xa = check_step_args(t, x)
        if disturbance is not None:
            self.set_disturbance(disturbance)
        xm, xs, us = self._references(t, xa, reference)
        d = self._disturbance
        if self.mode == "paper":
            tgt = self.selector.select(xs[0, self._out_idx], d)
            xr, ur, unr = tgt.x, tgt.u, tgt.unreachable
        else:
            xr, ur, unr = _project(xs, us[:-1], self.mpc, d, self.selector)  # type: ignore[index]
        res = self.mpc.solve(xm, xr, ur, d)
        self.last_result = res
        self._info = StepInfo(status="ok" if res.solved else "fallback",
                              solve_time_s=time.perf_counter() - t0, fallback=res.fallback,
                              slack=res.slack, iterations=res.iterations, saturated=False,
                              target_unreachable=unr,
                              extra={"qp_status": res.status, "qp_time_s": res.solve_time_s})
        return self._ubar + res.u0


def from_config(options: Any, params: QuadrotorParams, dt: float) -> DecoupledMPC | CoupledMPC:
    """Build an MPC controller from a ``[controller.mpc]`` table.

    Keys: ``horizon`` (int ≥ 1, 20), ``mode`` ("preview"|"paper", "preview"), ``coupled``
    (bool, false), ``terminal`` ("none"|"cost"|"set", "cost"), ``q_scale`` (Q = q_scale·I,
    1), ``r_scale`` (R = r_scale·I, 1), ``constraints`` ("table1"|"rotor", "table1"),
    ``offset_free`` (bool, false; not available yet).
    """
    from ..errors import ConfigError

    horizon = options.integer("horizon", 20, min=1)
    mode = options.choice("mode", ("preview", "paper"), "preview")
    coupled = options.boolean("coupled", False)
    terminal = options.choice("terminal", ("none", "cost", "set"), "cost")
    q = options.number("q_scale", 1.0, positive=True)
    r = options.number("r_scale", 1.0, positive=True)
    constraints = options.choice("constraints", ("table1", "rotor"), "table1")
    offset_free = options.boolean("offset_free", False)
    if offset_free:
        raise ConfigError(f"{options.path}.offset_free: offset-free MPC not available yet")
    cls = CoupledMPC if coupled else DecoupledMPC
    try:
        return cls(params, dt, horizon, q, r, mode, terminal,  # type: ignore[arg-type]
                   constraints)
    except ValueError as exc:
        raise ConfigError(f"{options.path}: {exc}") from exc
