"""The region of attraction ``X_N`` of one subsystem's MPC (stage 4 of the certificate).

``X_N`` is the projection onto the initial state of the horizon polytope in
``(x_0, u_0, …, u_{N−1})``. For a 2-state subsystem it is computed exactly (backward reachable
sets, cross-checked against a direct projection); for a 4-state subsystem this module gives
its exact bounding box, exact 2-D slices and a volume estimate from sampled LP feasibility
with a Clopper–Pearson confidence interval (optionally the exact set by vertex enumeration).

Used by :func:`quadmpc.analysis.stability.certify_subsystem`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.analysis.region import (
    bounding_box,
    clopper_pearson,
    feasible_states,
    polytope_json,
    sample_in,
)
from quadmpc.constraints import Box, Polyhedron
from quadmpc.linear.hover import Subsystem
from quadmpc.sets import (
    backward_reachable_sets,
    horizon_polytope,
    polygon_vertices,
    project_2d,
    remove_redundant,
    slice_polytope,
    vertices,
)

__all__ = ["SLICES_4D", "RegionOfAttraction", "region_of_attraction"]

Array = NDArray[np.float64]

SLICES_4D: tuple[tuple[int, int], ...] = ((0, 1), (2, 3), (0, 3))
"""2-D slices of the 4-state sets, as pairs of subsystem state indices (others fixed at 0):
(angle, rate), (velocity, position), (angle, position)."""


@dataclass
class RegionOfAttraction:
    """``X_N`` of one subsystem: its JSON summary and the objects behind it.

    Attributes
    ----------
    info : dict
        JSON-ready summary (``horizon``, ``bounding_box``, ``method`` and the set's numbers:
        see :func:`region_of_attraction`).
    polytope : Polyhedron or None
        ``X_N`` itself (2-state subsystems), else None.
    slices : list of dict
        Exact 2-D slices of a 4-state ``X_N`` (``dims``, ``names``, ``X_N``, ``X_f``, ``X``).
    samples : ndarray, shape (count, n)
        Uniform samples in the bounding box (4-state subsystems; else ``(0, n)``).
    feasible : ndarray of bool, shape (count,)
        Which samples lie in ``X_N``.
    starts : ndarray, shape (k, n)
        States of ``X_N`` to start closed-loop runs from.
    """

    info: dict[str, Any]
    polytope: Polyhedron | None
    slices: list[dict[str, Any]]
    samples: Array
    feasible: NDArray[np.bool_]
    starts: Array


def region_of_attraction(sub: Subsystem, horizon: int, X: Box, U: Box, Xf: Polyhedron,
                         quick: bool, rng: np.random.Generator,
                         exact_4d: bool = False) -> RegionOfAttraction:
    """The region of attraction ``X_N`` of the MPC with terminal set ``Xf`` on one subsystem.

    Parameters
    ----------
    sub : Subsystem
        Discrete-time subsystem (n = 2 or 4 states, one input).
    horizon : int
        MPC horizon N.
    X, U : Box
        State and input boxes of the subsystem.
    Xf : Polyhedron, dim n
        Terminal set.
    quick : bool
        Fewer samples and slices; for n = 2 the direct projection only.
    rng : numpy.random.Generator
        Source of all sampling (drawn from in a fixed order).
    exact_4d : bool
        Also compute the exact ``X_N`` of a 4-state subsystem (slow: about 30 s for N = 20)
        and compare it with the sampled estimate.

    Returns
    -------
    RegionOfAttraction
    """
    A, B = sub.system.A, sub.system.B
    n = A.shape[0]
    names = sub.system.state_names
    H = horizon_polytope(A, B, X, U, Xf, horizon)
    lo, hi = bounding_box(H, n)
    xn_info: dict[str, Any] = {"horizon": int(horizon),
                               "bounding_box": {"lower": lo.tolist(), "upper": hi.tolist()}}
    xn_poly: Polyhedron | None = None
    slices: list[dict[str, Any]] = []
    samples = np.zeros((0, n))
    feas = np.zeros(0, bool)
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
            "X_N": polytope_json(xn_poly),
            "vertices": v_rec.tolist(),
            "area": _polygon_area(v_rec),
            "area_X": float(np.prod(X.upper - X.lower)),
            "area_Xf": _polygon_area(polygon_vertices(Xf)),
            **extra,
        })
        starts_pool = sample_in(xn_poly, 50 if quick else 400, rng)
    else:
        count = 100 if quick else 2000
        samples = rng.uniform(lo, hi, size=(count, n))
        feas = feasible_states(H, n, samples)
        k = int(feas.sum())
        p_lo, p_hi = clopper_pearson(k, count)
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
                        if c not in s["dims"]], "X_N": polytope_json(s["X_N"]),
                        "X_N_vertices": polygon_vertices(s["X_N"]).tolist(),
                        "X_f": polytope_json(s["X_f"])} for s in slices],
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
                "X_N": polytope_json(xn_exact),
                "vertices": int(v_ex.shape[0]),
                "volume": vol_ex,
                "facets_per_step": [int(k.F.shape[0]) for k in ks],
                "samples_disagreeing_with_lp": int(np.sum(member != feas)),
                "volume_in_sample_ci95": bool(xn_info["volume_ci95"][0] <= vol_ex
                                              <= xn_info["volume_ci95"][1]),
                "time_s": time.perf_counter() - t1,
            }
    return RegionOfAttraction(xn_info, xn_poly, slices, samples, feas, starts_pool)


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
    lo_p, hi_p = bounding_box(P, P.dim)
    pts = rng.uniform(lo_p, hi_p, size=(count, P.dim))
    return float(np.prod(hi_p - lo_p) * P.contains(pts).mean())
