"""The one right-hand side (vehicles.dynamics) and the one RK4 driver (vehicles.rk4): closed
forms, finite differences, equilibria with and without external terms, the wind and drag
terms against their formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc import Quadrotor, QuadrotorParams, rotation_matrix
from quadmpc.linear import linearize, numerical_jacobian
from quadmpc.vehicles.dynamics import (
    RigidBody,
    body_drag_force,
    equations_of_motion,
    sum_terms,
    vehicle_rhs,
)
from quadmpc.vehicles.model import VEL, euler_rate_matrix
from quadmpc.vehicles.plant import Plant, disturbance_term
from quadmpc.vehicles.rk4 import rk4
from quadmpc.world import ConstantDisturbance, Wind, World

PRM = QuadrotorParams(m=1.3, Ix=9e-3, Iy=7e-3, Iz=1.5e-2)
QUAD = Quadrotor(PRM)
BODY = RigidBody.of(PRM)


def _random_case(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    x = np.concatenate([rng.uniform(-1.2, 1.2, 3), rng.uniform(-3, 3, 3), rng.uniform(-4, 4, 3),
                        rng.uniform(-9, 9, 3)])
    u = rng.uniform(-3.0, 20.0, 4)
    return x, u


def _float_rhs(x: np.ndarray, u: np.ndarray, term: object = None, t: float = 0.0
               ) -> np.ndarray:
    """The integrator's right-hand side at ``(t, x, u)`` as an array (12,)."""
    f = vehicle_rhs(BODY, u.tolist(), term)  # type: ignore[arg-type]
    return np.array(f(t, *x.tolist(), None))


def test_float_and_array_forms_are_the_same_equations_bit_for_bit() -> None:
    """``Quadrotor.f`` (numpy) and the integrator's right-hand side (math on floats) are one
    definition evaluated two ways: equal on random states and inputs."""
    rng = np.random.default_rng(8)
    for _ in range(300):
        x, u = _random_case(rng)
        np.testing.assert_array_equal(_float_rhs(x, u), QUAD.f(x, u))
    # a batch through numpy equals the floats one by one (numpy's vectorized sines may
    # round differently in the last place)
    xs = np.array([_random_case(rng)[0] for _ in range(20)])
    u = QUAD.hover_input() + 0.3
    np.testing.assert_allclose(QUAD.f(xs, u), np.array([_float_rhs(x, u) for x in xs]),
                               rtol=1e-12, atol=1e-12)


def test_the_external_terms_enter_as_force_per_mass_and_torque_per_inertia() -> None:
    """Eqs 5-6 with an external force F (inertial) and torque T (body): v̇ = g e3 −
    (ft/m) R e3 + F/m, ω̇ = c ⊙ (q r, p r, p q) + (τ + T)/I; eq. 4 is ω mapped by T(φ, θ)."""
    rng = np.random.default_rng(3)
    for _ in range(100):
        x, u = _random_case(rng)
        F, T = rng.normal(0, 2, 3), rng.normal(0, 0.05, 3)
        const = (*F.tolist(), *T.tolist())

        def term(t: float, *s: float, const: tuple[float, ...] = const) -> tuple[float, ...]:
            return const

        dx = _float_rhs(x, u, term)
        phi, theta, psi = x[:3]
        p, q, r = x[3:6]
        R = rotation_matrix(phi, theta, psi)
        np.testing.assert_allclose(dx[VEL], np.array([0.0, 0.0, PRM.g]) - u[0] / PRM.m * R[:, 2]
                                   + F / PRM.m, rtol=1e-12, atol=1e-12)
        inertia = np.array([PRM.Ix, PRM.Iy, PRM.Iz])
        gyro = np.array([(PRM.Iy - PRM.Iz) * q * r, (PRM.Iz - PRM.Ix) * p * r,
                         (PRM.Ix - PRM.Iy) * p * q]) / inertia
        np.testing.assert_allclose(dx[3:6], gyro + (u[1:] + T) / inertia, rtol=1e-12,
                                   atol=1e-10)
        np.testing.assert_allclose(dx[:3], euler_rate_matrix(phi, theta) @ x[3:6], rtol=1e-12,
                                   atol=1e-12)
        np.testing.assert_array_equal(dx[9:], x[6:9])


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_finite_differences_of_the_float_rhs_are_the_hover_linearization(yaw: float) -> None:
    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return _float_rhs(x, u)

    A, B = numerical_jacobian(f, QUAD.hover_state((1.0, -2.0, -3.0), yaw), QUAD.hover_input())
    lin = linearize(PRM, yaw)
    np.testing.assert_allclose(A, lin.A, atol=1e-6)
    np.testing.assert_allclose(B, lin.B, atol=1e-6)


def test_hover_is_an_equilibrium_with_and_without_terms() -> None:
    """Hover: zero derivative with no term, with rotor drag and a still air-relative wind
    (both zero at rest), and with a constant upward force that the thrust is reduced by."""
    x = QUAD.hover_state(position=(1.0, 2.0, -3.0), yaw=0.4)
    u = QUAD.hover_input()
    np.testing.assert_allclose(_float_rhs(x, u), 0.0, atol=1e-12)
    still = World(Wind((0.0, 0.0, 0.0), 0.0, 2.0, 0.4, True, 1)).forcing(20, 0.05, 5)
    assert still is not None
    k = (0.3, 0.5, 0.2)

    def drag(t: float, *s: float) -> tuple[float, ...]:
        return (*body_drag_force(k, s[0], s[1], s[2], s[6], s[7], s[8]), 0.0, 0.0, 0.0)

    both = sum_terms([drag, disturbance_term(still)])
    np.testing.assert_allclose(_float_rhs(x, u, both), 0.0, atol=1e-12)
    lift = ConstantDisturbance((0.0, 0.0, -2.0), (0.0, 0.0, 0.0))
    lighter = u - np.array([2.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(_float_rhs(x, lighter, disturbance_term(lift)), 0.0, atol=1e-12)
    # and the plant stays there over a sample, drag and wind included
    for plant, d in ((Plant(PRM), None), (Plant(PRM, drag=k), still)):
        x1, _ = plant.advance(x, u, 0.05, t=0.1, disturbance=d)
        np.testing.assert_allclose(x1, x, atol=1e-12)


def test_the_wind_term_is_the_drag_formula() -> None:
    """An air-relative wind's term is c ⊙ (w(t) − v) [N] with the wind's own w(t), and the
    plant's acceleration gains it divided by the mass; still air (not relative) c ⊙ w(t)."""
    rng = np.random.default_rng(5)
    c = np.array([0.2, 0.3, 0.4])
    rel = Wind((2.0, -1.0, 0.5), (0.5, 0.4, 0.2), 1.5, tuple(c.tolist()), True, 9)
    gust = Wind((2.0, -1.0, 0.5), (0.5, 0.4, 0.2), 1.5, tuple(c.tolist()), False, 9)
    forcing = World(rel).forcing(40, 0.05, 5)
    still = World(gust).forcing(40, 0.05, 5)
    assert forcing is not None and still is not None
    for k in range(60):
        x, u = _random_case(rng)
        t = 0.01 * k if k % 3 else float(rng.uniform(0, 2))  # on and off the table
        w = rel.wind_velocity(t)
        got = forcing.term(t, *x.tolist())
        np.testing.assert_allclose(got[:3], c * (w - x[VEL]), rtol=1e-13, atol=1e-13)
        assert tuple(got[3:]) == (0.0, 0.0, 0.0)
        np.testing.assert_allclose(still.term(t, *x.tolist())[:3], c * w, rtol=1e-13)
        dx = _float_rhs(x, u, disturbance_term(forcing), t)
        want = QUAD.f(x, u)
        want[VEL] += c * (w - x[VEL]) / PRM.m
        np.testing.assert_allclose(dx, want, rtol=1e-12, atol=1e-12)


def test_body_drag_is_minus_r_k_rt_v() -> None:
    rng = np.random.default_rng(6)
    k = np.array([0.3, 0.6, 0.2])
    for _ in range(50):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        v = rng.normal(0, 3, 3)
        R = rotation_matrix(phi, theta, psi)
        want = -R @ (k * (R.T @ v))
        got = body_drag_force(tuple(k.tolist()), phi, theta, psi, *v.tolist())
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(body_drag_force(k, phi, theta, psi, *v, trig=np), want,
                                   rtol=1e-12, atol=1e-12)


def test_rk4_is_exact_on_free_fall_and_the_rotor_lag_has_the_rk4_amplification() -> None:
    """Zero thrust from rest: v = g t and z = g t²/2 are polynomials RK4 integrates exactly.
    The further states (rotor speeds, ẏ = (c − y)/τ) move by RK4's amplification factor
    R(z) = 1 + z + z²/2 + z³/6 + z⁴/24 per step, z = −h/τ."""
    x, _ = rk4(vehicle_rhs(BODY, [0.0, 0.0, 0.0, 0.0]), 0.0, [0.0] * 12, 0.05, 4)
    assert x[8] == pytest.approx(PRM.g * 0.2, rel=1e-14)
    assert x[11] == pytest.approx(PRM.g * 0.2**2 / 2, rel=1e-14)
    tau, h, cmd = 0.03, 0.01, [200.0, 210.0, 190.0, 205.0]

    def lag(t: float, y: list[float]) -> list[float]:
        return [(c - v) / tau for c, v in zip(cmd, y, strict=True)]

    y0 = [212.0, 180.0, 230.0, 205.0]
    seen: list[object] = []

    def rhs(t: float, *s: object) -> tuple[float, ...]:
        seen.append(s[12])
        return (0.0,) * 12

    _, y = rk4(rhs, 0.0, [0.0] * 12, h, 3, lag, y0)
    z = -h / tau
    amp = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    assert y is not None
    np.testing.assert_allclose(y, [c + amp**3 * (v - c) for c, v in zip(cmd, y0, strict=True)],
                               rtol=1e-13)
    assert seen[0] == y0 and len(seen) == 12  # the right-hand side sees every stage's y
    with pytest.raises(ValueError, match="both rate and y"):
        rk4(rhs, 0.0, [0.0] * 12, h, 1, lag)


def test_equations_of_motion_are_built_once_per_vehicle() -> None:
    assert equations_of_motion(PRM) is equations_of_motion(QuadrotorParams(m=1.3, Ix=9e-3,
                                                                           Iy=7e-3, Iz=1.5e-2))
    body = RigidBody.of(PRM)  # (the cache keeps the last 64 vehicles: BODY may be older)
    assert RigidBody.of(PRM) is body and RigidBody.of(PRM).eom is body.eom
    assert BODY.gyroscopic_bound == pytest.approx(max(abs(BODY.cx), abs(BODY.cy), abs(BODY.cz)))
    assert math.isclose(BODY.cx, (PRM.Iy - PRM.Iz) / PRM.Ix)


def test_removed_integrator_names_say_what_replaces_them() -> None:
    import quadmpc.vehicles.rk4 as r

    for name, new in (("ScalarRK4", "vehicle_rhs"), ("rk4_array", "rk4"),
                      ("rk4_array_motor", "rk4"), ("rigid_body_rates", "equations_of_motion"),
                      ("drag_acceleration", "body_drag_force")):
        with pytest.raises(AttributeError, match=new):
            getattr(r, name)
    with pytest.raises(AttributeError, match="no attribute"):
        r.nothing_here  # noqa: B018


def test_the_observers_tilt_error_equals_the_one_equations_of_motion() -> None:
    """The offset-free observer writes eq. 5's thrust acceleration out on floats (it runs
    twice per step); it must equal the one definition."""
    from quadmpc.control.mpc.observer_model import tilt_error_terms

    rng = np.random.default_rng(11)
    eom = equations_of_motion(PRM)
    for _ in range(200):
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        phi_h, theta_h = rng.uniform(-0.8, 0.8, 2)
        ft, ft_model = rng.uniform(0.0, 30.0, 2)
        acc = eom(phi, theta, psi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ft / PRM.m,
                  0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)[6:9]
        want = (acc[0] + PRM.g * theta_h, acc[1] - PRM.g * phi_h,
                acc[2] + (ft_model - PRM.hover_thrust) / PRM.m)
        np.testing.assert_allclose(tilt_error_terms(ft, ft_model, phi, theta, psi, phi_h,
                                                    theta_h, PRM), want, rtol=1e-12,
                                   atol=1e-12)
