"""References: closed-form derivatives, vectorized sampling, user-defined references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc import (
    Circle,
    FigureEight,
    FunctionReference,
    Helix,
    Hover,
    LQRController,
    Quadrotor,
    Reference,
    ReferenceSample,
    Step,
    simulate,
)

BUILTIN = [
    Circle(radius=1.5, omega=0.7, centre=(0.5, -1.0), altitude=-2.0, phase=0.3),
    Helix(radius=1.0, omega=-0.5, altitude=-1.0),
    FigureEight(amplitude=2.0, omega=0.4, centre=(1.0, 1.0), altitude=-3.0),
    Hover((1.0, 2.0, -3.0), yaw=0.5),
    Step((1.0, 0.0, -1.0), initial=(0.0, 0.0, 0.0), step_time=2.0),
]
TIMES = np.linspace(0.3, 9.7, 13)


@pytest.mark.parametrize("ref", BUILTIN[:3], ids=["circle", "helix", "figure8"])
def test_velocity_and_acceleration_equal_finite_differences(ref: Reference) -> None:
    h = 1e-4
    s, sp, sm = ref.sample(TIMES), ref.sample(TIMES + h), ref.sample(TIMES - h)
    np.testing.assert_allclose(s.velocity, (sp.position - sm.position) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(s.acceleration, (sp.velocity - sm.velocity) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(s.yaw_rate, (sp.yaw - sm.yaw) / (2 * h), atol=1e-9)


@pytest.mark.parametrize("ref", BUILTIN, ids=["circle", "helix", "figure8", "hover", "step"])
def test_vectorized_sample_equals_per_time_sample(ref: Reference) -> None:
    many = ref.sample(TIMES)
    assert many.position.shape == (TIMES.size, 3) and many.yaw.shape == (TIMES.size,)
    for i, t in enumerate(TIMES):
        one = ref.sample(float(t))
        assert one.position.shape == (3,) and np.ndim(one.yaw) == 0
        for name in ("position", "velocity", "acceleration", "yaw", "yaw_rate"):
            np.testing.assert_allclose(getattr(many, name)[i], getattr(one, name), rtol=0,
                                       atol=1e-15)


def test_circle_and_helix_geometry() -> None:
    c = Circle(radius=2.0, omega=0.5, centre=(1.0, -1.0), altitude=-3.0)
    p = c.sample(TIMES).position
    np.testing.assert_allclose(np.hypot(p[:, 0] - 1.0, p[:, 1] + 1.0), 2.0)
    np.testing.assert_allclose(p[:, 2], -3.0)
    np.testing.assert_allclose(np.linalg.norm(c.sample(TIMES).velocity, axis=1), 1.0)
    h = Helix()  # design erratum 6: 0.1 m/s climb, i.e. z decreasing in NED
    assert h.climb_rate == -0.1
    np.testing.assert_allclose(h.sample(10.0).position[2], -1.0)
    np.testing.assert_allclose(h.sample(0.0).position, [1.0, 0.0, 0.0])


def test_step_switches_at_its_time() -> None:
    s = Step((1.0, 0.0, -1.0), initial=(0.0, 0.0, 0.0), step_time=2.0)
    np.testing.assert_allclose(s.sample(1.999).position, 0.0)
    np.testing.assert_allclose(s.sample(2.0).position, [1.0, 0.0, -1.0])
    np.testing.assert_allclose(s.sample(TIMES).velocity, 0.0)


@pytest.mark.parametrize(
    ("make", "msg"),
    [
        (lambda: Circle(radius=0.0), "radius must be a positive"),
        (lambda: Circle(omega=float("nan")), "omega must be a finite"),
        (lambda: Circle(centre=(1.0, 2.0, 3.0)), "centre must be 2 finite"),  # type: ignore
        (lambda: FigureEight(amplitude=-1.0), "amplitude must be a positive"),
        (lambda: Hover((0.0, float("inf"), 0.0)), "position must be 3 finite"),
        (lambda: Hover(yaw=float("nan")), "yaw must be a finite"),
    ],
)
def test_invalid_reference_parameters(make, msg: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=msg):
        make()


def test_sample_rejects_bad_times() -> None:
    with pytest.raises(ValueError, match="finite"):
        Circle().sample(float("nan"))
    with pytest.raises(ValueError, match="1-D array"):
        Circle().sample(np.zeros((2, 2)))


def test_function_reference_differentiates_numerically() -> None:
    ref = FunctionReference(lambda t: (math.sin(t), t * t, -1.0), yaw=lambda t: 0.1 * t)
    s = ref.sample(np.array([0.5, 1.0]))
    np.testing.assert_allclose(s.velocity[:, 0], np.cos([0.5, 1.0]), atol=1e-7)
    np.testing.assert_allclose(s.velocity[:, 1], [1.0, 2.0], atol=1e-7)
    np.testing.assert_allclose(s.acceleration[:, 1], 2.0, atol=1e-4)
    np.testing.assert_allclose(s.yaw_rate, 0.1, atol=1e-9)
    with pytest.raises(ValueError, match="3 finite numbers"):
        FunctionReference(lambda t: (0.0, 0.0)).sample(0.0)


class _Slanted:
    """A user-defined reference: no subclassing, only ``sample``."""

    def sample(self, t: float | np.ndarray) -> ReferenceSample:
        ts = np.atleast_1d(np.asarray(t, float))
        pos = np.column_stack([0.1 * ts, np.zeros_like(ts), -np.ones_like(ts)])
        vel = np.tile([0.1, 0.0, 0.0], (ts.size, 1))
        acc = np.zeros((ts.size, 3))
        yaw, rate = np.zeros(ts.size), np.zeros(ts.size)
        if np.ndim(t) == 0:
            return ReferenceSample(pos[0], vel[0], acc[0], yaw[0], rate[0])
        return ReferenceSample(pos, vel, acc, yaw, rate)


@pytest.mark.parametrize("ref", [_Slanted(), FunctionReference(lambda t: (0.1 * t, 0.0, -1.0))],
                         ids=["plain-class", "function"])
def test_user_defined_reference_works_in_simulate(ref: Reference) -> None:
    assert isinstance(ref, Reference)  # structural protocol
    quad = Quadrotor()
    x0 = quad.hover_state(position=(0.0, 0.0, -1.0))
    res = simulate(quad, LQRController(dt=0.05), ref, x0, 8.0)
    assert res.exit_reason.value == "completed"
    np.testing.assert_allclose(res.ref_position[-1], [0.8, 0.0, -1.0], atol=1e-9)
    # a ramp is tracked by the LQR (velocity feed-forward in the target state)
    assert abs(res.x[-1, 9] - 0.8) < 0.05


def test_function_reference_vectorises_numpy_functions_with_the_same_numbers() -> None:
    from quadmpc.references import Circle

    circle = Circle(radius=2.0, omega=0.5)
    vec = FunctionReference(lambda t: (2 * np.cos(0.5 * t), 2 * np.sin(0.5 * t), 0.0))
    loop = FunctionReference(lambda t: (2 * math.cos(0.5 * t), 2 * math.sin(0.5 * t), 0.0))
    cols = FunctionReference(lambda t: np.array([2 * np.cos(0.5 * t), 2 * np.sin(0.5 * t),
                                                 0.0 * t]))
    ts = 1.0 + 0.05 * np.arange(21)
    want = circle.sample(ts)
    for ref in (vec, loop, cols):
        s = ref.sample(ts)
        np.testing.assert_allclose(s.position, want.position, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.velocity, want.velocity, atol=1e-7)
        np.testing.assert_allclose(s.acceleration, want.acceleration, atol=1e-5)
    assert vec.__dict__["_layouts"]["position"] == "rows"
    assert loop.__dict__["_layouts"]["position"] == "loop"  # math.cos: one call per time
    assert cols.__dict__["_layouts"]["position"] == "cols"
    np.testing.assert_allclose(vec.sample(1.0).position, want.position[0], atol=1e-12)


def test_function_reference_uses_an_analytic_yaw_rate_when_given() -> None:
    ref = FunctionReference(lambda t: (0.0, 0.0, -1.0), yaw=lambda t: 0.3 * t * t,
                            yaw_rate=lambda t: 0.6 * t)
    s = ref.sample(np.array([0.5, 2.0]))
    np.testing.assert_array_equal(s.yaw_rate, [0.3, 1.2])
    with pytest.raises(ValueError, match="yaw_rate"):
        FunctionReference(lambda t: (0.0, 0.0, 0.0), yaw_rate=lambda t: math.nan).sample(0.0)


# ---------------------------------------------------------------- in-place horizon sampling
IN_PLACE = [BUILTIN[0], BUILTIN[1], BUILTIN[3], BUILTIN[4],
            Circle(radius=2.0, omega=1.3, yaw=-2.5, climb_rate=0.2)]


@pytest.mark.parametrize("ref", IN_PLACE, ids=lambda r: type(r).__name__)
def test_sample_into_writes_the_numbers_of_sample_bit_for_bit(ref: Reference) -> None:
    from quadmpc.references import horizon_sampler

    fill = horizon_sampler(ref)
    assert fill is not None
    for t0 in (0.0, 1.95, 37.3):
        ts = t0 + np.arange(21) * 0.05
        buf = np.full((21, 33), np.nan)  # a strided (K, 11) view, as the MPC's buffer
        out = buf[:, :11]
        assert fill(ts, out) is True  # constant yaw
        s = ref.sample(ts)
        want = np.column_stack([s.position, s.velocity, s.acceleration, s.yaw, s.yaw_rate])
        assert np.array_equal(out.view(np.int64), want.view(np.int64))  # bits, incl. ±0
        assert np.isnan(buf[:, 11:]).all()  # nothing written outside
        part = np.full((21, 11), np.nan)
        fill(ts, part, False)  # position and yaw only
        assert np.array_equal(part[:, [0, 1, 2, 9]], want[:, [0, 1, 2, 9]])
        assert np.isnan(part[:, 3:9]).all() and np.isnan(part[:, 10]).all()
        one = np.full((1, 11), np.nan)  # one time, position and yaw (paper mode)
        fill(ts[:1], one, False)
        assert np.array_equal(one[:, [0, 1, 2, 9]], want[:1, [0, 1, 2, 9]])


def test_horizon_sampler_only_where_sample_and_sample_into_agree() -> None:
    from dataclasses import dataclass

    from quadmpc.references import horizon_sampler

    @dataclass(frozen=True)
    class Shifted(Circle):  # overrides sample only: its parent's sample_into would be wrong
        def sample(self, t):  # type: ignore[no-untyped-def,override]
            s = super().sample(t)
            return ReferenceSample(s.position + 1.0, s.velocity, s.acceleration, s.yaw,
                                   s.yaw_rate)

    assert horizon_sampler(Shifted()) is None
    assert horizon_sampler(FunctionReference(lambda t: (t, 0.0, 0.0))) is None
    assert horizon_sampler(FigureEight()) is None
    assert horizon_sampler(Helix()) is not None  # inherits both from Circle


# ---------------------------------------------------------------- horizon as a fixed basis
@pytest.mark.parametrize("ref", [Circle(), Helix(), Circle(radius=2.0, omega=1.3, yaw=-2.5,
                                                            climb_rate=0.2, phase=0.7,
                                                            centre=(1.0, -2.0), altitude=-3.0),
                                 Hover((1.0, 2.0, -3.0), yaw=0.4)],
                         ids=lambda r: type(r).__name__)
def test_linear_horizon_reproduces_sample_to_rounding(ref: Reference) -> None:
    from quadmpc.references.linear_map import linear_horizon

    offsets = np.arange(21) * 0.05
    got = linear_horizon(ref, offsets)
    assert got is not None
    B, feat = got
    q = np.zeros(B.shape[0])
    for t0 in (0.0, 1.95, 37.3, 600.0):
        feat(t0, q)
        lin = np.tensordot(q, B, axes=1)  # (K, 11)
        s = ref.sample(t0 + offsets)
        want = np.column_stack([s.position, s.velocity, s.acceleration, s.yaw, s.yaw_rate])
        scale = 1.0 + np.abs(want).max()
        np.testing.assert_allclose(lin, want, rtol=0.0, atol=1e-12 * scale)


def test_linear_horizon_only_where_the_class_defines_it_and_not_for_a_step() -> None:
    from dataclasses import dataclass

    from quadmpc.references.linear_map import linear_horizon

    @dataclass(frozen=True)
    class Shifted(Circle):  # overrides sample only: its parent's basis would be wrong
        def sample(self, t):  # type: ignore[no-untyped-def,override]
            return super().sample(t)

    off = np.arange(5) * 0.1
    assert linear_horizon(Shifted(), off) is None
    assert linear_horizon(FigureEight(), off) is None
    assert linear_horizon(FunctionReference(lambda t: (t, 0.0, 0.0)), off) is None
    assert linear_horizon(Hover((1.0, 0.0, 0.0), initial=(0.0, 0.0, 0.0), step_time=1.0),
                          off) is None  # a step is not linear in time
    assert linear_horizon(Helix(), off) is not None
