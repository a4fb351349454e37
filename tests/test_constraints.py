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
    EDGE_AUTHORITY,
    full_authority_thrust,
    rotor_headroom,
    rotor_input_box,
    rotor_input_polyhedron,
    table_i_input_box,
    table_i_state_box,
    torque_authority,
    vehicle_input_box,
    vehicle_state_box,
    weak_rotor_trim,
)
from quadmpc.vehicles.model import (
    PHI,
    PSI,
    STATE_NAMES,
    THETA,
    VX,
    VZ,
    P,
    Q,
    X,
    Y,
    Z,
    mixing_matrix,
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
def test_full_authority_box_corners_are_deliverable_and_use_the_range(name: str) -> None:
    prm = vehicles.get(name)
    box = vehicle_input_box(prm, edge_authority=1.0)
    w = _squared_speeds(prm, _corners(box))
    assert np.all(w >= prm.omega_min**2 - 1e-6) and np.all(w <= prm.omega_max**2 + 1e-6)
    # tight: some corner puts some rotor exactly at each limit
    assert np.isclose(w.min(), prm.omega_min**2, atol=1e-6 * prm.omega_max**2)
    assert np.isclose(w.max(), prm.omega_max**2, rtol=1e-9)
    assert box.contains_origin_strictly()
    assert box.names == ("delta_ft", "tau_x", "tau_y", "tau_z")
    np.testing.assert_allclose(full_authority_thrust(prm, vehicle_input_box(prm)),
                               (box.lower[0], box.upper[0]), rtol=1e-12)


# (δft_min, δft_max) [N] and (τx = τy, τz) [N·m] of the default box, by hand from the
# presets' rotor data: h = min(ω̄², ω_max² − ω̄²), ρ = 2·0.2 + 0.2, κ = 0.25, a = L/√2
CLOSED_FORM = {
    # ω̄² = 0.2943 / (4·2.3e-8) = 3.19891e6, h = 6.25e6 − ω̄² = 3.05109e6 (the top binds)
    "crazyflie2": (4 * 2.3e-8 * (0.0 + 0.15 * 3.0510870e6) - 0.2943,
                   4 * 2.3e-8 * (2500.0**2 - 0.15 * 3.0510870e6) - 0.2943,
                   0.2 * 3.0510870e6 * 4 * 2.3e-8 * 0.043 / math.sqrt(2),
                   0.2 * 3.0510870e6 * 4 * 7.8e-10),
    # ω̄² = 4.905 / (4·5.57e-6) = 2.20153e5 = h (the floor ω_min = 0 binds)
    "hummingbird": (4 * 5.57e-6 * 0.15 * 2.2015260e5 - 4.905,
                    4 * 5.57e-6 * (1500.0**2 - 0.15 * 2.2015260e5) - 4.905,
                    0.2 * 2.2015260e5 * 4 * 5.57e-6 * 0.17 / math.sqrt(2),
                    0.2 * 2.2015260e5 * 4 * 1.36e-7),
}


@pytest.mark.parametrize("name", sorted(CLOSED_FORM))
def test_vehicle_input_box_closed_form_presets(name: str) -> None:
    prm = vehicles.get(name)
    box = vehicle_input_box(prm)
    lo, hi, tau_xy, tau_z = CLOSED_FORM[name]
    np.testing.assert_allclose(box.lower, [lo, -tau_xy, -tau_xy, -tau_z], rtol=1e-6)
    np.testing.assert_allclose(box.upper, [hi, tau_xy, tau_xy, tau_z], rtol=1e-6)
    # the thrust top is the rotors' maximum less a quarter of the torque reserve 0.6 h
    h = rotor_headroom(prm)
    assert prm.hover_thrust + box.upper[0] == pytest.approx(
        prm.max_thrust - 4 * prm.b * EDGE_AUTHORITY * 0.6 * h, rel=1e-12)
    assert EDGE_AUTHORITY == 0.25


@pytest.mark.parametrize("name", PRESETS)
def test_vehicle_input_box_corners_within_the_documented_margin(name: str) -> None:
    prm = vehicles.get(name)
    box = vehicle_input_box(prm)
    kappa, lo_full, hi_full = EDGE_AUTHORITY, *full_authority_thrust(prm, box)
    w_lo, w_hi = prm.omega_min**2, prm.omega_max**2
    span = w_hi
    # 1. every corner with the torques at κ of the box: all rotors within [ω_min, ω_max],
    #    and some rotor exactly at each limit (the range is used)
    scaled = Box(box.lower * [1, kappa, kappa, kappa], box.upper * [1, kappa, kappa, kappa])
    w = _squared_speeds(prm, _corners(scaled))
    assert w.min() >= w_lo - 1e-9 * span and w.max() <= w_hi * (1 + 1e-12)
    assert np.isclose(w.min(), w_lo, atol=1e-9 * span) and np.isclose(w.max(), w_hi, rtol=1e-9)
    # 2. the whole torque box at any thrust of the full-authority band: deliverable
    band = Box([lo_full, *box.lower[1:]], [hi_full, *box.upper[1:]])
    assert lo_full < 0.0 < hi_full and box.lower[0] < lo_full and hi_full < box.upper[0]
    w = _squared_speeds(prm, _corners(band))
    assert w.min() >= w_lo - 1e-9 * span and w.max() <= w_hi * (1 + 1e-12)
    # 3. the raw corners: past the limits by exactly (1 − κ) of the torque reserve 0.6 h,
    #    and rotor speeds at every corner stay real (never below a stopped rotor by more)
    h = rotor_headroom(prm)
    w = _squared_speeds(prm, _corners(box))
    assert w.max() == pytest.approx(w_hi + (1 - kappa) * 0.6 * h, rel=1e-9)
    assert w.min() == pytest.approx(w_lo - (1 - kappa) * 0.6 * h, abs=1e-9 * span)
    # 4. the worst-case rotor speeds of any thrust in the box with torques within
    #    torque_authority of the box stay within [ω_min, ω_max]
    rng = np.random.default_rng(7)
    dft = rng.uniform(box.lower[0], box.upper[0], 50)
    lam = torque_authority(prm, box, dft)
    assert np.all((lam >= kappa - 1e-12) & (lam <= 1.0))
    tau = _corners(Box(box.lower[1:], box.upper[1:]))
    for f, a in zip(dft, lam, strict=True):
        du = np.column_stack([np.full(len(tau), f), a * tau])
        w = _squared_speeds(prm, du)
        assert w.min() >= w_lo - 1e-9 * span and w.max() <= w_hi * (1 + 1e-9)
        if a < 1.0:  # and it is the largest such fraction: a rotor sits at a limit
            assert min(w.min() - w_lo, w_hi - w.max()) == pytest.approx(0.0, abs=1e-9 * span)
    np.testing.assert_allclose(torque_authority(prm, box, [box.lower[0], 0.0, box.upper[0]]),
                               [kappa, 1.0, kappa], rtol=1e-9)


def test_edge_authority_interpolates_between_the_full_range_and_the_deliverable_box() -> None:
    prm = vehicles.get("crazyflie2")
    full = vehicle_input_box(prm, edge_authority=0.0)
    assert prm.hover_thrust + full.upper[0] == pytest.approx(prm.max_thrust, rel=1e-12)
    assert prm.hover_thrust + full.lower[0] == pytest.approx(
        4 * prm.b * prm.omega_min**2, abs=1e-15)
    boxes = [vehicle_input_box(prm, edge_authority=k) for k in (0.0, 0.25, 0.5, 1.0)]
    tops = [b.upper[0] for b in boxes]
    assert tops == sorted(tops, reverse=True)
    for b in boxes:  # the torque box does not depend on it
        assert b.upper[1:].tobytes() == boxes[0].upper[1:].tobytes()
    with pytest.raises(ValueError, match=r"edge_authority must be a fraction in \[0, 1\]"):
        vehicle_input_box(prm, edge_authority=1.5)
    with pytest.raises(ValueError, match="edge_authority"):
        vehicle_input_box(prm, edge_authority=True)
    with pytest.raises(ValueError, match="box must be a 4-input"):
        torque_authority(prm, Box([-1.0], [1.0]), 0.0)


def test_vehicle_input_box_closed_form_plus_frame() -> None:
    prm = QuadrotorParams()  # h = ω̄² = m g / 4b (the lower side binds: ω_max² > 2 ω̄²)
    h = prm.hover_thrust / (4 * prm.b)
    box = vehicle_input_box(prm, roll_pitch_share=0.4, yaw_share=0.2, edge_authority=1.0)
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
    bp = vehicle_input_box(plus, roll_pitch_share=0.3, yaw_share=0.1, weak_rotor=1.0,
                          edge_authority=1.0)
    bx = vehicle_input_box(x, roll_pitch_share=0.15, yaw_share=0.1, weak_rotor=1.0,
                          edge_authority=1.0)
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
       frame=st.sampled_from(["+", "x"]), s=st.floats(0.05, 0.3), ys=st.floats(0.02, 0.3),
       kappa=st.floats(0.0, 1.0))
def test_vehicle_input_box_is_deliverable_for_any_vehicle(mass: float, twr: float, idle: float,
                                                          frame: str, s: float, ys: float,
                                                          kappa: float) -> None:
    b = 1e-6 * mass
    w_hover = math.sqrt(mass * 9.81 / (4 * b))
    prm = QuadrotorParams(m=mass, Ix=1e-2 * mass, Iy=1.1e-2 * mass, Iz=2e-2 * mass, b=b,
                          d=0.02 * b, L=0.1, omega_max=w_hover * math.sqrt(twr),
                          omega_min=idle * w_hover, frame=frame)
    box = vehicle_input_box(prm, roll_pitch_share=s, yaw_share=ys, weak_rotor=1.0,
                            edge_authority=1.0)
    w = _squared_speeds(prm, _corners(box))
    span = prm.omega_max**2
    assert np.all(w >= prm.omega_min**2 - 1e-9 * span) and np.all(w <= span * (1 + 1e-9))
    assert box.contains_origin_strictly()
    # the same box inside the exact deliverable polyhedron
    assert np.all(rotor_input_polyhedron(prm).contains(_corners(box), tol=1e-9 * span))
    # with any edge authority κ: the corners with the torques at κ of the box deliverable
    edged = vehicle_input_box(prm, roll_pitch_share=s, yaw_share=ys, weak_rotor=1.0,
                              edge_authority=kappa)
    k = np.array([1.0, kappa, kappa, kappa])
    w = _squared_speeds(prm, _corners(Box(edged.lower * k, edged.upper * k)))
    assert np.all(w >= prm.omega_min**2 - 1e-9 * span) and np.all(w <= span * (1 + 1e-9))
    assert edged.upper[1:].tobytes() == box.upper[1:].tobytes()
    assert edged.lower[0] <= box.lower[0] and edged.upper[0] >= box.upper[0]


@pytest.mark.parametrize(("name", "e_min"), [("crazyflie2", 0.927), ("hummingbird", 0.985)])
def test_weakest_rotor_a_full_thrust_climb_can_balance(name: str, e_min: float) -> None:
    # the figures of docs/parameters.md: at the box's thrust top T, a rotor at effectiveness
    # e needs T / (4 b e) to hold the attitude, so e >= T / (4 b ω_max²)
    prm = vehicles.get(name)
    top = prm.hover_thrust + vehicle_input_box(prm).upper[0]
    e = top / prm.max_thrust
    assert e == pytest.approx(e_min, abs=5e-4)
    M = mixing_matrix(prm)
    for weak in (e, 0.99 * e):
        eff = np.array([weak, 1.0, 1.0, 1.0])
        w = np.linalg.solve(M * eff[None, :], [top, 0.0, 0.0, 0.0])
        np.testing.assert_allclose(w[1:], top / (4 * prm.b), rtol=1e-9)
        assert (w[0] <= prm.omega_max**2 * (1 + 1e-12)) == (weak == e)
