"""Polytope operations and the maximal positively invariant set (quadmpc.sets)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from quadmpc.constraints import Box, Polyhedron
from quadmpc.control.lqr import dlqr
from quadmpc.sets import (
    backward_reachable_sets,
    chebyshev_ball,
    contains,
    controlled_pre_set,
    horizon_polytope,
    is_empty,
    maximal_invariant_set,
    polygon_vertices,
    pre_set,
    project,
    project_2d,
    remove_redundant,
    slice_polytope,
    terminal_set,
    vertices,
)


def _interval(P: Polyhedron) -> tuple[float, float]:
    """[lo, hi] of a 1-D polytope in minimal form."""
    F, f = P.F.ravel(), P.f
    return float(-f[F < 0][0] / -F[F < 0][0]), float(f[F > 0][0] / F[F > 0][0])


# ------------------------------------------------------------------ closed forms


@pytest.mark.parametrize(("a", "b", "k", "xm", "um"), [
    (1.0, 1.0, -0.5, 2.0, 0.4),     # input bound active: |x| <= um/|k| = 0.8
    (1.2, 0.5, -1.0, 1.0, 3.0),     # state bound active: |x| <= 1
    (0.9, 1.0, -1.7, 1.5, 1.0),     # A_K = -0.8 (oscillating), |x| <= min(1.5, 1/1.7)
])
def test_scalar_symmetric_mpi_is_the_closed_form_interval(a, b, k, xm, um):
    # x+ = (a + b k) x with |a + b k| < 1: the interval |x| <= min(xm, um/|k|) is invariant
    # (|x+| < |x|), so it is the MPI set, determined at iteration 0.
    res = terminal_set(np.array([[a]]), np.array([[b]]), np.array([[k]]),
                       Box([-xm], [xm]), Box([-um], [um]))
    c = min(xm, um / abs(k))
    lo, hi = _interval(res.polyhedron)
    assert res.converged
    assert res.iterations == 0
    assert res.polyhedron.F.shape == (2, 1)
    assert lo == pytest.approx(-c, abs=1e-12)
    assert hi == pytest.approx(c, abs=1e-12)


def test_scalar_asymmetric_oscillating_mpi():
    # x+ = -0.8 x inside [-1, 2]: one step maps x to -0.8x, so also x in [-2.5, 1.25];
    # the MPI set is [-1, 1.25] after one iteration (later rows are redundant).
    res = maximal_invariant_set(np.array([[-0.8]]), np.array([[1.0], [-1.0]]),
                                np.array([2.0, 1.0]))
    lo, hi = _interval(res.polyhedron)
    assert res.converged and res.iterations == 1
    assert (lo, hi) == (pytest.approx(-1.0), pytest.approx(1.25))


def _double_integrator():
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    B = np.array([[0.5], [1.0]])
    K, _ = dlqr(A, B, np.eye(2), np.eye(1))
    return A, B, K, Box([-1.0, -1.0], [1.0, 1.0]), Box([-1.0], [1.0])


def _brute_force_member(A_K, K, X, U, pts, steps=400):
    """The invariance definition: x in O_inf iff A_K^j x in X and K A_K^j x in U for all j."""
    ok = np.ones(len(pts), bool)
    x = pts.copy()
    for _ in range(steps):
        ok &= X.contains(x, tol=0.0) & U.contains(x @ K.T, tol=0.0)
        x = x @ A_K.T
    return ok


def test_double_integrator_matches_brute_force_invariance_definition():
    A, B, K, X, U = _double_integrator()
    res = terminal_set(A, B, K, X, U)
    assert res.converged
    Xf = res.polyhedron
    g = np.linspace(-1.0, 1.0, 81)
    pts = np.array([(a, b) for a in g for b in g])
    brute = _brute_force_member(A + B @ K, K, X, U, pts)
    mine = Xf.contains(pts, tol=0.0)
    # all grid points agree except those within 1e-7 of the boundary of the computed set
    dist = np.max(pts @ Xf.F.T - Xf.f, axis=1)
    disagree = brute != mine
    assert np.all(np.abs(dist[disagree]) < 1e-7)
    assert mine.sum() > 100  # a non-trivial set
    # strictly smaller than X in this example (the input bound cuts it)
    assert not np.all(mine)


# ------------------------------------------------------------------ invariance


def _sample_inside(P, count, rng):
    V = vertices(P)
    lo, hi = V.min(axis=0), V.max(axis=0)
    pts = rng.uniform(lo, hi, size=(20 * count, P.dim))
    return pts[P.contains(pts)][:count]


@pytest.mark.parametrize("system", ["double_integrator", "z", "x"])
def test_random_points_stay_and_points_just_outside_leave(system):
    rng = np.random.default_rng(1)
    if system == "double_integrator":
        A, B, K, X, U = _double_integrator()
    else:
        from quadmpc.constraints import table_i_input_box, table_i_state_box
        from quadmpc.linear import subsystems

        sub = subsystems(None, 0.05)[system]
        A, B = sub.system.A, sub.system.B
        K, _ = dlqr(A, B, np.eye(A.shape[0]), np.eye(1))
        X = table_i_state_box().select(sub.state_indices)
        U = table_i_input_box().select([sub.input_index])
    Xf = terminal_set(A, B, K, X, U).polyhedron
    A_K = A + B @ K
    pts = _sample_inside(Xf, 300, rng)
    assert len(pts) >= 100
    assert np.all(Xf.contains(pts @ A_K.T, tol=1e-9))
    assert np.all(U.contains(pts @ K.T, tol=1e-9))
    assert np.all(X.contains(pts, tol=1e-9))
    # just outside: vertices pushed out by 1e-3 along their position from the centre
    V = vertices(Xf)
    centre, _ = chebyshev_ball(Xf)
    out = centre + (V - centre) * 1.001
    assert not np.any(Xf.contains(out, tol=0.0))
    violates = ~_brute_force_member(A_K, K, X, U, out, steps=2000)
    assert np.all(violates)


# ------------------------------------------------------------------ set operations


def test_redundancy_removal_chebyshev_and_vertices():
    F = np.array([[1, 0], [-1, 0], [0, 1], [0, -1], [2, 0], [1, 1], [0, 3]], float)
    f = np.array([1, 1, 2, 2, 2, 10, 6], float)  # last three redundant or duplicate
    P = remove_redundant(Polyhedron(F, f))
    assert P.F.shape == (4, 2)
    c, r = chebyshev_ball(P)
    assert r == pytest.approx(1.0)
    assert abs(c[0]) < 1e-9
    V = polygon_vertices(P)
    assert sorted(map(tuple, np.round(V, 9))) == [(-1, -2), (-1, 2), (1, -2), (1, 2)]
    assert contains(P, [0.5, 1.5]) and not contains(P, [1.5, 0.0])
    with pytest.raises(ValueError, match="coordinates"):
        contains(P, [1.0, 2.0, 3.0])


def test_emptiness_and_unbounded_sets():
    empty = Polyhedron(np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]))
    assert is_empty(empty)
    with pytest.raises(ValueError, match="empty"):
        remove_redundant(empty)
    with pytest.raises(ValueError, match="empty"):
        chebyshev_ball(empty)
    half = Polyhedron(np.array([[1.0, 0.0]]), np.array([1.0]))
    assert chebyshev_ball(half)[1] == np.inf
    with pytest.raises(ValueError, match="unbounded"):
        vertices(half)


def test_project_2d_of_cube_and_simplex():
    cube = Box([-1, -2, -3], [1, 2, 3]).to_polyhedron()
    sq = project_2d(cube, (0, 2))
    assert sorted(map(tuple, np.round(polygon_vertices(sq), 9))) == [
        (-1, -3), (-1, 3), (1, -3), (1, 3)]
    # simplex {x >= 0, sum x <= 1} in 3-D projects onto the 2-D simplex
    simplex = Polyhedron(np.vstack([-np.eye(3), np.ones((1, 3))]), np.r_[0, 0, 0, 1.0])
    tri = project_2d(simplex, (0, 1))
    assert tri.F.shape == (3, 2)
    assert sorted(map(tuple, np.round(polygon_vertices(tri), 9))) == [
        (0, 0), (0, 1), (1, 0)]
    # general projection agrees in 2-D, and 1-D gives the interval
    assert project(cube, [1]).f.tolist() == pytest.approx([2.0, 2.0])
    p3 = project(Box([-1] * 4, [1] * 4).to_polyhedron(), [0, 1, 3])
    assert p3.F.shape == (6, 3)


def test_pre_sets_closed_form():
    S = Box([-1.0], [1.0]).to_polyhedron()
    # autonomous: {x : 2x in [-1, 1]} = [-0.5, 0.5]
    assert _interval(remove_redundant(pre_set(S, np.array([[2.0]])))) == (
        pytest.approx(-0.5), pytest.approx(0.5))
    # controlled x+ = x + u, |u| <= 1, X = [-5, 5]: Pre = [-2, 2]
    P = controlled_pre_set(np.array([[1.0]]), np.array([[1.0]]), S, Box([-5.0], [5.0]),
                           Box([-1.0], [1.0]))
    assert _interval(P) == (pytest.approx(-2.0), pytest.approx(2.0))


def test_backward_recursion_equals_direct_projection():
    A, B, K, X, U = _double_integrator()
    Xf = terminal_set(A, B, K, X, U).polyhedron
    for N in (1, 4):
        ks = backward_reachable_sets(A, B, X, U, Xf, N)
        assert len(ks) == N + 1
        direct = project_2d(horizon_polytope(A, B, X, U, Xf, N), (0, 1))
        for Pa, Pb in ((ks[-1], direct), (direct, ks[-1])):
            Va = polygon_vertices(Pa)
            assert np.all(Pb.contains(Va, tol=1e-7))
        # nested and growing
        for small, big in itertools.pairwise(ks):
            assert np.all(big.contains(polygon_vertices(small), tol=1e-7))


def test_slice_polytope():
    cube = Box([-1, -2, -3], [1, 2, 3]).to_polyhedron()
    sl, free = slice_polytope(cube, {1: 0.5})
    assert free == [0, 2]
    assert sl.contains([1.0, 3.0]) and not sl.contains([1.1, 0.0])
    with pytest.raises(ValueError, match="out of range"):
        slice_polytope(cube, {5: 0.0})


# ------------------------------------------------------------------ bad input


def test_unstabilizable_pair_is_a_clear_error():
    A = np.diag([1.2, 0.5])
    B = np.array([[0.0], [1.0]])  # the unstable mode is not actuated
    with pytest.raises(ValueError, match="Schur stable"):
        terminal_set(A, B, np.array([[0.0, -0.5]]), Box([-1, -1], [1, 1]), Box([-1], [1]))


def test_empty_constraint_set_is_a_clear_error():
    with pytest.raises(ValueError, match="empty"):
        maximal_invariant_set(np.array([[0.5]]), np.array([[1.0], [-1.0]]),
                              np.array([-1.0, -1.0]))


def test_constraint_set_without_origin_is_a_clear_error():
    with pytest.raises(ValueError, match="origin"):
        maximal_invariant_set(np.array([[0.5]]), np.array([[1.0], [-1.0]]),
                              np.array([2.0, -1.0]))  # x in [1, 2]
    with pytest.raises(ValueError, match="origin"):
        terminal_set(np.array([[0.5]]), np.array([[1.0]]), np.array([[-0.1]]),
                     Box([0.5], [1.0]), Box([-1.0], [1.0]))


def test_shape_errors():
    with pytest.raises(ValueError, match="K has shape"):
        terminal_set(np.eye(2), np.ones((2, 1)), np.ones((2, 2)), Box([-1, -1], [1, 1]),
                     Box([-1], [1]))
    with pytest.raises(ValueError, match="state_box has dimension"):
        terminal_set(np.eye(2) * 0.5, np.ones((2, 1)), np.zeros((1, 2)), Box([-1], [1]),
                     Box([-1], [1]))
    with pytest.raises(ValueError, match="A_K has shape"):
        maximal_invariant_set(np.ones((2, 3)), np.eye(2), np.ones(2))


# ------------------------------------------------------------------ pinned outputs

PINNED = Path(__file__).with_name("data") / "sets_pinned.npz"


def pinned_outputs() -> dict[str, np.ndarray]:
    """Every set computation on the default problem (the four subsystems at dt = 0.05 s,
    Table I boxes, Q = I, R = I): terminal sets, their vertices, Chebyshev balls and
    projections, the N = 5 horizon polytope, sampled X_N membership, the backward recursion
    (2-state subsystems) and slices, pre-sets and 3-D projections (4-state subsystems)."""
    from quadmpc.analysis.region import feasible_states, sample_in
    from quadmpc.analysis.stability import subsystem_boxes
    from quadmpc.linear import subsystems
    from quadmpc.vehicles.params import QuadrotorParams

    out: dict[str, np.ndarray] = {}

    def put(key: str, P: Polyhedron) -> None:
        out[f"{key}.F"], out[f"{key}.f"] = P.F, P.f

    for name, sub in subsystems(QuadrotorParams(), 0.05).items():
        A, B = sub.system.A, sub.system.B
        n = A.shape[0]
        X, U = subsystem_boxes(sub)
        K, _ = dlqr(A, B, np.eye(n), np.eye(1))
        res = terminal_set(A, B, K, X, U)
        Xf = res.polyhedron
        put(f"{name}.Xf", Xf)
        out[f"{name}.iterations"] = np.array([res.iterations, int(res.converged)])
        centre, radius = chebyshev_ball(Xf)
        out[f"{name}.chebyshev"] = np.append(centre, radius)
        out[f"{name}.vertices"] = vertices(Xf)
        put(f"{name}.proj01", project_2d(Xf, (0, 1)))
        H = horizon_polytope(A, B, X, U, Xf, 5)
        put(f"{name}.H5", H)
        out[f"{name}.samples"] = sample_in(Xf, 100, np.random.default_rng(7))
        cand = np.random.default_rng(8).uniform(np.maximum(X.lower, -3),
                                                np.minimum(X.upper, 3), (40, n))
        out[f"{name}.feasible"] = feasible_states(H, n, cand)
        if n == 2:
            for j, P in enumerate(backward_reachable_sets(A, B, X, U, Xf, 6)):
                put(f"{name}.K{j}", P)
            out[f"{name}.XN_vertices"] = polygon_vertices(P)
        else:
            put(f"{name}.slice", remove_redundant(slice_polytope(Xf, {0: 0.0, 1: 0.0})[0]))
            put(f"{name}.pre", controlled_pre_set(A, B, Xf, X, U))
            put(f"{name}.proj012", project(Xf, [0, 1, 2]))
    return out


def _row_set(F: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The rows ``[F f]`` of a polyhedron in a canonical order (sorted on their values
    rounded to 6 digits)."""
    M = np.hstack([F, f[:, None]])
    key = np.round(M, 6)
    return M[np.lexsort(key.T[::-1])]


def test_set_computations_reproduce_the_pinned_outputs():
    """The default problem's sets, as computed when the outputs were pinned: integers and
    flags exactly; a polyhedron as its set of rows ``[F f]`` (the LPs that remove redundant
    rows may visit them in another order when the arithmetic rounds differently), to 1e-9
    relative plus absolute (the projections' rounding-level entries, ~1e-11, differ most);
    other floats to 1e-10 relative."""
    with np.load(PINNED) as data:
        want = {k: data[k] for k in data.files}
    got = pinned_outputs()
    assert sorted(got) == sorted(want)
    for key, value in got.items():
        assert value.shape == want[key].shape, key
        if value.dtype.kind in "biu":
            np.testing.assert_array_equal(value, want[key], err_msg=key)
        elif key.endswith((".F", ".f")):
            base = key[:-2]
            np.testing.assert_allclose(_row_set(got[base + ".F"], got[base + ".f"]),
                                       _row_set(want[base + ".F"], want[base + ".f"]),
                                       rtol=1e-9, atol=1e-9, err_msg=key)
        else:
            np.testing.assert_allclose(value, want[key], rtol=1e-10, atol=1e-12, err_msg=key)
    # the pins are not degenerate: some sampled states are feasible and some are not
    assert any(v.any() and not v.all() for k, v in got.items() if k.endswith(".feasible"))


if __name__ == "__main__":  # rewrite the pins (only when a change is meant to alter results)
    np.savez_compressed(PINNED, **pinned_outputs())
