"""Polytope operations for the stability certificate and the MPC terminal set.

Every set here is an H-polytope ``{x : F x ≤ f}`` (:class:`quadmpc.constraints.Polyhedron`).
The operations are the ones the certificate of paper §IV needs, one module a job:

* :mod:`~quadmpc.sets.operations`: redundancy removal (one HiGHS LP per row), emptiness,
  Chebyshev centre and radius, membership, support function, intersection;
* :mod:`~quadmpc.sets.invariant`: the maximal positively invariant (MPI) set of
  ``x⁺ = A_K x`` inside a polytope, by the standard finite-determination iteration, and the
  MPC terminal set under the LQR law ``u = K x``
  (:func:`~quadmpc.sets.invariant.terminal_set`);
* :mod:`~quadmpc.sets.projection`: exact projection of a polytope onto two coordinates
  (support-function LPs) or more, vertex enumeration (qhull) and slices;
* :mod:`~quadmpc.sets.reachability`: the one-step pre-set of an autonomous map and of a
  controlled map ``x⁺ = A x + B u``, the MPC's feasible set in ``(x₀, u)`` and the N-step
  backward reachable (controllable) sets that give the region of attraction ``X_N`` of an
  MPC with terminal set;
* :mod:`~quadmpc.sets.lp` and :mod:`~quadmpc.sets.checks`: the LP they are built on and the
  argument checks they share.

Every public name is importable from here (``from quadmpc.sets import terminal_set``). The
package sits below :mod:`quadmpc.control` (it imports only numpy, scipy,
:mod:`quadmpc.constraints` and :mod:`quadmpc.linear.lti`) so that the MPC can use the terminal set.

Tolerances are absolute on row-normalised inequalities (every row of ``F`` is scaled to unit
Euclidean norm before comparison), so ``tol`` is a distance in the state space.
"""

from __future__ import annotations

from quadmpc.sets.invariant import InvariantSetResult, maximal_invariant_set, terminal_set
from quadmpc.sets.operations import (
    chebyshev_ball,
    contains,
    intersect,
    is_empty,
    normalize,
    remove_redundant,
    support,
)
from quadmpc.sets.projection import polygon_vertices, project, project_2d, slice_polytope, vertices
from quadmpc.sets.reachability import (
    backward_reachable_sets,
    controlled_pre_set,
    horizon_polytope,
    pre_set,
)

__all__ = [
    "InvariantSetResult",
    "backward_reachable_sets",
    "chebyshev_ball",
    "contains",
    "controlled_pre_set",
    "horizon_polytope",
    "intersect",
    "is_empty",
    "maximal_invariant_set",
    "normalize",
    "polygon_vertices",
    "pre_set",
    "project",
    "project_2d",
    "remove_redundant",
    "slice_polytope",
    "support",
    "terminal_set",
    "vertices",
]
