"""Condensed linear MPC for any discrete system ``x⁺ = A x + B u + d`` (paper §III).

Problem solved at every step (deviation coordinates around hover, eqs 18–27)::

    min   Σ_{k=0}^{N−1} (x_k − x_ref,k)ᵀQ(x_k − x_ref,k) + (u_k − u_ref,k)ᵀR(u_k − u_ref,k)
          + (x_N − x_ref,N)ᵀ P (x_N − x_ref,N)                       (terminal "cost"/"set")
          + Σ_{k=1}^{N} (ρ s_k + ½ ε s_k²)                            (soft state constraints)
    s.t.  x_{k+1} = A x_k + B u_k + d,   lower_u ≤ u_k ≤ upper_u  (hard),
          lower_x − s_k ≤ x_k ≤ upper_x + s_k,  s_k ≥ 0  (soft),
          A_f (x_N − x_ref,N) ≤ b_f + s_N                 (terminal "set" only)

Per step, in this order (each later stage only if the earlier one gave no usable answer):

1. **unconstrained optimum** ``U* = −H⁻¹ f`` (default backend only): if it satisfies every
   bound and row, it *is* the optimum of the strictly convex QP, so no solver is called;
2. the **hard** QP (state bounds hard, ``z = U``): identical to the soft optimum whenever it
   is feasible, since the slack penalty is exact (``ρ`` above the multipliers met);
3. the **soft** QP (always feasible);
4. the **shifted previous plan** (while one is left), then the **saturated LQR law**.

A solver answer is used only if the solver says solved, it is finite and satisfies the bounds
and rows to ``check_tol`` (one fused check). See :mod:`.condense` for the affine maps.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.control.base import FALLBACK_NONE, StepInfo
from quadmpc.control.lqr import dlqr, validate_weights
from quadmpc.control.mpc.backend_call import (
    SolutionCheck,
    call_backend,
    restart_backend,
    scaled_backends,
)
from quadmpc.control.mpc.bounds import QPBounds
from quadmpc.control.mpc.condense import condense
from quadmpc.control.mpc.fallback import KeptPlan
from quadmpc.control.mpc.heading import scale_boxes
from quadmpc.control.mpc.outcome import accepted_plan, fallback_record, predict
from quadmpc.control.mpc.result import objective
from quadmpc.control.mpc.unconstrained import UnconstrainedCheck
from quadmpc.control.mpc.validate import (
    check_box,
    check_options,
    check_p,
    check_terminal_set,
    check_xr_ur,
)
from quadmpc.control.qp import QPSolver, ScaledQP, make_solver
from quadmpc.control.weights import scaled_dlqr
from quadmpc.defaults import check_horizon
from quadmpc.linear.lti import Scaling, check_ab

__all__ = ["LinearMPC", "Terminal"]


Array = NDArray[np.float64]
Terminal = Literal["none", "cost", "set"]
Hard = tuple[Array, str, int]
NAN = float("nan")


class LinearMPC:
    """Condensed linear MPC, built once; per step only affine maps of the data are evaluated.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
        Discrete model (deviation coordinates).
    horizon : int
        ``N ≥ 1``.
    Q : array_like
        State weight: scalar, (n,) diagonal or (n, n); symmetric PSD.
    R : array_like
        Input weight: scalar, (m,) or (m, m); symmetric PD.
    state_box : Box, dim n
        Soft state bounds (``±inf`` allowed). Must contain 0.
    input_box : Box, dim m
        Hard input bounds. Must contain 0.
    terminal : {"none", "cost", "set"}
    terminal_set : Polyhedron, dim n, optional
        ``{e : A_f e ≤ b_f}`` on ``e = x_N − x_ref,N`` (required for ``"set"``).
    solver : QPSolver, factory or "daqp", optional
        QP backend (default :class:`~quadmpc.control.qp.DAQPSolver`).
    P : array_like, shape (n, n), optional
        Terminal weight overriding the DARE solution (symmetric positive definite).
    soft_penalty : float
        Linear slack weight ``ρ`` per stage.
    soft_quadratic : float
        Quadratic slack weight ``ε`` (> 0).
    check_tol : float
        Tolerance of the solution check.
    hard_first : bool
        Try the hard QP before the soft one (needs a backend per QP: off when ``solver`` is
        a ready instance).
    unconstrained_first : bool, optional
        Use the unconstrained optimum when it is feasible (default: only with the default
        backend, so that an injected backend is always called).
    scaling : Scaling, bool or None
        Solve the problem in scaled units: the DARE of the terminal cost and the LQR gain
        (:func:`~quadmpc.control.weights.scaled_dlqr`) and both QPs (inputs in units of
        ``s_u``, state rows in units of ``s_x``: :class:`~quadmpc.control.qp.ScaledQP`),
        every answer mapped back to the original units. A :class:`~quadmpc.linear.lti.Scaling`,
        or True for the box half-widths as units (1 where unbounded). None/False: unscaled.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        LQR gain, ``u = K x``.
    P : ndarray, shape (n, n)
        Terminal weight.
    """

    _uc: UnconstrainedCheck

    def __init__(self, A: ArrayLike, B: ArrayLike, horizon: int, Q: ArrayLike, R: ArrayLike,
                 state_box: Box, input_box: Box, terminal: Terminal = "cost",
                 terminal_set: Polyhedron | None = None, solver: object | None = None,
                 P: ArrayLike | None = None, soft_penalty: float = 1e5,
                 soft_quadratic: float = 1.0, check_tol: float = 1e-6,
                 hard_first: bool = True, unconstrained_first: bool | None = None,
                 scaling: Scaling | bool | None = None) -> None:
        A, B = check_ab(A, B)
        n, m = A.shape[0], B.shape[1]
        N = check_horizon(horizon)
        check_options(terminal, soft_penalty, soft_quadratic)
        self.n, self.m, self.N = n, m, N
        self.A, self.B = A, B
        self.Q, self.R = validate_weights(Q, R, n, m)
        if scaling is True:  # units of the box half-widths (1 where unbounded)
            scaling = Scaling.from_bounds(
                np.maximum(np.abs(state_box.lower), np.abs(state_box.upper)),
                np.maximum(np.abs(input_box.lower), np.abs(input_box.upper)))
        if isinstance(scaling, Scaling):
            self.K, P_dare = scaled_dlqr(A, B, self.Q, self.R, scaling)
        elif scaling is None or scaling is False:
            self.K, P_dare = dlqr(A, B, self.Q, self.R)
        else:
            raise ValueError(f"scaling must be a Scaling, True, False or None, got {scaling!r}")
        self.scaling = scaling or None
        self.P = P_dare if P is None else check_p(P, n)
        self.terminal: Terminal = terminal
        self.state_box = check_box(state_box, n, "state_box")
        self.input_box = check_box(input_box, m, "input_box")
        check_terminal_set(terminal, terminal_set, n)
        self.terminal_set = terminal_set
        self.soft_penalty = float(soft_penalty)
        self.soft_quadratic = float(soft_quadratic)
        self.check_tol = float(check_tol)
        ts = terminal_set if terminal == "set" else None
        c = condense(A, B, N, self.Q, self.R, np.zeros((n, n)) if terminal == "none"
                     else self.P, self.state_box, self.input_box, ts, self.soft_quadratic)
        self.cd = c
        self._nU = N * m
        self.n_rows = c.A_soft.shape[0]
        self.n_soft = c.n_soft
        self.n_vars = self._nU + self.n_soft
        self.kappa = (1.0, 1.0)
        self._init_bounds()
        instance = (solver is not None and not isinstance(solver, (str, type))
                    and hasattr(solver, "setup") and hasattr(solver, "solve"))
        default = solver is None or (isinstance(solver, str) and solver == "daqp")
        self.hard_first = bool(hard_first) and not instance and self.n_rows > 0
        self.unconstrained_first = default if unconstrained_first is None else bool(
            unconstrained_first)
        self.solver: QPSolver = make_solver(solver)
        self.hard_solver: QPSolver | None = make_solver(solver) if self.hard_first else None
        self.z_scale = np.ones(self.n_vars)
        """``z = z_scale · z̃``: the soft QP's variables in the backend's units (ones when
        unscaled; the hard QP's are its first ``N m``)."""
        if self.scaling is not None:  # both QPs in the units of the scaling
            self.solver, self.hard_solver, self.cd.neg_Hinv = scaled_backends(
                self.cd, self.scaling, N, self.solver, self.hard_solver)
            self.z_scale[:self._nU] = np.tile(self.scaling.input, N)
        self.reset()

    # ------------------------------------------------------------------ boxes
    def set_heading_masks(self, state_mask: ArrayLike, input_mask: ArrayLike) -> None:
        """Which state (n,) and input (m,) coordinates a heading rotation scales (see
        :meth:`set_box_scale`)."""
        sm = np.asarray(state_mask, dtype=bool).reshape(self.n)
        um = np.asarray(input_mask, dtype=bool).reshape(self.m)
        b = self._b
        self.set_box_scale((1.0, 1.0))
        b.sync(self.kappa)
        b.set_masks(sm, um)
        old = self._uc
        self._uc = UnconstrainedCheck(self.cd, self.input_box, self.N,
                                      b.hsel if b.masks else None, b.hu if b.masks else None)
        self._uc.prepare(like=old)

    @property
    def heading_masks(self) -> tuple[NDArray[np.bool_], NDArray[np.bool_]] | None:
        """``(state_mask (n,), input_mask (m,))`` of the rotated coordinates, or None."""
        return self._b.masks

    def boxes(self, kappa: tuple[float, float] | None = None
              ) -> tuple[Array, Array, Array, Array]:
        """``(x_lo, x_hi, u_lo, u_hi)`` solved with at box scale ``kappa`` (default: the
        current one); copies."""
        k = self.kappa if kappa is None else kappa
        sb, ib, masks = self.state_box, self.input_box, self._b.masks
        if masks is None:
            return sb.lower.copy(), sb.upper.copy(), ib.lower.copy(), ib.upper.copy()
        return scale_boxes(sb.lower, sb.upper, ib.lower, ib.upper, *masks, k)

    def set_box_scale(self, kappa: tuple[float, float]) -> None:
        """Scale the boxes of the rotated coordinates by ``kappa = (κ_x, κ_u)`` (exactly
        the nominal boxes at ``(1, 1)``)."""
        if kappa == self.kappa:
            return
        self.kappa = kappa
        if self._b.masks is not None:  # applied when a QP needs the bounds (QPBounds.sync)
            self._b.stale = True

    def _init_bounds(self) -> None:
        c = self.cd
        self._b = b = QPBounds(c, self.input_box, self.N, self.n, self.m, self.n_rows,
                               self.soft_penalty)
        self._hb, self._x_hi_sel, self._x_lo_sel = b.hb, b.x_hi_sel, b.x_lo_sel
        self._fb = np.zeros(self._nU)  # linear-term buffers
        self._fb2 = np.zeros(self._nU)
        self._fsb = np.zeros(c.G_sel.shape[0])
        self._neg_H = -c.H_u
        self._have_opt = False  # the unconstrained check's U* is this step's (_step_f)
        self._uc = UnconstrainedCheck(c, self.input_box, self.N)
        self._hard_check = SolutionCheck(c.A_hard)  # the answers' checks
        self._soft_check = SolutionCheck(c.A_soft)

    def reset(self) -> None:
        """Forget the previous plan and the solvers' warm starts."""
        self.kept = KeptPlan()
        """The last accepted plan, for the shifted-plan fallback."""
        self.soft_last = False
        """The last step's answer needed slack: this step skips the hard QP (it would most
        likely be infeasible again; the soft QP's optimum is the hard one's when it is not)."""
        c, b = self.cd, self._b
        b.sync(self.kappa)
        # the condensed matrices never change after the build: a backend that can restart
        # with its last H and A does so (a repeated setup would compare them first)
        if not restart_backend(self.solver, c.H_soft, b.f, c.A_soft, b.upper, b.lower):
            self.solver.setup(c.H_soft, b.f.copy(), c.A_soft, b.upper.copy(), b.lower.copy())
        if self.hard_solver is not None and not restart_backend(
                self.hard_solver, c.H_u, np.zeros(self._nU), c.A_hard, self._hb[0],
                self._hb[1]):
            self.hard_solver.setup(c.H_u, np.zeros(self._nU), c.A_hard, self._hb[0].copy(),
                                   self._hb[1].copy())

    # ------------------------------------------------------------------ affine maps
    def linear_term(self, x0: Array, xr: Array, ur: Array, d: Array | None) -> Array:
        """``f`` (N m,) for ``x0`` (n,), targets ``xr`` (N+1, n) or constant (n,), ``ur``
        (N, m) or (m,), disturbance ``d`` (n,) or None (a new array)."""
        return self._linear_term(x0, xr, ur, d).copy()

    def _linear_term(self, x0: Array, xr: Array, ur: Array, d: Array | None) -> Array:
        """:meth:`linear_term` in a buffer (valid until the next call)."""
        c = self.cd
        f, g = self._fb, self._fb2
        c.F_x.dot(x0, out=f)
        if xr.ndim == 2:
            c.F_xr.dot(xr[1:].reshape(-1), out=g)
        else:
            c.F_xc.dot(xr, out=g)
        f += g
        if ur.ndim == 2:
            c.F_ur.dot(ur.reshape(-1), out=g)
        else:
            c.F_uc.dot(ur, out=g)
        f += g
        if d is not None:
            c.F_d.dot(d, out=g)
            f += g
        return f

    def _step_f(self, x0: Array, xr: Array, ur: Array, d: Array | None) -> Array:
        """This step's linear term in a buffer: ``−H U*`` when :meth:`hard_solve` has just
        computed the unconstrained optimum ``U* = −H⁻¹ f`` (one product instead of the four
        maps; equal to rounding), else :meth:`_linear_term`."""
        if self._have_opt:
            return self._neg_H.dot(self._uc.last_optimum, out=self._fb)
        return self._linear_term(x0, xr, ur, d)

    def _free_sel(self, x0: Array, d: Array | None) -> Array:
        fs = self._fsb
        self.cd.Phi_sel.dot(x0, out=fs)
        if d is not None:
            fs += self.cd.Lam_sel.dot(d)
        return fs

    def _term_hi(self, x0: Array, xr: Array, d: Array | None) -> Array:
        c, n = self.cd, self.n
        assert c.term_F is not None and c.term_f is not None
        free_N = c.Phi[-n:].dot(x0)
        if d is not None:
            free_N += c.Lam[-n:].dot(d)
        x_N = xr[-1] if xr.ndim == 2 else xr
        out: Array = c.term_f + c.term_F.dot(x_N - free_N)
        return out

    def hard_solve(self, x0: Array, xr: Array, ur: Array, d: Array | None,
                   packed: Array | None = None, qp: bool = True) -> Hard | None:
        """The unconstrained optimum if feasible, else the hard QP; ``(U flat (N m,),
        status, iterations)`` if usable, else None. Touches neither plan nor fallbacks.
        ``packed`` (N+1, n+m), optional: the common array of ``xr`` and ``ur``; ``qp``
        False: the unconstrained optimum only."""
        c, nU = self.cd, self._nU
        term = self._term_hi(x0, xr, d) if c.term_F is not None else None
        self._have_opt = False
        if self.unconstrained_first:
            z = self._uc.step_optimum(x0, xr, ur, d, packed, term, self.kappa)
            if z is not None:
                return z, "unconstrained", 0
            self._have_opt = True
        if self.hard_solver is None or not qp:
            return None
        f = self._step_f(x0, xr, ur, d).copy()
        fs = self._free_sel(x0, d)
        b = self._b
        if b.stale:
            b.sync(self.kappa)
        up, lo = self._hb[0], self._hb[1]
        b.hard_vectors(fs, term, up, lo)
        status, ok, it, z = call_backend(self.hard_solver, f, up, lo, nU)
        if ok and self._hard_check(z, up, lo, self.check_tol):
            return z, status, it
        return None

    def _soft_vectors(self, f_u: Array, x0: Array, xr: Array, d: Array | None
                      ) -> tuple[Array, Array, Array]:
        term = self._term_hi(x0, xr, d) if self.cd.term_F is not None else None
        return self._b.soft_vectors(self.kappa, f_u, self._free_sel(x0, d), term)

    # ------------------------------------------------------------------ public solves
    def qp_data(self, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
                disturbance: ArrayLike | None = None, soft: bool = True,
                as_solved: bool = False) -> tuple[Array, Array, Array, Array, Array]:
        """The condensed QP ``(H, f, A, upper, lower)`` for these data, in daqp's form
        (copies; simple bounds first). ``soft``: the soft QP (``z = [U, s]``) or the hard
        one (``z = U``). ``as_solved``: in the units the backend solves it (with
        ``scaling``: ``z = z_scale · z̃``, see :class:`~quadmpc.control.qp.ScaledQP`)."""
        x0a, xr, ur, d = check_xr_ur(self, x0, x_ref, u_ref, disturbance)
        f = self.linear_term(x0a, xr, ur, d)
        c, b = self.cd, self._b
        b.sync(self.kappa)
        if soft:
            fv, up, lo = self._soft_vectors(f, x0a, xr, d)
            data = (c.H_soft.copy(), fv.copy(), c.A_soft.copy(), up.copy(), lo.copy())
        else:
            up, lo = b.hb[0].copy(), b.hb[1].copy()
            term = self._term_hi(x0a, xr, d) if c.term_F is not None else None
            b.hard_vectors(self._free_sel(x0a, d), term, up, lo)
            data = (c.H_u.copy(), f, c.A_hard.copy(), up, lo)
        slv = self.solver if soft else self.hard_solver
        return slv.scaled(*data) if as_solved and isinstance(slv, ScaledQP) else data

    def solve(self, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
              disturbance: ArrayLike | None = None) -> StepInfo:
        """Solve from ``x0`` (n,) for targets ``x_ref`` ((n,) or (N+1, n)), ``u_ref`` ((m,)
        or (N, m)) and disturbance ``d`` (n,) in ``x⁺ = A x + B u + d``: the step's record
        (``command`` the first move (m,), ``u_plan``, ``x_plan``, ``cost``, the solver's
        ``status``, ``qp_time_s``, ``slack``, ``iterations``, ``fallback``)."""
        return self.solve_checked(*check_xr_ur(self, x0, x_ref, u_ref, disturbance))

    def solve_checked(self, x0: Array, xr: Array, ur: Array, d: Array | None) -> StepInfo:
        """:meth:`solve` on validated arrays (targets constant (n,)/(m,) or per stage)."""
        return self.solve_step(x0, xr, ur, d)

    def solve_step(self, x0: Array, xr: Array, ur: Array, d: Array | None,
                   packed: Array | None = None) -> StepInfo:
        """The lean solve of a step (validated arrays; ``packed``: as :meth:`hard_solve`):
        the accepted ``z`` is kept as the plan; the record's plan (``u_plan``, ``x_plan``,
        ``cost``) is built when first read, except for a fallback's (built now).
        ``step_time_s`` is the solve's time; ``qp_time_s`` the same, NaN when the
        unconstrained optimum was accepted (no solver call)."""
        nU = self._nU
        t0 = time.perf_counter()
        soft_last, self.soft_last = self.soft_last, False
        self._have_opt = False  # set by hard_solve when it computes U*
        got = self.hard_solve(x0, xr, ur, d, packed, not soft_last) if (
            self.hard_first or self.unconstrained_first) else None
        if got is not None:
            z, status, it = got
            self.kept.keep(z.reshape(self.N, self.m))
            dt = time.perf_counter() - t0
            unc = status == "unconstrained"
            return StepInfo(status, dt, FALLBACK_NONE, 0.0, it, False, False, None,
                            NAN if unc else dt, command=z[:self.m].copy(), unconstrained=unc,
                            lazy=lambda rec: accepted_plan(self, x0, xr, ur, d, z, rec))
        f, up, lo = self._soft_vectors(self._step_f(x0, xr, ur, d), x0, xr, d)
        status, ok, it, z = call_backend(self.solver, f, up, lo, self.n_vars)
        if ok and self._soft_check(z, up, lo, self.check_tol):
            s = z[nU:]
            slack = max(float(s[s.argmax()]), 0.0) if s.size else 0.0  # (= s.max(), cheaper)
            self.soft_last = slack > 0.0
            self.kept.keep(z[:nU].reshape(self.N, self.m))
            dt = time.perf_counter() - t0
            return StepInfo(status, dt, FALLBACK_NONE, slack, it, False, False, None, dt,
                            command=z[:self.m].copy(),
                            lazy=lambda rec: accepted_plan(self, x0, xr, ur, d, z, rec))
        if ok:
            status = "not_finite" if not np.isfinite(z).all() else f"{status}_rejected"
        return fallback_record(self, x0, xr, ur, d, status, t0, it)

    def prepare(self, layouts: tuple[str, ...]) -> None:
        """Build the unconstrained check's maps for these ``LAYOUTS`` now, not at a step.

        Without terminal rows, the hard answer's check then reads ``Γ_sel`` from the
        unconstrained check's row matrix (the same numbers; a step that reaches the QP reads
        one matrix fewer)."""
        self._uc.prepare(layouts)
        if layouts and self.cd.A_hard.shape[0] == self.cd.G_sel.shape[0]:
            self._hard_check = SolutionCheck(self._uc.rows()[:, :self._nU])

    def keep_plan(self, U: Array) -> None:
        """Adopt ``U`` (N, m) as the plan the shifted-plan fallback continues from."""
        self.kept.keep(U)

    def rollout(self, x0: ArrayLike, U: ArrayLike, disturbance: ArrayLike | None = None
                ) -> Array:
        """Predicted states (N + 1, n) of the model under the input plan ``U`` (N, m)."""
        return predict(self.cd, self.N, self.n, x0, U, disturbance)

    def cost(self, X: Array, U: Array, xr: Array, ur: Array, s: Array) -> float:
        """The objective of states ``X``, inputs ``U`` and slacks ``s`` for these targets."""
        return objective(X, U, xr, ur, s, self.Q, self.R,
                         None if self.terminal == "none" else self.P, self.soft_penalty,
                         self.soft_quadratic)
