"""One-step pre-sets of autonomous and controlled linear maps, the MPC's feasible set in
``(x₀, u₀, …, u_{N−1})`` and the N-step backward reachable (controllable) sets whose last
member is the region of attraction ``X_N`` of an MPC with terminal set."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron
from quadmpc.sets.checks import as_polyhedron, check_system
from quadmpc.sets.operations import remove_redundant
from quadmpc.sets.projection import project

__all__ = ["backward_reachable_sets", "controlled_pre_set", "horizon_polytope", "pre_set"]

Array = NDArray[np.float64]


def pre_set(P: Polyhedron, A: ArrayLike) -> Polyhedron:
    """Pre-set ``{x : A x ∈ P}`` of the autonomous map ``x⁺ = A x`` (rows ``F A``)."""
    A = np.asarray(A, float)
    if A.shape != (P.dim, P.dim):
        raise ValueError(f"A has shape {A.shape} but should be ({P.dim}, {P.dim})")
    return Polyhedron(P.F @ A, P.f)


def _lifted_one_step(A: Array, B: Array, target: Polyhedron, X: Polyhedron,
                     U: Polyhedron) -> Polyhedron:
    n, m = B.shape
    G = np.vstack([
        np.hstack([target.F @ A, target.F @ B]),
        np.hstack([X.F, np.zeros((X.F.shape[0], m))]),
        np.hstack([np.zeros((U.F.shape[0], n)), U.F]),
    ])
    g = np.concatenate([target.f, X.f, U.f])
    return Polyhedron(G, g)


def controlled_pre_set(A: ArrayLike, B: ArrayLike, target: Polyhedron | Box,
                       X: Polyhedron | Box, U: Polyhedron | Box) -> Polyhedron:
    """``Pre(S) ∩ X = {x ∈ X : ∃ u ∈ U, A x + B u ∈ S}`` as an H-polytope in x.

    Exact projection of the lifted polytope in ``(x, u)``: by support LPs for ``n = 2``
    (:func:`~quadmpc.sets.projection.project_2d`), by vertex enumeration otherwise
    (:func:`~quadmpc.sets.projection.project`).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    target, X : Polyhedron or Box, dimension n
    U : Polyhedron or Box, dimension m

    Returns
    -------
    Polyhedron
        Minimal form.
    """
    A, B = check_system(A, B)
    n = A.shape[0]
    lifted = _lifted_one_step(A, B, as_polyhedron(target), as_polyhedron(X), as_polyhedron(U))
    return project(lifted, list(range(n)))


def horizon_polytope(A: ArrayLike, B: ArrayLike, X: Polyhedron | Box, U: Polyhedron | Box,
                     terminal: Polyhedron | Box, N: int) -> Polyhedron:
    """Feasible set of the MPC constraints in ``z = (x₀, u₀, …, u_{N−1})``.

    ``x_k ∈ X`` for ``k = 0..N−1``, ``u_k ∈ U`` for ``k = 0..N−1``, ``x_N ∈ X_f`` with
    ``x_{k+1} = A x_k + B u_k``. Its projection on ``x₀`` is the region of attraction ``X_N``.

    Parameters
    ----------
    A : (n, n), B : (n, m)
    X, terminal : sets of dimension n
    U : set of dimension m
    N : int, horizon ≥ 1

    Returns
    -------
    Polyhedron
        Dimension ``n + N m``.
    """
    A, B = check_system(A, B)
    if not isinstance(N, int | np.integer) or N < 1:
        raise ValueError(f"N must be an integer horizon >= 1, got {N!r}")
    n, m = B.shape
    X, U, T = as_polyhedron(X), as_polyhedron(U), as_polyhedron(terminal)
    d = n + N * m
    # x_k = Phi_k z with Phi_k (n, d)
    Phi = np.zeros((n, d))
    Phi[:, :n] = np.eye(n)
    rows_F: list[Array] = []
    rows_f: list[Array] = []
    for k in range(N):
        rows_F.append(X.F @ Phi)
        rows_f.append(X.f)
        Su = np.zeros((U.F.shape[0], d))
        Su[:, n + k * m: n + (k + 1) * m] = U.F
        rows_F.append(Su)
        rows_f.append(U.f)
        Sel = np.zeros((m, d))
        Sel[:, n + k * m: n + (k + 1) * m] = np.eye(m)
        Phi = A @ Phi + B @ Sel
    rows_F.append(T.F @ Phi)
    rows_f.append(T.f)
    return Polyhedron(np.vstack(rows_F), np.concatenate(rows_f))


def backward_reachable_sets(A: ArrayLike, B: ArrayLike, X: Polyhedron | Box,
                            U: Polyhedron | Box, target: Polyhedron | Box,
                            N: int, tol: float = 1e-9) -> list[Polyhedron]:
    """N-step controllable sets ``K_0 = target``, ``K_{j+1} = Pre(K_j) ∩ X``.

    ``K_N`` is the region of attraction ``X_N`` of the MPC with horizon N, state set X, input
    set U and terminal set ``target`` (``target ⊆ X``). Each step is an exact projection
    (:func:`controlled_pre_set`); cheap for ``n = 2``.

    Returns
    -------
    list of Polyhedron
        ``[K_0, K_1, …, K_N]``, each in minimal form.
    """
    A, B = check_system(A, B)
    if not isinstance(N, int | np.integer) or N < 0:
        raise ValueError(f"N must be a non-negative integer, got {N!r}")
    Xp, Up = as_polyhedron(X), as_polyhedron(U)
    sets = [remove_redundant(target, tol)]
    for _ in range(N):
        sets.append(controlled_pre_set(A, B, sets[-1], Xp, Up))
    return sets
