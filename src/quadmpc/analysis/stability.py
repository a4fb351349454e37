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
   sampled LP feasibility with a Clopper–Pearson confidence interval
   (:mod:`quadmpc.analysis.attraction`);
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
from numpy.typing import NDArray

from quadmpc.analysis.assumptions import (
    check_assumption_22,
    check_assumption_23,
    check_assumption_223a,
    check_assumption_223b,
    controllability,
    lqr_ingredients,
)
from quadmpc.analysis.attraction import region_of_attraction
from quadmpc.analysis.closed_loop import ClosedLoopSolver, closed_loop_check, default_mpc_solver
from quadmpc.analysis.region import polytope_json, sample_in
from quadmpc.constraints import (
    Box,
    Polyhedron,
    rotor_input_box,
    table_i_input_box,
    table_i_state_box,
)
from quadmpc.defaults import DT, HORIZON, check_dt, check_horizon
from quadmpc.linear.hover import SUBSYSTEM_NAMES, Subsystem, full_discrete, linearize, subsystems
from quadmpc.sets import InvariantSetResult, chebyshev_ball, terminal_set, vertices
from quadmpc.vehicles.params import QuadrotorParams

__all__ = [
    "CONSTRAINT_CHOICES",
    "STAGES",
    "SubsystemCertificate",
    "certify",
    "certify_subsystem",
    "subsystem_boxes",
]

Array = NDArray[np.float64]

CONSTRAINT_CHOICES: tuple[str, ...] = ("table1", "rotor")
"""Input-constraint choices: the paper's Table I box, or the rotor-derived box."""

STAGES: tuple[str, ...] = ("controllability and LQR", "terminal set X_f",
                           "region of attraction X_N", "assumptions", "closed loop")
"""The stages of one subsystem's certificate, in order (see ``certify(stage=...)``)."""



# --------------------------------------------------------------------------- ingredients


def subsystem_boxes(sub: Subsystem, params: QuadrotorParams | None = None,
                    constraints: str = "table1") -> tuple[Box, Box]:
    """State box (Table I) and input box (``"table1"`` or ``"rotor"``) of one subsystem."""
    if constraints not in CONSTRAINT_CHOICES:
        raise ValueError(f"constraints must be one of {CONSTRAINT_CHOICES}, got {constraints!r}")
    X = table_i_state_box().select(sub.state_indices)
    full_u = table_i_input_box() if constraints == "table1" else rotor_input_box(params)
    return X, full_u.select([sub.input_index])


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
    names = sub.system.state_names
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
    roa = region_of_attraction(sub, horizon, X, U, Xf, quick, rng, exact_4d)
    xn_info, xn_poly, slices = roa.info, roa.polytope, roa.slices
    samples, feas, starts_pool = roa.samples, roa.feasible, roa.starts
    timings["region_of_attraction_s"] = time.perf_counter() - t0

    # ---- assumptions
    say(STAGES[3])
    t0 = time.perf_counter()
    pts = sample_in(Xf, 300 if quick else 3000, rng)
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
        solver, how = default_mpc_solver(sub, horizon, Q, R, X, U, Xf)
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
            **polytope_json(Xf),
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


def certify(params: QuadrotorParams | None = None, dt: float = DT, horizon: int = HORIZON,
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
    horizon = check_horizon(horizon)
    dt = check_dt(dt)
    for name, v in (("q_scale", q_scale), ("r_scale", r_scale)):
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
