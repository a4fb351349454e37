"""QuadrotorParams: defaults (design erratum 5) and validation naming the field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from quadmpc import QuadrotorParams

FIELDS = ("m", "Ix", "Iy", "Iz", "b", "d", "L", "g", "omega_max", "motor_tau")


def test_defaults_are_bresciani_with_our_rotor_limit() -> None:
    p = QuadrotorParams()
    assert (p.m, p.Ix, p.Iy, p.Iz, p.b, p.d, p.L, p.g) == (
        1.0, 8.1e-3, 8.1e-3, 14.2e-3, 54.2e-6, 1.1e-6, 0.24, 9.81)
    assert p.omega_max == 400.0
    assert p.motor_tau is None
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
    p = QuadrotorParams(m=1.2)
    assert QuadrotorParams(**p.to_dict()) == p
