"""QuadrotorParams: defaults (design erratum 5), rotor data, and validation naming the field."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadmpc import QuadrotorParams

FIELDS = ("m", "Ix", "Iy", "Iz", "b", "d", "L", "g", "omega_max", "motor_tau")
CF = dict(mass=0.03, inertia=(1.43e-5, 1.43e-5, 2.89e-5), arm_length=0.043, k_thrust=2.3e-8,
          k_torque=7.8e-10, omega_max=2500.0)


def test_defaults_are_bresciani_with_our_rotor_limit() -> None:
    p = QuadrotorParams()
    assert (p.m, p.Ix, p.Iy, p.Iz, p.b, p.d, p.L, p.g) == (
        1.0, 8.1e-3, 8.1e-3, 14.2e-3, 54.2e-6, 1.1e-6, 0.24, 9.81)
    assert p.omega_max == 400.0
    assert p.motor_tau is None
    assert (p.frame, p.omega_min, p.drag) == ("+", 0.0, (0.0, 0.0, 0.0))
    assert p.hover_thrust == pytest.approx(9.81)
    assert p.hover_rotor_speed == pytest.approx(math.sqrt(9.81 / (4 * 54.2e-6)))
    # thrust-to-weight ratio quoted in the docs
    assert 4 * p.b * p.omega_max**2 / p.hover_thrust == pytest.approx(3.536, abs=1e-3)


def test_frozen() -> None:
    p = QuadrotorParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m = 2.0  # type: ignore[misc]


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "1", True])
def test_invalid_values_name_the_field(name: str, bad: object) -> None:
    with pytest.raises(ValueError, match=rf"QuadrotorParams\.{name} "):
        QuadrotorParams(**{name: bad})  # type: ignore[arg-type]


def test_with_validates_and_rejects_unknown_fields() -> None:
    p = QuadrotorParams().with_(m=1.5, motor_tau=0.02)
    assert p.m == 1.5 and p.motor_tau == 0.02
    with pytest.raises(ValueError, match=r"QuadrotorParams\.m"):
        QuadrotorParams().with_(m=-1.0)
    with pytest.raises(ValueError, match="unknown QuadrotorParams field"):
        QuadrotorParams().with_(mass=1.0)


def test_to_dict_round_trip() -> None:
    p = QuadrotorParams(m=1.2, frame="x", omega_min=10.0, drag=(0.1, 0.2, 0.3))
    d = p.to_dict()
    assert d["drag"] == [0.1, 0.2, 0.3]  # JSON form
    assert QuadrotorParams(**d) == p


def test_new_fields_are_validated_and_named() -> None:
    with pytest.raises(ValueError, match=r"QuadrotorParams\.frame must be one of \['\+', 'x'\]"):
        QuadrotorParams(frame="h")
    for bad in (-1.0, 400.0, 500.0, float("nan")):
        with pytest.raises(ValueError, match=r"QuadrotorParams\.omega_min"):
            QuadrotorParams(omega_min=bad)
    for drag in ((0.1, 0.2), (0.1, -0.2, 0.3), (0.0, float("inf"), 0.0), "abc", 1.0,
                 (0.0, True, 0.0)):
        with pytest.raises(ValueError, match=r"QuadrotorParams\.drag"):
            QuadrotorParams(drag=drag)  # type: ignore[arg-type]
    assert QuadrotorParams(drag=[0.1, 0, 2]).drag == (0.1, 0.0, 2.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("changes", [{"omega_max": 212.0}, {"omega_min": 213.0},
                                     {"m": 4.0}, {"b": 1.0e-5}])
def test_rotor_limits_that_cannot_hover_are_rejected(changes: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="cannot hover"):
        QuadrotorParams(**changes)
    assert QuadrotorParams(omega_max=213.0).omega_max == 213.0  # just above 212.72 rad/s


def test_from_rotors_maps_the_data_sheet_names() -> None:
    p = QuadrotorParams.from_rotors(**CF, motor_tau=0.072, drag=(1e-3, 1e-3, 2e-3))
    assert (p.m, p.Ix, p.Iy, p.Iz, p.b, p.d, p.L) == (0.03, 1.43e-5, 1.43e-5, 2.89e-5, 2.3e-8,
                                                      7.8e-10, 0.043)
    assert (p.frame, p.omega_min, p.omega_max, p.motor_tau, p.g) == ("x", 0.0, 2500.0, 0.072,
                                                                     9.81)
    assert p.drag == (1e-3, 1e-3, 2e-3)
    assert p.moment_arm == pytest.approx(0.043 / math.sqrt(2), rel=1e-15)
    assert QuadrotorParams.from_rotors(**CF, frame="+").moment_arm == 0.043
    with pytest.raises(ValueError, match="inertia must be 3 numbers"):
        QuadrotorParams.from_rotors(**{**CF, "inertia": (1e-5, 1e-5)})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"QuadrotorParams\.b "):
        QuadrotorParams.from_rotors(**{**CF, "k_thrust": -1.0})


def test_hover_rotor_speed_in_closed_form() -> None:
    p = QuadrotorParams.from_rotors(**CF)
    # 4 b ω² = m g  ->  ω = sqrt(0.03 * 9.81 / (4 * 2.3e-8)) = 1788.55 rad/s
    assert p.hover_rotor_speed == pytest.approx(1788.5505, abs=1e-4)
    assert 4 * p.b * p.hover_rotor_speed**2 == pytest.approx(p.hover_thrust, rel=1e-14)
    assert p.max_thrust == pytest.approx(4 * 2.3e-8 * 2500.0**2)
    assert QuadrotorParams(omega_min=100.0).min_thrust == pytest.approx(4 * 54.2e-6 * 1e4)


def test_rotor_geometry_of_both_frames() -> None:
    plus = QuadrotorParams()
    np.testing.assert_array_equal(plus.rotor_positions,
                                  [[0, 0.24], [-0.24, 0], [0, -0.24], [0.24, 0]])
    x = plus.with_(frame="x")
    a = 0.24 / math.sqrt(2)
    np.testing.assert_allclose(x.rotor_positions, [[a, a], [-a, a], [-a, -a], [a, -a]],
                               rtol=1e-15)
    for p in (plus, x):  # every rotor on the arm circle, opposite rotors spin alike
        np.testing.assert_allclose(np.hypot(*p.rotor_positions.T), 0.24, rtol=1e-15)
        np.testing.assert_array_equal(p.rotor_spins, [1, -1, 1, -1])
