"""The maximal positively invariant (MPI) set of ``x⁺ = A_K x`` inside a polytope, by the
standard finite-determination iteration, and the MPC terminal set under the LQR law
``u = K x`` (:func:`terminal_set`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.sets.checks import as_polyhedron, check_system
from quadmpc.sets.lp import lp_max
from quadmpc.sets.operations import is_empty, normalize, remove_redundant

__all__ = ["InvariantSetResult", "maximal_invariant_set", "terminal_set"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class InvariantSetResult:
    """Result of :func:`maximal_invariant_set` / :func:`terminal_set`.

    Attributes
    ----------
    polyhedron : Polyhedron
        ``{x : A_f x ≤ b_f}`` in minimal form (no redundant rows, rows of unit norm);
        ``polyhedron.F`` is ``A_f`` (k, n) and ``polyhedron.f`` is ``b_f`` (k,).
    iterations : int
        Number of iterations ``k`` to finite determination: the set equals
        ``{x : F A_K^j x ≤ f, j = 0..k}``.
    converged : bool
        ``False`` if ``max_iter`` was reached before finite determination (the returned set
        is then an outer approximation of the MPI set, not invariant).
    """

    polyhedron: Polyhedron
    iterations: int
    converged: bool


def maximal_invariant_set(A_K: ArrayLike, F: ArrayLike, f: ArrayLike, max_iter: int = 200,
                          tol: float = 1e-9) -> InvariantSetResult:
    """Maximal positively invariant set of ``x⁺ = A_K x`` inside ``{x : F x ≤ f}``.

    The standard iteration (Gilbert & Tan 1991): ``Ω₀ = {F x ≤ f}``,
    ``Ω_{k+1} = Ω_k ∩ {F A_K^{k+1} x ≤ f}``, stopping at the first ``k`` for which every
    new row is redundant on ``Ω_k`` (one LP per new row); then ``Ω_k`` is the MPI set
    (finite determination). Redundant rows are dropped as they are found and the result is
    reduced to minimal form.

    Parameters
    ----------
    A_K : array_like, shape (n, n)
        Closed-loop matrix; must be Schur stable (spectral radius < 1), which together with
        the origin in the interior of the constraint set guarantees finite determination
        when the set is bounded.
    F : array_like, shape (k, n)
    f : array_like, shape (k,)
        Constraint set ``{F x ≤ f}``; ``f > 0`` (origin in the interior) is required.
    max_iter : int
        Iteration cap.
    tol : float
        Redundancy tolerance on normalised rows.

    Returns
    -------
    InvariantSetResult

    Raises
    ------
    ValueError
        Wrong shapes, ``A_K`` not Schur stable, an empty constraint set, or a constraint set
        whose interior does not contain the origin.
    """
    A_K = np.asarray(A_K, float)
    if A_K.ndim != 2 or A_K.shape[0] != A_K.shape[1]:
        raise ValueError(f"A_K has shape {A_K.shape} but should be (n, n)")
    if not np.all(np.isfinite(A_K)):
        raise ValueError("A_K must be finite")
    n = A_K.shape[0]
    F = np.atleast_2d(np.asarray(F, float))
    f = np.asarray(f, float).reshape(-1)
    if F.shape[1] != n:
        raise ValueError(f"F has shape {F.shape} but should be (k, {n})")
    if F.shape[0] != f.size:
        raise ValueError(f"F has {F.shape[0]} rows but f has {f.size} entries")
    if not isinstance(max_iter, int | np.integer) or max_iter < 0:
        raise ValueError(f"max_iter must be a non-negative integer, got {max_iter!r}")
    rho = float(np.max(np.abs(np.linalg.eigvals(A_K)))) if n else 0.0
    if rho >= 1.0:
        raise ValueError(
            f"A_K is not Schur stable (spectral radius {rho:.6g} >= 1): the MPI set is not "
            "finitely determined; is (A, B) stabilizable and K a stabilizing gain?"
        )
    base = normalize(Polyhedron(F, f))
    if base.F.shape[0] and is_empty(base):
        raise ValueError("the constraint set {x : F x <= f} is empty")
    if np.any(base.f <= 0):
        bad = np.flatnonzero(base.f <= 0)
        raise ValueError(
            "the constraint set must contain the origin in its interior (f > 0), but rows "
            f"{bad.tolist()} have f <= 0"
        )
    cur_F, cur_f = base.F, base.f
    rows_F, rows_f = base.F, base.f  # F A_K^k (normalised), propagated
    # bounding box of Ω₀ (contains every Ω_k): rows whose maximum over it is below their
    # offset are redundant without an LP
    box_lo, box_hi = _box_of(base)
    k = 0
    converged = False
    while k < max_iter:
        nxt = rows_F @ A_K
        nrm = np.linalg.norm(nxt, axis=1)
        # rows that became (numerically) zero are trivially satisfied: 0 <= f, f > 0
        live = nrm > 1e-14
        nxt_F = nxt[live] / nrm[live, None]
        nxt_f = rows_f[live] / nrm[live]
        new_F: list[Array] = []
        new_f: list[float] = []
        with np.errstate(invalid="ignore"):
            contrib = np.where(nxt_F > 0, nxt_F * box_hi, np.where(nxt_F < 0, nxt_F * box_lo, 0.0))
        box_max = contrib.sum(axis=1)
        for i in range(nxt_F.shape[0]):
            if np.isfinite(box_max[i]) and box_max[i] <= nxt_f[i] + tol:
                continue
            status, val, _ = lp_max(nxt_F[i], cur_F, cur_f)
            if status == "unbounded" or val > nxt_f[i] + tol:
                new_F.append(nxt_F[i])
                new_f.append(float(nxt_f[i]))
        k += 1
        if not new_F:
            converged = True
            k -= 1  # Ω_{k-1} already equalled Ω_k
            break
        cur_F = np.vstack([cur_F, np.asarray(new_F)])
        cur_f = np.concatenate([cur_f, np.asarray(new_f)])
        rows_F, rows_f = nxt_F, nxt_f
    poly = remove_redundant(Polyhedron(cur_F, cur_f), tol)
    return InvariantSetResult(poly, int(k), converged)


def _box_of(P: Polyhedron) -> tuple[Array, Array]:
    """Bounding box of ``P`` (2n LPs); ``±inf`` where unbounded."""
    n = P.dim
    lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    for i in range(n):
        c = np.zeros(n)
        c[i] = 1.0
        hi[i] = lp_max(c, P.F, P.f)[1]
        lo[i] = -lp_max(-c, P.F, P.f)[1]
    return lo, hi


def terminal_set(A: ArrayLike, B: ArrayLike, K: ArrayLike, state_box: Box | Polyhedron,
                 input_box: Box | Polyhedron, max_iter: int = 200) -> InvariantSetResult:
    """MPC terminal set: the MPI set of ``x⁺ = (A + B K) x`` inside ``{x ∈ X, K x ∈ U}``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    K : array_like, shape (m, n)
        Gain with the quadmpc convention ``u = K x`` (:func:`quadmpc.control.lqr.dlqr`).
    state_box : Box or Polyhedron, dimension n
        State constraint set X (deviation coordinates).
    input_box : Box or Polyhedron, dimension m
        Input constraint set U (deviation input).
    max_iter : int

    Returns
    -------
    InvariantSetResult
        ``polyhedron`` is X_f = ``{x : A_f x ≤ b_f}``, positively invariant under the LQR law
        with ``X_f ⊆ X`` and ``K X_f ⊆ U``.

    Raises
    ------
    ValueError
        Shapes, an unstable ``A + B K`` (e.g. an unstabilizable pair), empty constraint sets
        or constraint sets whose interior misses the origin.
    """
    A, B = check_system(A, B)
    n, m = B.shape
    K = np.atleast_2d(np.asarray(K, float))
    if K.shape != (m, n):
        raise ValueError(f"K has shape {K.shape} but should be ({m}, {n}) (u = K x)")
    X = as_polyhedron(state_box)
    U = as_polyhedron(input_box)
    if X.dim != n:
        raise ValueError(f"state_box has dimension {X.dim} but the system has {n} states")
    if U.dim != m:
        raise ValueError(f"input_box has dimension {U.dim} but the system has {m} inputs")
    for name, S in (("state", X), ("input", U)):
        if S.F.shape[0] and is_empty(S):
            raise ValueError(f"the {name} constraint set is empty")
        if np.any(normalize(S).f <= 0):
            raise ValueError(f"the {name} constraint set must contain the origin in its interior")
    F = np.vstack([X.F, U.F @ K])
    f = np.concatenate([X.f, U.f])
    return maximal_invariant_set(A + B @ K, F, f, max_iter=max_iter)
