"""The stability certificate of paper §IV, computed and checked rather than asserted.

For each decoupled subsystem (``x``, ``y``, ``z``, ``yaw``) with the MPC's weights and
constraints this module computes

1. controllability: the rank of ``[B, AB, …, A^{n−1}B]`` and the PBH test
   (``rank [A − λI, B] = n`` for every eigenvalue λ), also for the full 12-state model;
2. the LQR ingredients ``K``, ``P`` (DARE) with the Lyapunov identity
   ``P = A_KᵀPA_K + Q + KᵀRK`` checked numerically;
3. the terminal set ``X_f`` (maximal positively invariant set under ``u = K x``,
   :func:`quadmpc.sets.terminal_set`) with ``X_f ⊆ X`` and ``K X_f ⊆ U`` checked by LPs;
4. the region of attraction ``X_N``: exact for the 2-state subsystems (backward reachable
   sets, cross-checked against a direct projection of the horizon polytope), and for the
   4-state subsystems its exact bounding box, exact 2-D slices and a volume estimate from
   sampled LP feasibility with a Clopper–Pearson confidence interval;
5. Rawlings–Mayne assumptions 2.2, 2.3, 2.23(a) (at the vertices of ``X_f``, on a dense
   sample and by the matrix inequality) and 2.23(b) (``λ_min(Q)``, ``λ_max(P)``), and a
   closed-loop check: from sampled states of ``X_N`` the MPC with terminal set, on the linear
   plant, stays feasible and its optimal cost decreases every step.

Costs follow paper eq. 34 without the ½: ``ℓ(x, u) = xᵀQx + uᵀRu``, ``V_f(x) = xᵀPx``
(a common factor changes no check). All sets are in deviation coordinates around hover.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from ..constraints import Box, Polyhedron, rotor_input_box, table_i_input_box, table_i_state_box
from ..control.lqr import dlqr
from ..linear import SUBSYSTEM_NAMES, Subsystem, full_discrete, linearize, subsystems
from ..params import QuadrotorParams
from ..sets import (
    InvariantSetResult,
    backward_reachable_sets,
    chebyshev_ball,
    horizon_polytope,
    polygon_vertices,
    project_2d,
    remove_redundant,
    slice_polytope,
    support,
    terminal_set,
    vertices,
)

__all__ = [
    "CONSTRAINT_CHOICES",
    "STAGES",
    "LQRIngredients",
    "SubsystemCertificate",
    "certify",
    "certify_subsystem",
    "check_assumption_22",
    "check_assumption_23",
    "check_assumption_223a",
    "check_assumption_223b",
    "closed_loop_check",
    "controllability",
    "feasible_states",
    "lqr_ingredients",
    "subsystem_boxes",
]

Array = NDArray[np.float64]

CONSTRAINT_CHOICES: tuple[str, ...] = ("table1", "rotor")
"""Input-constraint choices: the paper's Table I box, or the rotor-derived box."""

STAGES: tuple[str, ...] = ("controllability and LQR", "terminal set X_f",
                           "region of attraction X_N", "assumptions", "closed loop")
"""The stages of one subsystem's certificate, in order (see ``certify(stage=...)``)."""

SLICES_4D: tuple[tuple[int, int], ...] = ((0, 1), (2, 3), (0, 3))
"""2-D slices of the 4-state sets, as pairs of subsystem state indices (others fixed at 0):
(angle, rate), (velocity, position), (angle, position)."""


# --------------------------------------------------------------------------- ingredients


def controllability(A: ArrayLike, B: ArrayLike, tol: float = 1e-9) -> dict[str, Any]:
    """Kalman rank and PBH test of ``(A, B)``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    tol : float
        Rank tolerance on singular values relative to the largest one.

    Returns
    -------
    dict
        ``rank`` of ``[B, AB, …, A^{n−1}B]``, ``n``, ``controllable`` (rank = n),
        ``pbh_min_sigma`` (smallest over eigenvalues λ of the n-th singular value of
        ``[A − λI, B]``), ``pbh_controllable`` and ``stabilizable`` (PBH on ``|λ| ≥ 1``),
        and the eigenvalue moduli.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    W = np.hstack(blocks)
    s = np.linalg.svd(W, compute_uv=False)
    rank = int(np.sum(s > tol * max(1.0, s[0])))
    eig = np.linalg.eigvals(A)
    sig = []
    for lam in eig:
        M = np.hstack([A - lam * np.eye(n), B.astype(complex)])
        sig.append(float(np.linalg.svd(M, compute_uv=False)[n - 1]))
    sig_arr = np.asarray(sig)
    unstable = np.abs(eig) >= 1.0 - 1e-12
    pbh_tol = 1e-9
    return {
        "n": n,
        "rank": rank,
        "controllable": rank == n,
        "pbh_min_sigma": float(sig_arr.min()),
        "pbh_controllable": bool(np.all(sig_arr > pbh_tol)),
        "stabilizable": bool(np.all(sig_arr[unstable] > pbh_tol)) if np.any(unstable) else True,
        "eigenvalue_moduli": sorted(float(v) for v in np.abs(eig)),
    }


@dataclass(frozen=True)
class LQRIngredients:
    """LQR gain, DARE solution and the Lyapunov identity residual of one subsystem.

    Attributes
    ----------
    K : ndarray, shape (m, n)
        ``u = K x``.
    P : ndarray, shape (n, n)
    A_K : ndarray, shape (n, n)
        ``A + B K``.
    spectral_radius : float
        Of ``A_K``.
    lyapunov_residual : float
        ``‖A_KᵀPA_K + Q + KᵀRK − P‖_max / ‖P‖_max``.
    """

    K: Array
    P: Array
    A_K: Array
    spectral_radius: float
    lyapunov_residual: float


def lqr_ingredients(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> LQRIngredients:
    """DARE/LQR with the Lyapunov identity checked (raises if ``(A, B)`` is not stabilizable)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    Q = np.asarray(Q, float)
    R = np.asarray(R, float)
    K, P = dlqr(A, B, Q, R)
    A_K = A + B @ K
    resid = A_K.T @ P @ A_K + Q + K.T @ R @ K - P
    rel = float(np.abs(resid).max() / max(1.0, np.abs(P).max()))
    rho = float(np.max(np.abs(np.linalg.eigvals(A_K))))
    return LQRIngredients(K, P, A_K, rho, rel)


def subsystem_boxes(sub: Subsystem, params: QuadrotorParams | None = None,
                    constraints: str = "table1") -> tuple[Box, Box]:
    """State box (Table I) and input box (``"table1"`` or ``"rotor"``) of one subsystem."""
    if constraints not in CONSTRAINT_CHOICES:
        raise ValueError(f"constraints must be one of {CONSTRAINT_CHOICES}, got {constraints!r}")
    X = table_i_state_box().select(sub.state_indices)
    full_u = table_i_input_box() if constraints == "table1" else rotor_input_box(params)
    return X, full_u.select([sub.input_index])


# --------------------------------------------------------------------------- X_N


def feasible_states(H: Polyhedron, n: int, x0: ArrayLike, margin: float = 0.0) -> NDArray[np.bool_]:
    """Whether each ``x0`` lies in the projection of the horizon polytope (one LP each).

    Parameters
    ----------
    H : Polyhedron
        :func:`quadmpc.sets.horizon_polytope` in ``(x₀, u)``.
    n : int
        State dimension (the first ``n`` coordinates of ``H``).
    x0 : array_like, shape (k, n)
    margin : float
        Tighten every row by this amount (a positive margin certifies robust membership).

    Returns
    -------
    ndarray of bool, shape (k,)
    """
    pts = np.atleast_2d(np.asarray(x0, float))
    Fx, Fu = H.F[:, :n], H.F[:, n:]
    d = Fu.shape[1]
    out = np.zeros(pts.shape[0], bool)
    for k, x in enumerate(pts):
        res = scipy.optimize.linprog(np.zeros(d), A_ub=Fu, b_ub=H.f - Fx @ x - margin,
                                     bounds=[(None, None)] * d, method="highs")
        out[k] = res.status == 0
    return out


def _bounding_box(H: Polyhedron, n: int) -> tuple[Array, Array]:
    lo, hi = np.empty(n), np.empty(n)
    for i in range(n):
        c = np.zeros(H.dim)
        c[i] = 1.0
        hi[i] = support(H, c)
        lo[i] = -support(H, -c)
    return lo, hi


def _clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    import scipy.stats

    a = 1.0 - level
    lo = 0.0 if k == 0 else float(scipy.stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(scipy.stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def _poly_json(P: Polyhedron) -> dict[str, Any]:
    return {"A": P.F.tolist(), "b": P.f.tolist(), "facets": int(P.F.shape[0])}


# --------------------------------------------------------------------------- assumptions


def _sample_in(P: Polyhedron, count: int, rng: np.random.Generator,
               max_draws: int = 200_000) -> Array:
    """Uniform samples of a bounded polytope by rejection from its bounding box."""
    lo, hi = _bounding_box(P, P.dim)
    out: list[Array] = []
    drawn = 0
    while sum(len(o) for o in out) < count and drawn < max_draws:
        cand = rng.uniform(lo, hi, size=(max(4 * count, 256), P.dim))
        drawn += cand.shape[0]
        out.append(cand[P.contains(cand)])
    pts = np.vstack(out) if out else np.zeros((0, P.dim))
    return pts[:count]


def check_assumption_223a(ing: LQRIngredients, Q: Array, R: Array, Xf: Polyhedron, U: Box,
                pts: Array, verts: Array) -> dict[str, Any]:
    """Assumption 2.23(a): ``V_f(A_K x) − V_f(x) ≤ −ℓ(x, K x)`` and invariance on ``X_f``.

    Checked by the matrix inequality ``A_KᵀPA_K − P + Q + KᵀRK ⪯ 0``, at the vertices
    ``verts`` (k, n) and on the sample ``pts`` (s, n) of ``X_f``; ``A_K X_f ⊆ X_f`` and
    ``K X_f ⊆ U`` at the vertices (which implies them on all of ``X_f`` by convexity).
    """
    K, P, A_K = ing.K, ing.P, ing.A_K
    M = A_K.T @ P @ A_K - P + Q + K.T @ R @ K
    lam_M = float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())
    scale = max(1.0, float(np.abs(P).max()))

    def decrease(x: Array) -> Array:
        xp = x @ A_K.T
        u = x @ K.T
        vf = np.einsum("ij,jk,ik->i", x, P, x)
        vfp = np.einsum("ij,jk,ik->i", xp, P, xp)
        ell = np.einsum("ij,jk,ik->i", x, Q, x) + np.einsum("ij,jk,ik->i", u, R, u)
        return vfp - vf + ell  # should be <= 0

    both = np.vstack([verts, pts]) if pts.size else verts
    dec = decrease(both)
    dec_scale = np.maximum(1.0, np.einsum("ij,jk,ik->i", both, P, both))
    # invariance and input admissibility at the vertices imply them on all of X_f (convexity)
    inv_v = Xf.contains(verts @ A_K.T, tol=1e-7)
    inu_v = U.contains(verts @ K.T, tol=1e-7)
    inv_p = Xf.contains(pts @ A_K.T, tol=1e-7) if pts.size else np.ones(0, bool)
    tol = 1e-8
    passed = (lam_M <= tol * scale and bool(np.all(dec <= tol * dec_scale))
              and bool(np.all(inv_v)) and bool(np.all(inu_v)) and bool(np.all(inv_p)))
    return {
        "passed": bool(passed),
        "matrix_inequality_max_eig": lam_M,
        "matrix_inequality_tol": tol * scale,
        "vertices_checked": int(verts.shape[0]),
        "samples_checked": int(pts.shape[0]),
        "max_decrease_residual": float(dec.max()),
        "max_relative_decrease_residual": float((dec / dec_scale).max()),
        "A_K_vertices_in_Xf": int(inv_v.sum()),
        "K_vertices_in_U": int(inu_v.sum()),
        "A_K_samples_in_Xf": int(inv_p.sum()),
        "statement": "V_f(A_K x) - V_f(x) <= -l(x, Kx) on X_f, A_K X_f in X_f, K X_f in U",
    }


def check_assumption_223b(Q: Array, P: Array, K: Array, R: Array, pts: Array) -> dict[str, Any]:
    """Assumption 2.23(b): ``ℓ(x, u) ≥ λ_min(Q)|x|²`` and ``V_f(x) ≤ λ_max(P)|x|²``.

    Needs ``λ_min(Q) > 0``; both bounds are also evaluated on the points ``pts`` (s, n).
    """
    lam_q = float(np.linalg.eigvalsh(Q).min())
    lam_p = float(np.linalg.eigvalsh(P).max())
    n2 = np.sum(pts**2, axis=1)
    u = pts @ K.T
    ell = np.einsum("ij,jk,ik->i", pts, Q, pts) + np.einsum("ij,jk,ik->i", u, R, u)
    vf = np.einsum("ij,jk,ik->i", pts, P, pts)
    lower_ok = bool(np.all(ell >= lam_q * n2 - 1e-12 * (1 + n2)))
    upper_ok = bool(np.all(vf <= lam_p * n2 + 1e-12 * (1 + n2) * lam_p))
    return {
        "passed": bool(lam_q > 0 and np.isfinite(lam_p) and lower_ok and upper_ok),
        "lambda_min_Q": lam_q,
        "lambda_max_P": lam_p,
        "alpha1": f"{lam_q:.6g} |x|^2 (l(x,u) >= lambda_min(Q) |x|^2)",
        "alpha2": f"{lam_p:.6g} |x|^2 (V_f(x) <= lambda_max(P) |x|^2)",
        "samples_checked": int(pts.shape[0]),
        "lower_bound_holds_on_samples": lower_ok,
        "upper_bound_holds_on_samples": upper_ok,
    }


def check_assumption_22(A: Array, B: Array, Q: Array, R: Array, P: Array) -> dict[str, Any]:
    """Assumption 2.2: ``f(0, 0) = 0``, ``ℓ(0, 0) = 0``, ``V_f(0) = 0``, continuity."""
    n, m = B.shape
    f00 = float(np.abs(A @ np.zeros(n) + B @ np.zeros(m)).max())
    l00 = float(np.zeros(n) @ Q @ np.zeros(n) + np.zeros(m) @ R @ np.zeros(m))
    vf0 = float(np.zeros(n) @ P @ np.zeros(n))
    finite = bool(all(np.all(np.isfinite(M)) for M in (A, B, Q, R, P)))
    return {
        "passed": bool(f00 == 0.0 and l00 == 0.0 and vf0 == 0.0 and finite),
        "f_0_0": f00,
        "l_0_0": l00,
        "Vf_0": vf0,
        "continuity": "f linear, l and V_f quadratic with finite matrices" if finite
        else "non-finite matrix",
    }


def check_assumption_23(X: Box, U: Box, Xf: Polyhedron, K: Array) -> dict[str, Any]:
    """Assumption 2.3: X closed with 0, U compact with 0, ``0 ∈ X_f ⊆ X`` (and ``K X_f ⊆ U``).

    The inclusions are checked by one support LP per row of X and U (margins ≥ 0).
    """
    Xp = X.to_polyhedron()
    # X_f ⊆ X: max of each X row over X_f
    xf_margin = min(float(Xp.f[i] - support(Xf, Xp.F[i])) for i in range(Xp.F.shape[0]))
    Up = U.to_polyhedron()
    kxf_margin = min(float(Up.f[i] - support(Xf, (Up.F[i] @ K).ravel()))
                     for i in range(Up.F.shape[0]))
    x_closed = True  # finite intersection of closed half-spaces
    x_origin = bool(X.contains(np.zeros(X.dim)))
    u_bounded = bool(np.all(np.isfinite(U.lower)) and np.all(np.isfinite(U.upper)))
    u_origin = bool(U.contains(np.zeros(U.dim)))
    xf_origin = bool(Xf.contains(np.zeros(Xf.dim)))
    tol = 1e-7
    return {
        "passed": bool(x_closed and x_origin and u_bounded and u_origin and xf_origin
                       and xf_margin >= -tol and kxf_margin >= -tol),
        "X_closed": x_closed,
        "X_contains_origin": x_origin,
        "U_compact": u_bounded,
        "U_contains_origin": u_origin,
        "Xf_contains_origin": xf_origin,
        "Xf_in_X_margin": xf_margin,
        "K_Xf_in_U_margin": kxf_margin,
    }


# --------------------------------------------------------------------------- closed loop


ClosedLoopSolver = Callable[[Array], tuple[bool, float, float]]
"""``solve(x) -> (feasible, optimal cost, first input)`` of one MPC problem."""


def _default_mpc_solver(sub: Subsystem, N: int, Q: Array, R: Array, X: Box, U: Box,
                        Xf: Polyhedron) -> tuple[ClosedLoopSolver | None, str]:
    try:
        from ..control.mpc import SubsystemMPC
    except ImportError as exc:  # the MPC lives in another module of the package
        return None, f"quadmpc.control.mpc.SubsystemMPC unavailable ({exc})"
    mpc = SubsystemMPC(sub, N, Q, R, X, U, terminal="set", terminal_set=Xf)
    n = sub.system.n
    P = mpc.P

    def solve(x: Array) -> tuple[bool, float, float]:
        mpc.reset()
        sol = mpc.solve(x, np.zeros(n), np.zeros(1))
        xs, us = np.asarray(sol.x, float), np.asarray(sol.u, float)
        ok = (bool(sol.solved) and sol.fallback == "none" and float(sol.slack) <= 1e-7
              and bool(np.all(np.isfinite(xs))) and bool(np.all(np.isfinite(us))))
        # optimal cost of the plan, paper eq. 34 convention (independent of the MPC's own
        # bookkeeping): sum_{k<N} x_k'Q x_k + u_k'R u_k + x_N'P x_N
        cost = float(np.einsum("ki,ij,kj->", xs[:N], Q, xs[:N])
                     + np.einsum("ki,ij,kj->", us, R, us) + xs[N] @ P @ xs[N])
        return ok, cost, float(np.ravel(sol.u0)[0])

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


# --------------------------------------------------------------------------- certificate


@dataclass
class SubsystemCertificate:
    """Everything computed for one subsystem (sets kept as objects for plots).

    Attributes
    ----------
    name : str
    summary : dict
        JSON-serializable results (see :func:`certify`).
    terminal : InvariantSetResult
    X, U : Box
        State and input boxes.
    xn : Polyhedron or None
        Exact ``X_N`` (2-state subsystems).
    slices : list of dict
        2-D slices ``{"dims", "names", "X_f", "X_N", "X"}`` (4-state subsystems).
    samples : ndarray, shape (k, n)
        Sampled states and ``feasible`` flags (4-state subsystems).
    """

    name: str
    summary: dict[str, Any]
    terminal: InvariantSetResult
    X: Box
    U: Box
    xn: Polyhedron | None = None
    slices: list[dict[str, Any]] = field(default_factory=list)
    samples: Array = field(default_factory=lambda: np.zeros((0, 0)))
    feasible: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, bool))


def certify_subsystem(sub: Subsystem, horizon: int, Q: Array, R: Array, X: Box, U: Box,
                      quick: bool = False, rng: np.random.Generator | None = None,
                      closed_loop_solver: ClosedLoopSolver | None = None,
                      exact_4d: bool = False,
                      stage: Callable[[str], None] | None = None) -> SubsystemCertificate:
    """Compute the certificate of one discrete subsystem (see the module docstring).

    Parameters
    ----------
    sub : Subsystem
        Discrete-time subsystem.
    horizon : int
        MPC horizon N.
    Q : ndarray, shape (n, n)
    R : ndarray, shape (1, 1)
    X, U : Box
        State and input boxes of the subsystem.
    quick : bool
        Fewer samples and closed-loop runs (test-suite speed).
    rng : numpy.random.Generator, optional
        Source of all sampling (default ``default_rng(0)``).
    closed_loop_solver : callable, optional
        ``solve(x) -> (feasible, cost, u0)``; default the package's ``SubsystemMPC``.
    exact_4d : bool
        Also compute the exact ``X_N`` of a 4-state subsystem by the backward recursion with
        vertex enumeration (about 30 s per subsystem for N = 20), and compare it with the
        sampled estimate.
    stage : callable, optional
        Called with the name of each stage as it starts (one of :data:`STAGES`).

    Returns
    -------
    SubsystemCertificate
    """
    rng = rng or np.random.default_rng(0)
    say = stage or (lambda _name: None)
    A, B = sub.system.A, sub.system.B
    n = A.shape[0]
    timings: dict[str, float] = {}
    say(STAGES[0])
    t0 = time.perf_counter()
    ctrb = controllability(A, B)
    ing = lqr_ingredients(A, B, Q, R)
    timings["lqr_s"] = time.perf_counter() - t0

    say(STAGES[1])
    t0 = time.perf_counter()
    term = terminal_set(A, B, ing.K, X, U)
    Xf = term.polyhedron
    centre, radius = chebyshev_ball(Xf)
    verts = vertices(Xf)
    timings["terminal_set_s"] = time.perf_counter() - t0

    # ---- X_N
    say(STAGES[2])
    t0 = time.perf_counter()
    H = horizon_polytope(A, B, X, U, Xf, horizon)
    lo, hi = _bounding_box(H, n)
    xn_info: dict[str, Any] = {"horizon": int(horizon),
                               "bounding_box": {"lower": lo.tolist(), "upper": hi.tolist()}}
    xn_poly: Polyhedron | None = None
    slices: list[dict[str, Any]] = []
    samples = np.zeros((0, n))
    feas = np.zeros(0, bool)
    names = sub.system.state_names
    if n == 2:
        direct = project_2d(H, (0, 1))
        v_dir = polygon_vertices(direct)
        if quick:
            xn_poly, v_rec = direct, v_dir
            method = ("exact: 2-D projection of the horizon polytope in (x0, u_0..u_{N-1}) by "
                      "support LPs (quick mode: the backward recursion is skipped)")
            extra: dict[str, Any] = {}
        else:
            ks = backward_reachable_sets(A, B, X, U, Xf, horizon)
            xn_poly = ks[-1]
            v_rec = polygon_vertices(xn_poly)
            method = ("exact: backward reachable sets K_{j+1} = Pre(K_j) ∩ X from K_0 = X_f "
                      "(2-D projections by support LPs), cross-checked against the direct "
                      "2-D projection of the horizon polytope")
            extra = {"cross_check_max_distance":
                     _hausdorff_vertices(v_rec, v_dir, xn_poly, direct),
                     "facets_per_step": [int(k.F.shape[0]) for k in ks]}
        xn_info.update({
            "method": method,
            "X_N": _poly_json(xn_poly),
            "vertices": v_rec.tolist(),
            "area": _polygon_area(v_rec),
            "area_X": float(np.prod(X.upper - X.lower)),
            "area_Xf": _polygon_area(polygon_vertices(Xf)),
            **extra,
        })
        starts_pool = _sample_in(xn_poly, 50 if quick else 400, rng)
    else:
        count = 100 if quick else 2000
        samples = rng.uniform(lo, hi, size=(count, n))
        feas = feasible_states(H, n, samples)
        k = int(feas.sum())
        p_lo, p_hi = _clopper_pearson(k, count)
        vol_box = float(np.prod(hi - lo))
        vol_X = float(np.prod(X.upper - X.lower))
        inner = _hull_volume(samples[feas])
        for (i, j) in SLICES_4D if not quick else SLICES_4D[:1]:
            fixed = {c: 0.0 for c in range(n) if c not in (i, j)}
            Hs, _ = slice_polytope(H, fixed)
            # the free state coordinates of the slice come first (i < j < n <= inputs)
            xs = project_2d(Hs, (0, 1))
            xf_s = remove_redundant(slice_polytope(Xf, fixed)[0])
            slices.append({"dims": (i, j), "names": (names[i], names[j]),
                           "X_N": xs, "X_f": xf_s, "X": X.select([i, j])})
        xn_info.update({
            "method": "estimate: uniform samples in the exact bounding box of X_N (2n LPs on "
                      "the horizon polytope), one feasibility LP each; 95% Clopper-Pearson "
                      "interval on the feasible fraction; inner bound = convex hull of "
                      "feasible samples (X_N is convex); plus exact 2-D slices (other states "
                      "0) by support-LP projection",
            "samples": count,
            "feasible": k,
            "fraction_of_bounding_box": k / count,
            "fraction_ci95": [p_lo, p_hi],
            "volume_estimate": vol_box * k / count,
            "volume_ci95": [vol_box * p_lo, vol_box * p_hi],
            "volume_inner_bound_hull": inner,
            "volume_bounding_box": vol_box,
            "volume_X": vol_X,
            "volume_Xf_estimate": _mc_volume(Xf, lo, hi, rng, 20000 if not quick else 4000),
            "slices": [{"states": list(s["names"]), "fixed_zero": [names[c] for c in range(n)
                        if c not in s["dims"]], "X_N": _poly_json(s["X_N"]),
                        "X_N_vertices": polygon_vertices(s["X_N"]).tolist(),
                        "X_f": _poly_json(s["X_f"])} for s in slices],
        })
        starts_pool = samples[feas]
        if exact_4d:
            t1 = time.perf_counter()
            ks = backward_reachable_sets(A, B, X, U, Xf, horizon)
            xn_exact = ks[-1]
            v_ex = vertices(xn_exact)
            vol_ex = _hull_volume(v_ex)
            member = xn_exact.contains(samples, tol=1e-9)
            xn_info["exact"] = {
                "method": "backward reachable sets K_{j+1} = Pre(K_j) ∩ X, each Pre by "
                          "vertex enumeration of the lifted 5-D polytope (qhull) and the "
                          "convex hull of the projected vertices",
                "X_N": _poly_json(xn_exact),
                "vertices": int(v_ex.shape[0]),
                "volume": vol_ex,
                "facets_per_step": [int(k.F.shape[0]) for k in ks],
                "samples_disagreeing_with_lp": int(np.sum(member != feas)),
                "volume_in_sample_ci95": bool(xn_info["volume_ci95"][0] <= vol_ex
                                              <= xn_info["volume_ci95"][1]),
                "time_s": time.perf_counter() - t1,
            }
    timings["region_of_attraction_s"] = time.perf_counter() - t0

    # ---- assumptions
    say(STAGES[3])
    t0 = time.perf_counter()
    pts = _sample_in(Xf, 300 if quick else 3000, rng)
    a22 = check_assumption_22(A, B, Q, R, ing.P)
    a23 = check_assumption_23(X, U, Xf, ing.K)
    a223a = check_assumption_223a(ing, Q, R, Xf, U, pts, verts)
    a223b = check_assumption_223b(Q, ing.P, ing.K, R, np.vstack([pts, verts]))
    timings["assumptions_s"] = time.perf_counter() - t0

    # ---- closed loop
    say(STAGES[4])
    t0 = time.perf_counter()
    n_starts = 4 if quick else 25
    steps = 10 if quick else 40
    if closed_loop_solver is None:
        solver, how = _default_mpc_solver(sub, horizon, Q, R, X, U, Xf)
    else:
        solver, how = closed_loop_solver, "user-supplied solver"
    starts = starts_pool[rng.permutation(starts_pool.shape[0])[:n_starts]] if len(
        starts_pool) else starts_pool
    if solver is None:
        cl: dict[str, Any] = {"passed": None, "ran": False, "reason": how}
    else:
        cl = closed_loop_check(A, B, Q, R, starts, solver, steps)
        cl["ran"] = True
        cl["solver"] = how
    timings["closed_loop_s"] = time.perf_counter() - t0

    summary: dict[str, Any] = {
        "states": list(names),
        "input": sub.system.input_names[0],
        "controllability": ctrb,
        "lqr": {
            "K": ing.K.tolist(),
            "P": ing.P.tolist(),
            "closed_loop_spectral_radius": ing.spectral_radius,
            "lyapunov_identity_residual": ing.lyapunov_residual,
            "lyapunov_identity_holds": ing.lyapunov_residual < 1e-8,
        },
        "terminal_set": {
            **_poly_json(Xf),
            "iterations": term.iterations,
            "converged": term.converged,
            "chebyshev_centre": centre.tolist(),
            "chebyshev_radius": radius,
            "vertices": int(verts.shape[0]),
        },
        "region_of_attraction": xn_info,
        "assumptions": {"2.2": a22, "2.3": a23, "2.23a": a223a, "2.23b": a223b},
        "closed_loop": cl,
        "timings_s": timings,
    }
    return SubsystemCertificate(sub.name, summary, term, X, U, xn_poly, slices, samples, feas)


def _polygon_area(V: Array) -> float:
    x, y = V[:, 0], V[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _hausdorff_vertices(Va: Array, Vb: Array, Pa: Polyhedron, Pb: Polyhedron) -> float:
    """Largest violation of each polygon's vertices in the other polygon's inequalities."""
    da = float(np.max(Va @ Pb.F.T - Pb.f)) if Va.size else 0.0
    db = float(np.max(Vb @ Pa.F.T - Pa.f)) if Vb.size else 0.0
    return max(0.0, da, db)


def _hull_volume(pts: Array) -> float:
    if pts.shape[0] <= pts.shape[1]:
        return 0.0
    import scipy.spatial

    try:
        return float(scipy.spatial.ConvexHull(pts).volume)
    except scipy.spatial.QhullError:
        return 0.0


def _mc_volume(P: Polyhedron, lo: Array, hi: Array, rng: np.random.Generator,
               count: int) -> float:
    lo_p, hi_p = _bounding_box(P, P.dim)
    pts = rng.uniform(lo_p, hi_p, size=(count, P.dim))
    return float(np.prod(hi_p - lo_p) * P.contains(pts).mean())


def certify(params: QuadrotorParams | None = None, dt: float = 0.05, horizon: int = 20,
            q_scale: float = 1.0, r_scale: float = 1.0, constraints: str = "table1",
            quick: bool = False, seed: int = 0,
            closed_loop_solvers: dict[str, ClosedLoopSolver] | None = None,
            keep_sets: bool = False,
            progress: Callable[[str], None] | None = None,
            exact_4d: bool = False,
            stage: Callable[[str, str], None] | None = None) -> dict[str, Any]:
    """The stability certificate of the decoupled MPC (paper §IV), as a JSON-ready dict.

    Parameters
    ----------
    params : QuadrotorParams, optional
    dt : float
        Sample time [s].
    horizon : int
        MPC horizon N ≥ 1.
    q_scale, r_scale : float
        ``Q = q_scale·I``, ``R = r_scale·I`` (positive).
    constraints : {"table1", "rotor"}
        Input box: the paper's Table I, or the rotor-derived box. States: Table I.
    quick : bool
        Fewer samples (≈ a few seconds in all).
    seed : int
        Seed of every random sample.
    closed_loop_solvers : dict, optional
        ``{subsystem name: solve(x) -> (feasible, cost, u0)}`` to replace the package MPC.
    keep_sets : bool
        Also return the :class:`SubsystemCertificate` objects under ``"_certificates"``
        (not JSON-serializable; used for the figures).
    progress : callable, optional
        Called with a one-line message after each subsystem.
    exact_4d : bool
        Also compute the exact 4-D ``X_N`` (slow: about 30 s per 4-state subsystem).
    stage : callable, optional
        Called as ``stage(subsystem, stage_name)`` when each of the :data:`STAGES` of each
        subsystem (in :data:`SUBSYSTEM_NAMES` order) starts: for a progress bar.

    Returns
    -------
    dict
        ``settings``, ``full_model`` (controllability of the 12-state model), ``subsystems``
        (per name: controllability, lqr, terminal_set with ``A``/``b``/iterations/facets/
        Chebyshev radius, region_of_attraction, assumptions 2.2/2.3/2.23a/2.23b each with
        ``passed`` and its numbers, closed_loop, timings_s), ``all_passed`` and ``timings_s``.
    """
    if not (isinstance(horizon, int | np.integer) and horizon >= 1):
        raise ValueError(f"horizon must be an integer >= 1, got {horizon!r}")
    for name, v in (("q_scale", q_scale), ("r_scale", r_scale), ("dt", dt)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    if constraints not in CONSTRAINT_CHOICES:
        raise ValueError(f"constraints must be one of {CONSTRAINT_CHOICES}, got {constraints!r}")
    t_all = time.perf_counter()
    prm = params or QuadrotorParams()
    rng = np.random.default_rng(seed)
    full_d = full_discrete(prm, dt)
    full_c = linearize(prm)
    full = {"discrete": controllability(full_d.A, full_d.B),
            "continuous": controllability(full_c.A, full_c.B)}
    subs = subsystems(prm, dt)
    out_subs: dict[str, Any] = {}
    certs: dict[str, SubsystemCertificate] = {}
    for name in SUBSYSTEM_NAMES:
        sub = subs[name]
        n = sub.system.n
        X, U = subsystem_boxes(sub, prm, constraints)
        solver = (closed_loop_solvers or {}).get(name)
        on_stage: Callable[[str], None] | None = None
        if stage is not None:
            def on_stage(st: str, nm: str = name, cb: Callable[[str, str], None] = stage
                         ) -> None:
                cb(nm, st)
        cert = certify_subsystem(sub, int(horizon), q_scale * np.eye(n), r_scale * np.eye(1),
                                 X, U, quick=quick, rng=rng, closed_loop_solver=solver,
                                 exact_4d=exact_4d, stage=on_stage)
        out_subs[name] = cert.summary
        certs[name] = cert
        if progress is not None:
            ts = cert.summary["terminal_set"]
            ok = all(a["passed"] for a in cert.summary["assumptions"].values())
            progress(f"{name:>3}: X_f {ts['facets']} facets, {ts['iterations']} iterations, "
                     f"Chebyshev radius {ts['chebyshev_radius']:.4g}; assumptions "
                     f"{'pass' if ok else 'FAIL'}; "
                     f"{sum(cert.summary['timings_s'].values()):.2f} s")
    checks = []
    for s in out_subs.values():
        checks += [a["passed"] for a in s["assumptions"].values()]
        checks += [s["controllability"]["controllable"], s["lqr"]["lyapunov_identity_holds"],
                   s["terminal_set"]["converged"]]
        if s["closed_loop"].get("ran"):
            checks.append(s["closed_loop"]["passed"])
    result: dict[str, Any] = {
        "settings": {"dt": dt, "horizon": int(horizon), "q_scale": q_scale, "r_scale": r_scale,
                     "constraints": constraints, "quick": quick, "seed": seed,
                     "exact_4d": exact_4d,
                     "params": prm.to_dict() if hasattr(prm, "to_dict") else repr(prm),
                     "cost": "l(x,u) = x'Qx + u'Ru, V_f(x) = x'Px, Q = q_scale I, "
                             "R = r_scale I"},
        "full_model": full,
        "subsystems": out_subs,
        "all_passed": bool(all(checks)),
        "closed_loop_ran": bool(all(s["closed_loop"].get("ran") for s in out_subs.values())),
        "timings_s": {"total": time.perf_counter() - t_all},
    }
    if keep_sets:
        result["_certificates"] = certs
    return result
