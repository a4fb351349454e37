"""Constraint sets: Table I (design errata 3–4) and rotor-derived input bounds."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from quadmpc import Box, Polyhedron, Quadrotor, QuadrotorParams
from quadmpc.constraints import (
    rotor_input_box,
    rotor_input_polyhedron,
    table_i_input_box,
    table_i_state_box,
)


def test_table_i_every_state_and_input_once() -> None:
    xb = table_i_state_box()
    assert xb.dim == 12 and xb.names[0] == "phi" and xb.names[-1] == "z"
    np.testing.assert_allclose(xb.upper, [math.pi / 4] * 3 + [0.4] * 3 + [1.0] * 3 + [5.0] * 3)
    np.testing.assert_allclose(xb.lower, -xb.upper)
    ub = table_i_input_box()
    assert ub.names == ("delta_ft", "tau_x", "tau_y", "tau_z")
    np.testing.assert_allclose(ub.upper, [10.0, 1.625, 1.625, 1.625])
    assert xb.contains_origin_strictly() and ub.contains_origin_strictly()


def test_rotor_polyhedron_is_exactly_the_deliverable_set() -> None:
    quad = Quadrotor()
    poly = rotor_input_polyhedron()
    rng = np.random.default_rng(3)
    du = rng.normal(scale=[8.0, 1.0, 1.0, 0.2], size=(2000, 4))
    inside = poly.contains(du)
    delivered = quad.saturate(quad.hover_input() + du) - quad.hover_input()
    unchanged = np.all(np.isclose(delivered, du, atol=1e-9), axis=1)
    np.testing.assert_array_equal(inside, unchanged)
    assert 0 < inside.sum() < len(du)


@pytest.mark.parametrize("omega_max", [300.0, 400.0, 600.0])
def test_rotor_box_vertices_are_deliverable(omega_max: float) -> None:
    prm = QuadrotorParams(omega_max=omega_max)
    box = rotor_input_box(prm)
    poly = rotor_input_polyhedron(prm)
    vertices = np.array(list(itertools.product(*zip(box.lower, box.upper, strict=True))))
    assert np.all(poly.contains(vertices, tol=1e-9))
    assert np.all(box.upper > 0)


def test_rotor_box_rejects_bad_shares_and_infeasible_hover() -> None:
    with pytest.raises(ValueError, match="share must be"):
        rotor_input_box(share=(0.6, 0.3, 0.3, 0.2))
    with pytest.raises(ValueError, match="hover is infeasible"):
        rotor_input_box(QuadrotorParams(omega_max=100.0))


def test_box_and_polyhedron_basics() -> None:
    b = Box([-1.0, -np.inf], [1.0, 2.0], ("a", "b"))
    assert b.contains([0.0, -1e9]) and not b.contains([0.0, 2.5])
    p = b.to_polyhedron()
    assert p.F.shape == (3, 2)  # the infinite bound is dropped
    assert b.select([1]).names == ("b",)
    with pytest.raises(ValueError, match=r"empty box: lower > upper for \['a'\]"):
        Box([1.0, 0.0], [0.0, 1.0], ("a", "b"))
    with pytest.raises(ValueError, match="F has 2 rows but f has 3"):
        Polyhedron(np.eye(2), np.ones(3))
