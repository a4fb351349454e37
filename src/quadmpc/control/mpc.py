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

Each step first solves the same problem with *hard* state bounds (``z = U``, fewer variables
and rows); only if that QP fails is the soft one solved — identical answers whenever the hard
problem is feasible, since the slack penalty is exact: ``ρ`` (default 1e5) exceeds the
constraint multipliers met on this model (checked in the tests); ``ε`` (default 1) keeps the
Hessian positive definite.

A solution is used only if the solver says solved, every entry is finite and it satisfies
the input bounds, the slack signs and the softened rows to a tolerance. Otherwise the
**shifted previous plan** is applied (while one is left), then the **saturated LQR law**
``u = clip(u_ref + K (x − x_ref))``; the result records which.

The controllers (:class:`DecoupledMPC`, :class:`CoupledMPC`) work in the **heading frame**
by default: roll/pitch, their rates and torques are rotated by the measured yaw, so the
yaw-0 models are the hover linearization at the current heading (``heading_frame=False``
for the paper's yaw-0 model; see docs/mpc.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..constraints import Box, Polyhedron, rotor_input_box, table_i_input_box, table_i_state_box
from ..linear import LinearSystem, Subsystem, check_ab, discretize, linearize, subsystems
from ..model import NU, NX, PHI, PSI, TAUX, TAUY, THETA, wrap_angle
from ..model import P as ROLL_RATE
from ..model import Q as PITCH_RATE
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
    hard_first : bool
        Fast path: first solve the QP with hard state bounds (fewer variables and rows); only
        if that fails (infeasible, or any rejected answer) solve the soft QP. By exactness of
        the penalty both give the same answer whenever the hard problem is feasible, so this
        changes speed, not results. Needs a backend per QP: it is off when ``solver`` is a
        ready instance (which then solves the soft QP alone).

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
                 soft_quadratic: float = 1.0, check_tol: float = 1e-6,
                 hard_first: bool = True) -> None:
        A, B = check_ab(A, B)
        n, m = A.shape[0], B.shape[1]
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
        # backends: a factory/None/"daqp" gives one per QP (hard-first fast path);
        # a ready instance can serve one QP only, so it solves the soft problem alone
        instance = (solver is not None and not isinstance(solver, (str, type))
                    and hasattr(solver, "setup") and hasattr(solver, "solve"))
        self.hard_first = bool(hard_first) and not instance and self.n_rows > 0
        self.solver: QPSolver = make_solver(solver)
        self.hard_solver: QPSolver | None = make_solver(solver) if self.hard_first else None
        self.reset()

    # ------------------------------------------------------------------ construction
    def _build(self) -> None:
        n, m, N, A, B = self.n, self.m, self.N, self.A, self.B
        Apow = [np.eye(n)]
        for _ in range(N):
            Apow.append(A @ Apow[-1])
        Phi = np.vstack(Apow[1:])  # (N n, n): x_k = A^k x0 + ...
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
        self._Phi, self._Gam, self._Lam = Phi, Gam, Lam
        H_u = 2.0 * (Gam.T @ Qbar @ Gam + Rbar)
        H_u = 0.5 * (H_u + H_u.T)
        self._GQ2 = 2.0 * Gam.T @ Qbar  # f_u = GQ2 (free − X_ref) − 2 R̄ U_ref
        self._R2 = 2.0 * Rbar
        nU = N * m
        self._nU = nU
        # state-bound rows: stage k = 1..N, coordinates with a finite bound
        lo, hi = self.state_box.lower, self.state_box.upper
        bounded = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
        sel = np.array([k * n + i for k in range(N) for i in bounded], dtype=int)
        self._sel = sel
        self._x_hi = np.tile(hi, N)[sel]
        self._x_lo = np.tile(lo, N)[sel]
        G_sel = Gam[sel]
        ts = self.terminal_set if self.terminal == "set" else None
        Af = ts.F @ Gam[(N - 1) * n:] if ts is not None else np.zeros((0, nU))
        self._n_term = Af.shape[0]
        n_box = sel.size
        self._n_box = n_box
        u_hi = np.tile(self.input_box.upper, N)
        u_lo = np.tile(self.input_box.lower, N)
        # ---- hard QP: z = U; rows [G_sel (two-sided); A_f Γ_N (upper only)]
        self._Ah = np.vstack([G_sel, Af])
        self._hard_rows = self._Ah.shape[0]
        self._Hh = H_u
        self._fh = np.zeros(nU)
        self._uph = np.concatenate([u_hi, np.full(self._hard_rows, np.inf)])
        self._loh = np.concatenate([u_lo, np.full(self._hard_rows, -np.inf)])
        # ---- soft QP: z = [U, s_1..s_N]; rows G_sel − s ≤ hi, −G_sel − s ≤ −lo, A_f Γ_N − s_N
        fin_hi = np.isfinite(self._x_hi)
        fin_lo = np.isfinite(self._x_lo)
        self._fin_hi, self._fin_lo = fin_hi, fin_lo
        stage = sel // n
        rows = [G_sel[fin_hi], -G_sel[fin_lo], Af]
        stages = np.concatenate([stage[fin_hi], stage[fin_lo], np.full(Af.shape[0], N - 1)])
        Au = np.vstack(rows)
        n_rows = Au.shape[0]
        self.n_rows = n_rows
        self.n_soft = N if n_rows else 0
        self.n_vars = nU + self.n_soft
        As = np.zeros((n_rows, self.n_soft))
        if n_rows:
            As[np.arange(n_rows), stages.astype(int)] = -1.0
        self._A = np.hstack([Au, As])
        H = np.zeros((self.n_vars, self.n_vars))
        H[:nU, :nU] = H_u
        if self.n_soft:
            H[nU:, nU:] = self.soft_quadratic * np.eye(N)
        self._H = H
        self._f = np.zeros(self.n_vars)
        self._f[nU:] = self.soft_penalty
        nb = self.n_vars
        self._upper = np.full(nb + n_rows, np.inf)
        self._lower = np.full(nb + n_rows, -np.inf)
        self._upper[:nU] = u_hi
        self._lower[:nU] = u_lo
        self._lower[nU:nb] = 0.0
        self._u_hi, self._u_lo = u_hi, u_lo
        # heading-frame box scaling (see _set_heading_scale): coordinates of rows/entries
        self._sel_coord = sel % n
        self._u_coord = np.arange(nU) % m
        self._hmasks: tuple[NDArray[np.bool_], NDArray[np.bool_]] | None = None
        self._hkappa = (1.0, 1.0)

    def reset(self) -> None:
        """Forget the previous plan and the solvers' warm starts."""
        self._plan: Array | None = None
        self._plan_age = 0
        self.solver.setup(self._H, self._f.copy(), self._A, self._upper.copy(),
                          self._lower.copy())
        if self.hard_solver is not None:
            self.hard_solver.setup(self._Hh, self._fh.copy(), self._Ah, self._uph.copy(),
                                   self._loh.copy())

    def _set_heading_masks(self, state_mask: ArrayLike, input_mask: ArrayLike) -> None:
        """Which state (n,) and input (m,) coordinates the heading frame rotates (their boxes
        are scaled by :meth:`_set_heading_scale`)."""
        sm = np.asarray(state_mask, dtype=bool).reshape(self.n)
        um = np.asarray(input_mask, dtype=bool).reshape(self.m)
        if not (sm.any() or um.any()):
            self._hmasks = None
            return
        self._hmasks = (sm, um)
        self._hrows = np.flatnonzero(sm[self._sel_coord])  # entries of _x_hi / _x_lo
        self._hx_hi0, self._hx_lo0 = self._x_hi[self._hrows], self._x_lo[self._hrows]
        self._hu = np.flatnonzero(um[self._u_coord])  # entries of U
        self._hu_hi0, self._hu_lo0 = self._uph[self._hu], self._loh[self._hu]

    def _set_heading_scale(self, kappa: tuple[float, float]) -> None:
        """Boxes of the rotated coordinates scaled by ``kappa = (κ_tilt_rate, κ_torque)``
        (``(1, 1)``: the nominal box, bit for bit)."""
        if self._hmasks is None or kappa == self._hkappa:
            return
        self._hkappa = kappa
        kx, ku = kappa
        r = self._hrows
        self._x_hi[r] = self._hx_hi0 * kx
        self._x_lo[r] = self._hx_lo0 * kx
        iu = self._hu
        hi = self._hu_hi0 * ku
        lo = self._hu_lo0 * ku
        self._uph[iu] = hi
        self._loh[iu] = lo
        self._upper[iu] = hi
        self._lower[iu] = lo

    def _boxes_now(self) -> tuple[Array, Array, Array, Array]:
        """``(x_lo, x_hi, u_lo, u_hi)`` per coordinate as scaled by the heading frame."""
        sb, ib = self.state_box, self.input_box
        if self._hmasks is None or self._hkappa == (1.0, 1.0):
            return sb.lower, sb.upper, ib.lower, ib.upper
        sm, um = self._hmasks
        sx = np.where(sm, self._hkappa[0], 1.0)
        su = np.where(um, self._hkappa[1], 1.0)
        return sb.lower * sx, sb.upper * sx, ib.lower * su, ib.upper * su

    # ------------------------------------------------------------------ per step
    def _prepare(self, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
                 disturbance: ArrayLike | None) -> tuple[Array, Array, Array, Array | None]:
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
        if not np.isfinite(x0a).all():
            raise ValueError(f"x0 has non-finite entries: {x0a}")
        if not (np.isfinite(xr).all() and np.isfinite(ur).all()):
            raise ValueError("x_ref and u_ref must be finite (found NaN or inf)")
        d = None
        if disturbance is not None:
            d = np.asarray(disturbance, float)
            if d.shape != (n,) or not np.isfinite(d).all():
                raise ValueError(f"disturbance must be {n} finite numbers, got {disturbance!r}")
        return x0a, xr, ur, d

    def _free(self, x0: Array, d: Array | None) -> Array:
        free = self._Phi @ x0
        if d is not None:
            free += self._Lam @ d
        return free

    def _linear_term(self, free: Array, xr: Array, ur: Array) -> Array:
        return self._GQ2 @ (free - xr[1:].ravel()) - self._R2 @ ur.ravel()

    def _hard_vectors(self, free: Array, xr: Array) -> tuple[Array, Array]:
        nU, nb = self._nU, self._n_box
        up, lo = self._uph, self._loh
        fs = free[self._sel]
        up[nU:nU + nb] = self._x_hi - fs
        lo[nU:nU + nb] = self._x_lo - fs
        if self._n_term and self.terminal_set is not None:
            n = self.n
            up[nU + nb:] = self.terminal_set.f + self.terminal_set.F @ (xr[-1] - free[-n:])
        return up, lo

    def _soft_vectors(self, fu: Array, free: Array, xr: Array) -> tuple[Array, Array, Array]:
        nU, nb = self._nU, self.n_vars
        f = self._f
        f[:nU] = fu
        up = self._upper
        fs = free[self._sel]
        a = int(self._fin_hi.sum())
        b = int(self._fin_lo.sum())
        up[nb:nb + a] = self._x_hi[self._fin_hi] - fs[self._fin_hi]
        up[nb + a:nb + a + b] = fs[self._fin_lo] - self._x_lo[self._fin_lo]
        if self._n_term and self.terminal_set is not None:
            n = self.n
            up[nb + a + b:] = self.terminal_set.f + self.terminal_set.F @ (xr[-1] - free[-n:])
        return f, up, self._lower

    def qp_data(self, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
                disturbance: ArrayLike | None = None, soft: bool = True
                ) -> tuple[Array, Array, Array, Array, Array]:
        """The condensed QP for these data, in daqp's form (copies).

        Parameters
        ----------
        x0, x_ref, u_ref, disturbance
            As :meth:`solve`.
        soft : bool
            The soft QP (``z = [u_0 … u_{N−1}, s_1 … s_N]``, always feasible) or the hard one
            (``z = U``, state bounds as two-sided rows) that the fast path tries first.

        Returns
        -------
        H : ndarray, shape (n_z, n_z)
        f : ndarray, shape (n_z,)
        A : ndarray, shape (rows, n_z)
        upper, lower : ndarray, shape (n_z + rows,)
            Simple bounds on ``z`` first, then the rows.
        """
        x0a, xr, ur, d = self._prepare(x0, x_ref, u_ref, disturbance)
        free = self._free(x0a, d)
        fu = self._linear_term(free, xr, ur)
        if soft:
            f, up, lo = self._soft_vectors(fu, free, xr)
            return self._H.copy(), f.copy(), self._A.copy(), up.copy(), lo.copy()
        up, lo = self._hard_vectors(free, xr)
        return self._Hh.copy(), fu.copy(), self._Ah.copy(), up.copy(), lo.copy()

    def _check(self, z: Array, nz: int, A: Array, up: Array, lo: Array) -> bool:
        """Finite, within the simple bounds and the rows to ``check_tol`` (relative to the
        size of the numbers involved)."""
        if z.shape != (nz,):
            return False
        zmax = float(np.abs(z).max())
        if not math.isfinite(zmax):  # NaN propagates through max; inf is caught too
            return False
        tol = self.check_tol * (1.0 + zmax)
        if float(np.maximum(z - up[:nz], lo[:nz] - z).max()) > tol:
            return False
        if A.shape[0]:
            r = A @ z
            tol = self.check_tol * (1.0 + float(np.abs(r).max()))
            if float(np.maximum(r - up[nz:], lo[nz:] - r).max()) > tol:
                return False
        return True

    @staticmethod
    def _call(solver: QPSolver, f: Array, up: Array, lo: Array, nz: int
              ) -> tuple[str, bool, int, Array, float]:
        try:
            res = solver.solve(f, up, lo)
            z = res.z
            if type(z) is not np.ndarray or z.dtype != np.float64 or z.ndim != 1:
                z = np.asarray(z, float).reshape(-1)
            return (res.status, bool(res.solved), int(res.iterations), z,
                    float(res.solve_time_s))
        except Exception as exc:  # a backend must never take the controller down
            return f"error: {exc}", False, 0, np.full(nz, np.nan), 0.0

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
        return self._solve(x0a, xr, ur, d)

    def _solve(self, x0: Array, xr: Array, ur: Array, d: Array | None) -> MPCResult:
        """:meth:`solve` on validated arrays ``x0`` (n,), ``xr`` (N+1, n), ``ur`` (N, m)."""
        nU = self._nU
        free = self._free(x0, d)
        fu = self._linear_term(free, xr, ur)
        t0 = time.perf_counter()
        iters = 0
        status = ""
        if self.hard_solver is not None:
            up, lo = self._hard_vectors(free, xr)
            status, ok, it, z, _ = self._call(self.hard_solver, fu, up, lo, nU)
            iters += it
            if ok and self._check(z, nU, self._Ah, up, lo):
                return self._accept(x0, z, free, xr, ur, status, t0, iters, 0.0)
        f, up, lo = self._soft_vectors(fu, free, xr)
        status, ok, it, z, _ = self._call(self.solver, f, up, lo, self.n_vars)
        iters += it
        if ok and self._check(z, self.n_vars, self._A, up, lo):
            s = z[nU:]
            slack = max(float(s.max()), 0.0) if s.size else 0.0
            return self._accept(x0, z, free, xr, ur, status, t0, iters, slack)
        if ok:
            status = "not_finite" if not np.isfinite(z).all() else f"{status}_rejected"
        return self._fallback(x0, xr, ur, d, status, time.perf_counter() - t0, iters)

    def _hard_only(self, x0: Array, xr: Array, ur: Array, d: Array | None
                   ) -> tuple[Array, Array, int] | None:
        """Try only the hard QP (validated arrays); ``(U flat (N m,), free, iterations)`` if its
        answer passed the checks, else None. Touches neither the plan nor the fallbacks."""
        if self.hard_solver is None:
            return None
        free = self._free(x0, d)
        fu = self._linear_term(free, xr, ur)
        up, lo = self._hard_vectors(free, xr)
        _, ok, it, z, _ = self._call(self.hard_solver, fu, up, lo, self._nU)
        if ok and self._check(z, self._nU, self._Ah, up, lo):
            return z, free, it
        return None

    def _accept(self, x0: Array, z: Array, free: Array, xr: Array, ur: Array, status: str,
                t0: float, iters: int, slack: float) -> MPCResult:
        N, m, n, nU = self.N, self.m, self.n, self._nU
        dt = time.perf_counter() - t0
        U = z[:nU].reshape(N, m)
        X = np.empty((N + 1, n))
        X[0] = x0
        X[1:] = (free + self._Gam @ z[:nU]).reshape(N, n)
        self._plan = U.copy()
        self._plan_age = 0
        s = z[nU:] if z.size > nU else np.zeros(0)
        return MPCResult(U[0].copy(), U, X, status, dt, slack, iters, FALLBACK_NONE, True,
                         (self, xr, ur, s))

    def _fallback(self, x0: Array, xr: Array, ur: Array, d: Array | None, status: str,
                  dt: float, iters: int) -> MPCResult:
        N, m = self.N, self.m
        sx_lo, sx_hi, lo, hi = self._boxes_now()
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
        viol = np.maximum(np.maximum(X[1:] - sx_hi, sx_lo - X[1:]), 0.0)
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


def _sample(reference: Reference, times: NDArray[Any], t: float) -> tuple[Array, ...]:
    s = reference.sample(times)
    pos = np.asarray(s.position, float).reshape(-1, 3)
    vel = np.asarray(s.velocity, float).reshape(-1, 3)
    acc = np.asarray(s.acceleration, float).reshape(-1, 3)
    yaw = np.asarray(s.yaw, float).reshape(-1)
    yaw_rate = np.asarray(s.yaw_rate, float).reshape(-1)
    # one finiteness test for all: any NaN or inf makes the sum non-finite
    total = pos.sum() + vel.sum() + acc.sum() + yaw.sum() + yaw_rate.sum()
    if not math.isfinite(total):
        raise ValueError(f"reference at t={t} (over the horizon) is not finite; "
                         "refusing to command")
    return pos, vel, acc, yaw, yaw_rate


def _wrap(a: float) -> float:
    """Angle wrapped to (−π, π]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


_YAW_ZERO = 1e-12
"""|sin ψ| below this (with cos ψ > 0) counts as ψ = 0: the rounding-level yaw a plant picks
up at zero heading leaves the controller bit-identical to its unrotated form."""


def _cos_sin(psi: float) -> tuple[float, float]:
    c, s = math.cos(psi), math.sin(psi)
    if -_YAW_ZERO < s < _YAW_ZERO and c > 0.0:
        return 1.0, 0.0
    return c, s


def _rotate_state(x: Array, c: float, s: float) -> None:
    """In place: (φ, θ) and (p, q) of ``x`` (12,) rotated by (c, s) = (cos ψ, sin ψ)
    (``θ_w = θ c + φ s``, ``φ_w = φ c − θ s``; ``s → −s`` is the inverse)."""
    phi, th, _, p, q = x[:5].tolist()
    x[THETA] = th * c + phi * s
    x[PHI] = phi * c - th * s
    x[PITCH_RATE] = q * c + p * s
    x[ROLL_RATE] = p * c - q * s


def _torques_to_body(u: Array, c: float, s: float, ixy: float) -> None:
    """In place: heading-frame torques of ``u`` (4,) to body torques, ``ixy = Ix/Iy``."""
    tx, ty = float(u[TAUX]), float(u[TAUY])
    u[TAUX] = c * tx + s * ixy * ty
    u[TAUY] = c * ty - s / ixy * tx


def _wrap_ref(a: float) -> float:
    """Reference yaw in (−π, π]: unchanged (bit for bit) if already there, else wrapped."""
    if -math.pi < a <= math.pi:
        return a
    return float(wrap_angle(a))


class _MPCController:
    """Shared parts of the decoupled and coupled controllers."""

    params: QuadrotorParams
    dt: float
    horizon: int
    mode: str
    state_box: Box
    input_box: Box
    _info: StepInfo

    def _init_common(self, params: QuadrotorParams | None, dt: float, horizon: int,
                     mode: str, heading_frame: bool, state_box: Box | None,
                     input_box: Box | None, constraints: str, terminal: Terminal) -> None:
        """Validation and set-up shared by the decoupled and coupled controllers."""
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
        self._no_cx = np.zeros(NX, dtype=bool)
        self._no_cu = np.zeros(NU, dtype=bool)
        self._x_off = np.zeros(NX)  # steady-state disturbance compensation (preview mode)
        self._u_off = np.zeros(NU)
        self._info = StepInfo()
        if not isinstance(heading_frame, (bool, np.bool_)):
            raise ValueError(f"heading_frame must be True or False, got {heading_frame!r}")
        self.heading_frame = bool(heading_frame)
        self._ixy = self.params.Ix / self.params.Iy
        self._rho = max(self._ixy, 1.0 / self._ixy)
        self._cs = (1.0, 0.0)  # (cos ψ, sin ψ) of this step's heading rotation
        self._kappa = (1.0, 1.0)  # box scale of the rotated (tilt/rate, torque) coordinates
        self.state_box = _box_like(state_box, table_i_state_box(), NX, "state_box")
        self.input_box = _box_like(input_box, _input_box_for(constraints, self.params), NU,
                                   "input_box")
        self._init_heading()
        self.constraints = constraints
        self.terminal = terminal

    def _init_heading(self) -> None:
        """Check the boxes for the heading frame and set the clip boxes (after the boxes)."""
        self._clip_x = (self.state_box.lower, self.state_box.upper)
        self._clip_u = (self.input_box.lower, self.input_box.upper)
        self._hmask_x = np.zeros(NX, dtype=bool)
        self._hmask_x[[PHI, THETA, ROLL_RATE, PITCH_RATE]] = True
        self._hmask_u = np.zeros(NU, dtype=bool)
        self._hmask_u[[TAUX, TAUY]] = True
        self._hidx_x = np.flatnonzero(self._hmask_x)
        self._hidx_u = np.flatnonzero(self._hmask_u)
        self._hclip = (self.state_box.upper[self._hidx_x], self.input_box.upper[self._hidx_u])
        self._hclip_x = (self.state_box.lower.copy(), self.state_box.upper.copy())
        self._hclip_u = (self.input_box.lower.copy(), self.input_box.upper.copy())
        ib = self.input_box
        self._tau_box = (float(ib.lower[TAUX]), float(ib.upper[TAUX]), float(ib.lower[TAUY]),
                         float(ib.upper[TAUY]))
        if not self.heading_frame:
            return
        checks = ((self.state_box, ((PHI, THETA), (ROLL_RATE, PITCH_RATE)), "state_box"),
                  (self.input_box, ((TAUX, TAUY),), "input_box"))
        for box, pairs, what in checks:
            for i, j in pairs:
                v = np.array([box.upper[i], box.upper[j], -box.lower[i], -box.lower[j]])
                if not np.allclose(v, v[0], rtol=1e-9, atol=0.0):
                    raise ValueError(
                        f"heading_frame=True rotates ({box.names[i]}, {box.names[j]}) and "
                        f"needs {what} symmetric and equal in them (bounds ±b), got "
                        f"[{box.lower[i]}, {box.upper[i]}] and [{box.lower[j]}, "
                        f"{box.upper[j]}]; pass heading_frame=False")

    @property
    def info(self) -> StepInfo:
        """Info of the last step."""
        return self._info

    # ------------------------------------------------------------------ heading frame
    def _heading_cs(self, psi: float | None) -> tuple[float, float]:
        if not self.heading_frame or psi is None:
            return 1.0, 0.0
        return _cos_sin(psi)

    def to_heading_frame(self, x: ArrayLike, psi: float | None = None) -> Array:
        """State (12,) with roll/pitch and their rates rotated into the heading frame.

        ``θ_w = θ cψ + φ sψ``, ``φ_w = φ cψ − θ sψ``, ``q_w = q cψ + p sψ``,
        ``p_w = p cψ − q sψ``: the world-aligned virtual tilts, for which the yaw-0 model is
        the hover linearization at yaw ψ. ``psi`` [rad] defaults to ``x[ψ]``. A copy; the
        identity when :attr:`heading_frame` is off or ψ = 0.
        """
        xa = np.array(x, dtype=float)
        c, s = self._heading_cs(float(xa[PSI]) if psi is None else float(psi))
        if s != 0.0 or c != 1.0:
            _rotate_state(xa, c, s)
        return xa

    def from_heading_frame(self, x_w: ArrayLike, psi: float | None = None) -> Array:
        """Inverse of :meth:`to_heading_frame` (``psi`` defaults to ``x_w[ψ]``)."""
        xa = np.array(x_w, dtype=float)
        c, s = self._heading_cs(float(xa[PSI]) if psi is None else float(psi))
        if s != 0.0 or c != 1.0:
            _rotate_state(xa, c, -s)
        return xa

    def input_to_heading_frame(self, u: ArrayLike, psi: float) -> Array:
        """Input (4,) (absolute or deviation) with ``(τx, τy)`` mapped to the heading frame:
        ``τx_w = c τx − s (Ix/Iy) τy``, ``τy_w = (s Iy/Ix) τx + c τy`` (inverse of the map
        the controller applies to its command; a copy)."""
        ua = np.array(u, dtype=float)
        c, s = self._heading_cs(float(psi))
        if s != 0.0 or c != 1.0:
            tx, ty = float(ua[TAUX]), float(ua[TAUY])
            ua[TAUX] = c * tx - s * self._ixy * ty
            ua[TAUY] = s / self._ixy * tx + c * ty
        return ua

    def input_from_heading_frame(self, u_w: ArrayLike, psi: float) -> Array:
        """Inverse of :meth:`input_to_heading_frame`: ``τx = c τx_w + s (Ix/Iy) τy_w``,
        ``τy = c τy_w − s (Iy/Ix) τx_w`` (a copy)."""
        ua = np.array(u_w, dtype=float)
        c, s = self._heading_cs(float(psi))
        if s != 0.0 or c != 1.0:
            _torques_to_body(ua, c, s, self._ixy)
        return ua

    def _heading_step(self, x: Array) -> None:
        """This step's rotation from the measured yaw, and the boxes it implies."""
        c, s = _cos_sin(float(x[PSI]))
        self._cs = (c, s)
        ac, as_ = abs(c), abs(s)
        kappa = (1.0 / (ac + as_), 1.0 / (ac + self._rho * as_))
        if kappa == self._kappa:
            return
        self._kappa = kappa
        if kappa == (1.0, 1.0):
            self._clip_x = (self.state_box.lower, self.state_box.upper)
            self._clip_u = (self.input_box.lower, self.input_box.upper)
        else:  # symmetric boxes (checked): scale ±b of the rotated coordinates
            xb, ub = self._hclip
            xl, xh = self._hclip_x
            ul, uh = self._hclip_u
            v = xb * kappa[0]
            xh[self._hidx_x] = v
            xl[self._hidx_x] = -v
            v = ub * kappa[1]
            uh[self._hidx_u] = v
            ul[self._hidx_u] = -v
            self._clip_x = (xl, xh)
            self._clip_u = (ul, uh)

    def _to_body(self, u: Array) -> Array:
        """Map the heading-frame torques of command ``u`` (4,) back to the body, in place,
        clipped to the input box (only reachable by a fallback plan made at another yaw)."""
        c, s = self._cs
        if s != 0.0 or c != 1.0:
            _, tx, ty, _ = u.tolist()
            ixy = self._ixy
            lx, hx, ly, hy = self._tau_box
            u[TAUX] = min(max(c * tx + s * ixy * ty, lx), hx)
            u[TAUY] = min(max(c * ty - s / ixy * tx, ly), hy)
        return u

    def _references(self, t: float, x: Array, reference: Reference
                    ) -> tuple[Array, Array, Array, Array, Array]:
        """Sample the reference for this step.

        Returns
        -------
        xm : (12,) state with yaw moved next to the reference yaw (error wrapped); the
             reference yaw itself is wrapped to (−π, π] (preview: the first sample, the
             others kept continuous with it); with the heading frame, (φ, θ) and (p, q)
             rotated by the measured yaw (this also sets the step's rotation and boxes)
        xs : (1, 12) current reference (position, yaw) in paper mode; (N+1, 12) preview
             targets per stage, projected onto the state box
        us : (N, 4) preview input targets (projected), empty in paper mode
        cx, cu : (12,), (4,) booleans: which target columns had to be projected
        """
        if self.heading_frame:
            self._heading_step(x)
        if self.mode == "paper":
            pos, vel, acc, yaw, yaw_rate = _sample(reference, np.array([t]), t)
            xs = np.zeros((1, NX))
            xs[0, 9:12] = pos[0]
            xs[0, PSI] = _wrap_ref(float(yaw[0]))
            us = np.zeros((0, NU))
            cx = np.zeros(NX, dtype=bool)
            cu = np.zeros(NU, dtype=bool)
        else:
            pos, vel, acc, yaw, yaw_rate = _sample(reference, t + self._offsets, t)
            if np.abs(yaw - yaw[0]).max() > 3.0:
                yaw = np.unwrap(yaw)
            y0 = float(yaw[0])
            y0w = _wrap_ref(y0)
            if y0w != y0:  # first sample into (−π, π], the rest continuous with it
                yaw = yaw + (y0w - y0)
                yaw[0] = y0w
            xs_raw, us_raw = self._flat(pos, vel, acc, yaw, yaw_rate)
            xs_raw += self._x_off
            us_raw = us_raw[:-1] + self._u_off
            (sx_lo, sx_hi), (su_lo, su_hi) = self._clip_x, self._clip_u
            xs = np.minimum(np.maximum(xs_raw, sx_lo), sx_hi)  # = np.clip (finite), cheaper
            us = np.minimum(np.maximum(us_raw, su_lo), su_hi)
            if (xs == xs_raw).all() and (us == us_raw).all():  # finite: checked above
                cx, cu = self._no_cx, self._no_cu  # the usual case: nothing clipped
            else:
                cx = np.asarray((np.abs(xs - xs_raw) > 1e-9).any(axis=0))
                cu = np.asarray((np.abs(us - us_raw) > 1e-9).any(axis=0))
        xm = x.copy()
        xm[PSI] = xs[0, PSI] + _wrap(float(x[PSI] - xs[0, PSI]))  # shortest way round
        c, s = self._cs
        if s != 0.0 or c != 1.0:
            _rotate_state(xm, c, s)  # tilts and rates into the heading frame
        return xm, xs, us, cx, cu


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
    batched : bool
        Fast path (default backend only): stack the four hard QPs into one block-diagonal
        daqp call; any failure there falls through to the per-subsystem solves (soft
        constraints, fallbacks), so only speed changes.
    heading_frame : bool
        Rotate roll/pitch, their rates and the roll/pitch torques by the measured yaw ψ
        every step (default), so that the yaw-0 subsystems are the hover linearization at
        yaw ψ: the MPC works on the world-aligned virtual tilts ``θ_w = θ cψ + φ sψ``,
        ``φ_w = φ cψ − θ sψ`` (rates alike) and its torques go back to the body as
        ``τx = c τx_w + s (Ix/Iy) τy_w``, ``τy = c τy_w − s (Iy/Ix) τx_w``. The boxes on
        these coordinates are scaled by ``1/(|c| + |s|)`` (torques ``1/(|c| + |s| ρ)``,
        ``ρ = max(Ix/Iy, Iy/Ix)``), the largest box whose rotation stays inside the body
        box; they must be symmetric and equal in (φ, θ), (p, q), (τx, τy). False: the
        paper's yaw-0 model on the body angles.
    **kwargs
        Passed to each :class:`SubsystemMPC` (``soft_penalty``, ``soft_quadratic``,
        ``hard_first``, ``check_tol``).

    Notes
    -----
    Predictions (:attr:`last_results`) are in the heading frame. Disturbances:
    :meth:`set_disturbance` or ``step(..., disturbance=...)`` (heading-frame coordinates
    for x and y).
    """

    def __init__(self, params: QuadrotorParams | None = None, dt: float = 0.05,
                 horizon: int = 20, Q: Any = 1.0, R: Any = 1.0, mode: str = "preview",
                 terminal: Terminal = "cost", constraints: str = "table1",
                 solver: object | None = None, state_box: Box | None = None,
                 input_box: Box | None = None,
                 terminal_sets: dict[str, Polyhedron] | None = None, batched: bool = True,
                 heading_frame: bool = True, **kwargs: Any) -> None:
        self._init_common(params, dt, horizon, mode, heading_frame, state_box, input_box,
                          constraints, terminal)
        sbox, ibox = self.state_box, self.input_box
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
        self._parts = [(name, mpc, list(mpc.sub.state_indices), mpc.sub.input_index,
                        mpc.sub.state_indices[mpc.sub.output_index])
                       for name, mpc in self.mpcs.items()]
        self._disturbance: dict[str, Array | None] = {name: None for name in subs}
        self._any_disturbance = False
        self._results: dict[str, MPCResult] = {}
        self._batch_last: tuple[Any, ...] | None = None
        default_backend = solver is None or (isinstance(solver, str) and solver == "daqp")
        self._batch = (self._build_batch(kwargs) if batched and default_backend
                       and all(mpc.hard_first for mpc in self.mpcs.values()) else None)
        if self.heading_frame:
            for _, mpc, idx, j, _ in self._parts:
                mpc._set_heading_masks(self._hmask_x[idx], self._hmask_u[[j]])
            if self._batch is not None:
                self._batch._set_heading_masks(self._hmask_x[self._perm],
                                               self._hmask_u[self._iperm])

    def _build_batch(self, kwargs: dict[str, Any]) -> LinearMPC:
        """The four hard subsystem QPs stacked block-diagonally into one QP (one solver call
        per step instead of four; the problems are separable, so the optimum is the same)."""
        import scipy.linalg

        parts = self._parts
        self._perm = np.array([i for _, _, idx, _, _ in parts for i in idx], dtype=np.intp)
        self._iperm = np.array([j for _, _, _, j, _ in parts], dtype=np.intp)
        self._slices = []
        k = 0
        for _, mpc, _, _, _ in parts:
            self._slices.append(slice(k, k + mpc.n))
            k += mpc.n
        mp = [p[1] for p in parts]
        A = scipy.linalg.block_diag(*[m.A for m in mp])
        B = scipy.linalg.block_diag(*[m.B for m in mp])
        Q = scipy.linalg.block_diag(*[m.Q for m in mp])
        R = scipy.linalg.block_diag(*[m.R for m in mp])
        P = scipy.linalg.block_diag(*[m.P for m in mp])
        sb = Box(np.concatenate([m.state_box.lower for m in mp]),
                 np.concatenate([m.state_box.upper for m in mp]))
        ib = Box(np.concatenate([m.input_box.lower for m in mp]),
                 np.concatenate([m.input_box.upper for m in mp]))
        ts = None
        if self.terminal == "set":
            sets_ = [m.terminal_set for m in mp]
            ts = Polyhedron(scipy.linalg.block_diag(*[t.F for t in sets_ if t is not None]),
                            np.concatenate([t.f for t in sets_ if t is not None]))
        # block-diagonal steady-state selector map: rhs [−d_s, r_s] per subsystem → [x; u]
        sels = [m.selector for m in mp]
        self._sel_exact = all(sl._exact for sl in sels)
        rows_x: list[int] = []
        rows_u: list[int] = []
        r_pos: list[int] = []
        d_pos: list[list[int]] = []
        off_z = off_r = 0
        for sl in sels:
            rows_x += list(range(off_z, off_z + sl.n))
            rows_u += list(range(off_z + sl.n, off_z + sl.n + sl.m))
            d_pos.append(list(range(off_r, off_r + sl.n)))
            r_pos += list(range(off_r + sl.n, off_r + sl.n + sl.p))
            off_z += sl.n + sl.m
            off_r += sl.n + sl.p
        self._sel_M = scipy.linalg.block_diag(*[sl._map for sl in sels])[rows_x + rows_u]
        self._sel_lo = np.concatenate([sl.x_lo for sl in sels] + [sl.u_lo for sl in sels])
        self._sel_hi = np.concatenate([sl.x_hi for sl in sels] + [sl.u_hi for sl in sels])
        self._sel_rpos = np.array(r_pos, dtype=np.intp)
        self._sel_dpos = d_pos
        self._sel_out = np.array([p[4] for p in parts], dtype=np.intp)
        self._sel_rhs = np.zeros(off_r)
        kw = {k: v for k, v in kwargs.items() if k in ("check_tol",)}
        return LinearMPC(A, B, self.horizon, Q, R, sb, ib, self.terminal, ts, None, P=P, **kw)

    @property
    def last_results(self) -> dict[str, MPCResult]:
        """Per-subsystem results of the last step (built on demand after a batched step)."""
        if self._batch_last is not None and self._batch is not None:
            U, x0, free, xr, ur, status, dt, iters = self._batch_last
            N = self.horizon
            X = np.empty((N + 1, NX))
            X[0] = x0
            X[1:] = (free + self._batch._Gam @ U.ravel()).reshape(N, NX)
            out = {}
            for (name, mpc, _, _, _), sl, k in zip(self._parts, self._slices, range(4),
                                                  strict=True):
                Us = U[:, k:k + 1].copy()
                out[name] = MPCResult(Us[0].copy(), Us, X[:, sl].copy(), status, dt, 0.0,
                                      iters, FALLBACK_NONE, True,
                                      (mpc, xr[:, sl], ur[:, k:k + 1], np.zeros(0)))
            self._results = out
            self._batch_last = None
        return self._results

    def set_disturbance(self, disturbance: dict[str, ArrayLike] | None) -> None:
        """Constant additive disturbances per subsystem for the prediction and the target.

        Parameters
        ----------
        disturbance : dict or None
            ``{"x": d_x (4,), "y": d_y (4,), "z": d_z (2,), "yaw": d_yaw (2,)}`` in the
            discrete model ``x⁺ = A x + B u + d`` (subsystem state units per step); missing
            names keep their value, ``None`` clears all. Holds until changed.

        Notes
        -----
        Paper mode passes ``d`` to each subsystem's target selector (eq. 30 becomes
        ``x_ref = A x_ref + B u_ref + d``); preview mode adds the steady-state compensation
        (the selector's target for ``r = 0`` and this ``d``) to every stage's target. Both
        modes use ``d`` in the prediction.
        """
        new = dict(self._disturbance)
        if disturbance is None:
            new = {name: None for name in self.mpcs}
        else:
            for name, d in disturbance.items():
                if name not in self.mpcs:
                    raise ValueError(f"unknown subsystem {name!r}; expected one of "
                                     f"{list(self.mpcs)}")
                if d is None:
                    new[name] = None
                    continue
                da = np.asarray(d, float)
                n = self.mpcs[name].n
                if da.shape != (n,) or not np.isfinite(da).all():
                    raise ValueError(f"disturbance[{name!r}] must be {n} finite numbers, "
                                     f"got {d!r}")
                new[name] = da
        x_off = np.zeros(NX)
        u_off = np.zeros(NU)
        for name, mpc, idx, j, _ in self._parts:
            dn = new[name]
            if dn is not None:
                tgt = mpc.selector.select(np.zeros(1), dn)
                x_off[idx] = tgt.x
                u_off[j] = tgt.u[0]
        self._disturbance, self._x_off, self._u_off = new, x_off, u_off
        self._any_disturbance = any(v is not None for v in new.values())
        if self._batch is not None:
            for k, (name, _, _, _, _) in enumerate(self._parts):
                dn = new[name]
                self._sel_rhs[self._sel_dpos[k]] = 0.0 if dn is None else -dn

    def reset(self) -> None:
        """Clear previous plans and warm starts (disturbances are kept)."""
        for mpc in self.mpcs.values():
            mpc.reset()
        if self._batch is not None:
            self._batch.reset()
        self._results = {}
        self._batch_last = None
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
        xm, xs, us, cx, cu = self._references(t, xa, reference)
        paper = self.mode == "paper"
        N = self.horizon
        u = self._ubar.copy()
        if self._batch is not None:
            self._batch._set_heading_scale(self._kappa)
        fast = self._batched_targets(xs) if paper and self._batch is not None else None
        if fast is not None:  # all four targets reachable: one mat-vec gave them
            if self._step_batched(xm, np.broadcast_to(fast[0], (N + 1, NX)),
                                  np.broadcast_to(fast[1], (N, NU)), [False] * 4, u, t0):
                return self._to_body(u)
        targets: list[tuple[Any, Any, bool]] = []
        clipped = (cx is not self._no_cx) or (cu is not self._no_cu)
        for name, mpc, idx, j, out in self._parts:
            if paper:
                tgt = mpc.selector.select(xs[0, out:out + 1], self._disturbance[name])
                targets.append((tgt.x, tgt.u, tgt.unreachable))
            else:  # slices are taken only if the per-subsystem path needs them
                targets.append((None, None, clipped and bool(cx[idx].any() or cu[j])))
        if self._batch is not None and fast is None:
            if paper:
                xr_b = np.broadcast_to(np.concatenate([tg[0] for tg in targets]), (N + 1, NX))
                ur_b = np.broadcast_to(np.concatenate([tg[1] for tg in targets]), (N, NU))
            else:
                xr_b, ur_b = xs[:, self._perm], us[:, self._iperm]
            if self._step_batched(xm, xr_b, ur_b, [tg[2] for tg in targets], u, t0):
                return self._to_body(u)
        extra: dict[str, Any] = {}
        fb, slack, iters, unreachable, ok, qp_time = FALLBACK_NONE, 0.0, 0, False, True, 0.0
        results = {}
        for (name, mpc, idx, j, _), (xr, ur, unr) in zip(self._parts, targets, strict=True):
            d = self._disturbance[name]
            if paper:
                xr = np.broadcast_to(xr, (N + 1, mpc.n))
                ur = np.broadcast_to(ur, (N, 1))
            else:
                xr, ur = xs[:, idx], us[:, j:j + 1]
            mpc._set_heading_scale(self._kappa)
            res = mpc._solve(xm[idx], xr, ur, d)
            results[name] = res
            u[j] += res.u0[0]
            if res.fallback != FALLBACK_NONE:
                ok = False
                if _FALLBACK_RANK[res.fallback] > _FALLBACK_RANK[fb]:
                    fb = res.fallback
            if res.slack > slack:
                slack = res.slack
            iters += res.iterations
            unreachable = unreachable or unr
            qp_time += res.solve_time_s
            extra[name] = {"status": res.status, "fallback": res.fallback, "slack": res.slack,
                           "iterations": res.iterations, "target_unreachable": unr}
        extra["qp_time_s"] = qp_time
        extra["batched"] = False
        self._results = results
        self._batch_last = None
        self._info = StepInfo("ok" if ok else "fallback", time.perf_counter() - t0, fb,
                              slack, iters, False, unreachable, extra)
        return self._to_body(u)

    def _batched_targets(self, xs: Array) -> tuple[Array, Array] | None:
        """Paper-mode targets of all four subsystems from one mat-vec (block-diagonal selector
        map); None if any is unreachable (then the per-subsystem selectors run)."""
        if not self._sel_exact:
            return None
        rhs = self._sel_rhs
        rhs[self._sel_rpos] = xs[0, self._sel_out]
        z = self._sel_M @ rhs
        tol = 1e-9
        if (z - self._sel_hi).max() > tol or (self._sel_lo - z).max() > tol:
            return None
        return z[:NX], z[NX:]

    def _step_batched(self, xm: Array, xr: Array, ur: Array, unreach: list[bool], u: Array,
                      t0: float) -> bool:
        """Try the stacked hard QP for targets ``xr`` (N+1, 12), ``ur`` (N, 4) in batch order;
        on success fill ``u`` and the info and return True."""
        batch = self._batch
        assert batch is not None  # guarded by the caller
        N = self.horizon
        dist = self._disturbance
        d = None
        if self._any_disturbance:
            d = np.concatenate([dist[name] if dist[name] is not None
                                else np.zeros(mpc.n) for name, mpc, _, _, _ in self._parts])
        x0b = xm[self._perm]
        tq = time.perf_counter()
        got = batch._hard_only(x0b, xr, ur, d)
        tq = time.perf_counter() - tq
        if got is None:
            return False
        z, free, iters = got
        U = z.reshape(N, NU)  # z is a fresh array from the solver: views are safe
        u[self._iperm] += U[0]
        for k, (_, mpc, _, _, _) in enumerate(self._parts):
            mpc._plan = U[:, k:k + 1]  # kept for the shifted-plan fallback
            mpc._plan_age = 0
        self._batch_last = (U, x0b, free, xr, ur, "solved", tq, iters)
        extra: dict[str, Any] = {}
        unreachable = False
        for (name, _, _, _, _), unr in zip(self._parts, unreach, strict=True):
            extra[name] = {"status": "solved", "fallback": FALLBACK_NONE, "slack": 0.0,
                           "target_unreachable": unr}
            unreachable = unreachable or unr
        extra["qp_time_s"] = tq
        extra["batched"] = True
        self._info = StepInfo("ok", time.perf_counter() - t0, FALLBACK_NONE, 0.0, iters,
                              False, unreachable, extra)
        return True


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
    heading_frame : bool
        As :class:`DecoupledMPC` (default True).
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
                 heading_frame: bool = True, **kwargs: Any) -> None:
        self._init_common(params, dt, horizon, mode, heading_frame, state_box, input_box,
                          constraints, terminal)
        sbox, ibox = self.state_box, self.input_box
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
        if self.heading_frame:
            self.mpc._set_heading_masks(self._hmask_x, self._hmask_u)
        self._disturbance: Array | None = None
        self.last_result: MPCResult | None = None

    def set_disturbance(self, disturbance: ArrayLike | None) -> None:
        """Constant additive disturbance ``d`` (12,) of ``x⁺ = A x + B u + d``; None clears.

        Used in the prediction and the target (see :meth:`DecoupledMPC.set_disturbance`).
        """
        if disturbance is None:
            self._disturbance = None
            self._x_off = np.zeros(NX)
            self._u_off = np.zeros(NU)
            return
        d = np.asarray(disturbance, float)
        if d.shape != (NX,) or not np.isfinite(d).all():
            raise ValueError(f"disturbance must be {NX} finite numbers, got {disturbance!r}")
        tgt = self.selector.select(np.zeros(4), d)
        self._disturbance, self._x_off, self._u_off = d, tgt.x, tgt.u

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
        xm, xs, us, cx, cu = self._references(t, xa, reference)
        d = self._disturbance
        N = self.horizon
        if self.mode == "paper":
            tgt = self.selector.select(xs[0, self._out_idx], d)
            xr = np.broadcast_to(tgt.x, (N + 1, NX))
            ur = np.broadcast_to(tgt.u, (N, NU))
            unr = tgt.unreachable
        else:
            xr, ur = xs, us
            unr = bool(cx.any() or cu.any())
        self.mpc._set_heading_scale(self._kappa)
        res = self.mpc._solve(xm, xr, ur, d)
        self.last_result = res
        self._info = StepInfo("ok" if res.solved else "fallback", time.perf_counter() - t0,
                              res.fallback, res.slack, res.iterations, False, unr,
                              {"qp_status": res.status, "qp_time_s": res.solve_time_s})
        return self._to_body(self._ubar + res.u0)


def from_config(options: Any, params: QuadrotorParams, dt: float) -> DecoupledMPC | CoupledMPC:
    """Build an MPC controller from a ``[controller.mpc]`` table.

    Keys: ``horizon`` (int ≥ 1, 20), ``mode`` ("preview"|"paper", "preview"), ``coupled``
    (bool, false), ``terminal`` ("none"|"cost"|"set", "cost"), ``q_scale`` (Q = q_scale·I,
    1), ``r_scale`` (R = r_scale·I, 1), ``constraints`` ("table1"|"rotor", "table1"),
    ``heading_frame`` (bool, true: tilts, rates and torques rotated by the measured yaw),
    ``offset_free`` (bool, false: wrap in :class:`~quadmpc.control.offset_free.OffsetFreeMPC`;
    then also ``observer_measurement_std``, ``observer_state_std``, ``observer_disturbance_std``).
    """
    from ..errors import ConfigError

    horizon = options.integer("horizon", 20, min=1)
    mode = options.choice("mode", ("preview", "paper"), "preview")
    coupled = options.boolean("coupled", False)
    terminal = options.choice("terminal", ("none", "cost", "set"), "cost")
    # bounded so the DARE stays well conditioned (the paper's studies use 0.001 ... 10)
    q = options.number("q_scale", 1.0, min=1e-6, max=1e6)
    r = options.number("r_scale", 1.0, min=1e-6, max=1e6)
    constraints = options.choice("constraints", ("table1", "rotor"), "table1")
    heading_frame = options.boolean("heading_frame", True)
    offset_free = options.boolean("offset_free", False)
    cls = CoupledMPC if coupled else DecoupledMPC
    try:
        ctrl = cls(params, dt, horizon, q, r, mode, terminal, constraints,
                   heading_frame=heading_frame)
        if offset_free:  # disturbance estimator in front (control/offset_free.py)
            from .offset_free import from_options

            return from_options(ctrl, options)  # type: ignore[return-value]
        return ctrl
    except ValueError as exc:
        raise ConfigError(f"{options.path}: {exc}") from exc
