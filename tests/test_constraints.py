"""Constraint sets: Table I (design errata 3–4), rotor-derived and vehicle-derived bounds."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import Box, Polyhedron, Quadrotor, QuadrotorParams, vehicles
from quadmpc.constraints import (
    rotor_input_box,
    rotor_input_polyhedron,
    table_i_input_box,
    table_i_state_box,
    vehicle_input_box,
    vehicle_state_box,
    weak_rotor_trim,
)
from quadmpc.model import PHI, PSI, STATE_NAMES, THETA, VX, VZ, P, Q, X, Y, Z, mixing_matrix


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


def test_rotor_box_rejects_bad_shares() -> None:
    with pytest.raises(ValueError, match="share must be"):
        rotor_input_box(share=(0.6, 0.3, 0.3, 0.2))
    with pytest.raises(ValueError, match="cannot hover"):  # now caught by QuadrotorParams
        QuadrotorParams(omega_max=100.0)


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


# ------------------------------------------------------------------ vehicle-derived limits
PRESETS = vehicles.names()


def _corners(box: Box) -> np.ndarray:
    return np.array(list(itertools.product(*zip(box.lower, box.upper, strict=True))))


def _squared_speeds(prm: QuadrotorParams, du: np.ndarray) -> np.ndarray:
    quad = Quadrotor(prm)
    return quad.rotor_speeds_squared(quad.hover_input() + du)


@pytest.mark.parametrize("name", PRESETS)
def test_vehicle_input_box_corners_are_deliverable_and_use_the_range(name: str) -> None:
    prm = vehicles.get(name)
    box = vehicle_input_box(prm)
    w = _squared_speeds(prm, _corners(box))
    assert np.all(w >= prm.omega_min**2 - 1e-6) and np.all(w <= prm.omega_max**2 + 1e-6)
    # tight: some corner puts some rotor exactly at each limit
    assert np.isclose(w.min(), prm.omega_min**2, atol=1e-6 * prm.omega_max**2)
    assert np.isclose(w.max(), prm.omega_max**2, rtol=1e-9)
    assert box.contains_origin_strictly()
    assert box.names == ("delta_ft", "tau_x", "tau_y", "tau_z")


def test_vehicle_input_box_closed_form_plus_frame() -> None:
    prm = QuadrotorParams()  # h = ω̄² = m g / 4b (the lower side binds: ω_max² > 2 ω̄²)
    h = prm.hover_thrust / (4 * prm.b)
    box = vehicle_input_box(prm, roll_pitch_share=0.4, yaw_share=0.2)
    rho = 0.6  # + frame: roll/pitch share + yaw share
    np.testing.assert_allclose(box.lower, [-(1 - rho) * prm.hover_thrust, -0.4 * h * 2 * prm.b *
                                           prm.L, -0.4 * h * 2 * prm.b * prm.L,
                                           -0.2 * h * 4 * prm.d], rtol=1e-12)
    assert box.upper[0] == pytest.approx(prm.max_thrust - 4 * prm.b * rho * h - prm.hover_thrust)
    # asymmetric about hover: it climbs with much more than it can descend with
    assert box.upper[0] > 4 * -box.lower[0]


def test_vehicle_input_box_x_frame_counts_both_torques_on_every_rotor() -> None:
    plus = QuadrotorParams()
    x = plus.with_(frame="x")
    bp = vehicle_input_box(plus, roll_pitch_share=0.3, yaw_share=0.1, weak_rotor=1.0)
    bx = vehicle_input_box(x, roll_pitch_share=0.15, yaw_share=0.1, weak_rotor=1.0)
    # same reserve per rotor (0.3 + 0.1 vs 2 * 0.15 + 0.1): same thrust range ...
    np.testing.assert_allclose(bx.lower[0], bp.lower[0], rtol=1e-12)
    np.testing.assert_allclose(bx.upper[0], bp.upper[0], rtol=1e-12)
    # ... and each x-frame torque is 0.15 h · 4 b L/√2 = √2/2 of the + frame's 0.3 h · 2 b L
    assert bx.upper[1] == pytest.approx(bp.upper[1] / math.sqrt(2), rel=1e-12)
    # corners with τx and τy together stay deliverable in the x frame
    w = _squared_speeds(x, _corners(bx))
    assert np.all(w >= -1e-6) and np.all(w <= x.omega_max**2 * (1 + 1e-12))


@pytest.mark.parametrize("name", PRESETS)
def test_weak_rotor_trim_closed_form_and_inside_the_box(name: str) -> None:
    prm = vehicles.get(name)
    trim = weak_rotor_trim(prm, 0.65)
    M = mixing_matrix(prm)
    # (M E)^-1 ū = E^-1 ω̄²: the weak rotor spins at ω̄²/0.65, the others stay at hover
    w_bar = prm.hover_rotor_speed**2
    for k in range(4):
        np.testing.assert_allclose(trim[k], M[:, k] * w_bar * (1 / 0.65 - 1), rtol=1e-9,
                                   atol=1e-12 * prm.hover_thrust)
    box = vehicle_input_box(prm)
    assert np.all(box.contains(trim))
    used = np.max(np.maximum(trim / box.upper, trim / box.lower))
    assert 0.5 < used <= 0.72  # the figure quoted in the docs


def test_vehicle_input_box_errors() -> None:
    prm = QuadrotorParams()
    with pytest.raises(ValueError, match="roll_pitch_share must be a fraction"):
        vehicle_input_box(prm, roll_pitch_share=0.0)
    with pytest.raises(ValueError, match="leave no thrust range"):
        vehicle_input_box(prm, roll_pitch_share=0.6, yaw_share=0.5)
    with pytest.raises(ValueError, match=r"hover trim needs tau_z .* raise yaw_share"):
        vehicle_input_box(prm, yaw_share=0.05)
    with pytest.raises(ValueError, match="effectiveness must be a fraction"):
        vehicle_input_box(prm, weak_rotor=0.0)
    with pytest.raises(ValueError, match="cannot hover with rotor 1 at 25%"):
        weak_rotor_trim(prm, 0.25)  # it would need ω̄²/0.25 = 4 ω̄² > ω_max² = 3.54 ω̄²
    # without the worst case a small yaw share is fine
    assert vehicle_input_box(prm, yaw_share=0.05, weak_rotor=1.0).upper[3] > 0


@pytest.mark.parametrize("name", PRESETS)
def test_vehicle_state_box(name: str) -> None:
    prm = vehicles.get(name)
    ub = vehicle_input_box(prm)
    sb = vehicle_state_box(prm, ub)
    assert sb.names == STATE_NAMES and sb.dim == 12
    # no yaw bound, no position bound
    for i in (PSI, X, Y, Z):
        assert sb.lower[i] == -np.inf and sb.upper[i] == np.inf
    tilt = sb.upper[PHI]
    assert tilt == sb.upper[THETA] == -sb.lower[PHI]
    assert tilt <= math.radians(35.0) + 1e-15
    # the box's thrust holds altitude at full tilt
    assert (prm.hover_thrust + ub.upper[0]) * math.cos(tilt) >= prm.hover_thrust * (1 - 1e-12)
    # from the largest roll rate the box's torque stops the roll within the tilt limit
    p_max = sb.upper[P]
    assert p_max == sb.upper[Q]
    alpha = min(ub.upper[1] / prm.Ix, ub.upper[2] / prm.Iy)
    assert p_max**2 / (2 * alpha) == pytest.approx(tilt, rel=1e-12)
    assert np.all(np.isfinite(sb.upper[VX:VZ + 1])) and np.all(sb.upper[VX:VZ + 1] <= 5.0)


def test_vehicle_state_box_drag_limits_speed() -> None:
    prm = QuadrotorParams(drag=(2.0, 2.0, 4.0))
    ub = vehicle_input_box(prm)
    sb = vehicle_state_box(prm, ub, max_speed=100.0)
    tilt = sb.upper[PHI]
    assert sb.upper[VX] == pytest.approx(prm.hover_thrust * math.tan(tilt) / 2.0)
    assert sb.upper[VZ] == pytest.approx(-ub.lower[0] / 4.0)  # descent (NED +z)
    assert sb.lower[VZ] == pytest.approx(-ub.upper[0] / 4.0)  # climb
    assert vehicle_state_box(QuadrotorParams()).upper[VX] == 5.0  # no drag: the cap
    with pytest.raises(ValueError, match="max_tilt must be a positive number below"):
        vehicle_state_box(prm, max_tilt=2.0)


def test_rotor_input_box_plus_frame_unchanged_and_x_frame_deliverable() -> None:
    prm = QuadrotorParams()
    box = rotor_input_box(prm)
    w_bar = prm.hover_thrust / (4 * prm.b)
    expected = np.array([0.4 * w_bar * 4 * prm.b, 0.25 * w_bar * 2 * prm.b * prm.L,
                         0.25 * w_bar * 2 * prm.b * prm.L, 0.1 * w_bar * 4 * prm.d])
    assert box.upper.tobytes() == expected.tobytes()
    x = prm.with_(frame="x")
    rotor_input_box(prm, share=(0.4, 0.3, 0.3, 0.1))  # + frame: 0.4 + max(0.3, 0.3) + 0.1
    with pytest.raises(ValueError, match=r"share\[1\] \+ share\[2\]"):
        rotor_input_box(x, share=(0.4, 0.3, 0.3, 0.1))  # x frame: τx and τy on every rotor
    bx = rotor_input_box(x, share=(0.3, 0.25, 0.25, 0.2))
    w = _squared_speeds(x, _corners(bx))
    assert np.all(w >= -1e-6) and np.all(w <= x.omega_max**2 * (1 + 1e-12))


@settings(max_examples=40, deadline=None)
@given(mass=st.floats(0.02, 3.0), twr=st.floats(1.3, 8.0), idle=st.floats(0.0, 0.6),
       frame=st.sampled_from(["+", "x"]), s=st.floats(0.05, 0.3), ys=st.floats(0.02, 0.3))
def test_vehicle_input_box_is_deliverable_for_any_vehicle(mass: float, twr: float, idle: float,
                                                          frame: str, s: float,
                                                          ys: float) -> None:
    b = 1e-6 * mass
    w_hover = math.sqrt(mass * 9.81 / (4 * b))
    prm = QuadrotorParams(m=mass, Ix=1e-2 * mass, Iy=1.1e-2 * mass, Iz=2e-2 * mass, b=b,
                          d=0.02 * b, L=0.1, omega_max=w_hover * math.sqrt(twr),
                          omega_min=idle * w_hover, frame=frame)
    box = vehicle_input_box(prm, roll_pitch_share=s, yaw_share=ys, weak_rotor=1.0)
    w = _squared_speeds(prm, _corners(box))
    span = prm.omega_max**2
    assert np.all(w >= prm.omega_min**2 - 1e-9 * span) and np.all(w <= span * (1 + 1e-9))
    assert box.contains_origin_strictly()
    # the same box inside the exact deliverable polyhedron
    assert np.all(rotor_input_polyhedron(prm).contains(_corners(box), tol=1e-9 * span))
