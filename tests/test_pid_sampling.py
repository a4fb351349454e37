"""The cascaded PID's fast paths give the numbers of the plain ones, bit for bit.

Built-in references are sampled through ``sample_into``, :data:`~quadmpc.control.pid_sampling.AHEAD`
grid steps at once; any other reference, or a time off the grid, through ``sample``. The
step record is built when asked for; replaced settings take effect at the next step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from quadmpc import Quadrotor, simulate
from quadmpc.control.base import StepInfo
from quadmpc.control.pid import CascadedPID
from quadmpc.control.pid_sampling import AHEAD
from quadmpc.pid_gains import PIDSettings, preset_gains
from quadmpc.references import Circle, Helix, Hover, ReferenceSample
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.world import perturbed_plant, perturbed_world
from quadmpc.world.disturbances import ModelMismatch, Perturbation
from quadmpc.world.forces import Wind

PRM = QuadrotorParams()
DT = 0.05


class SampleOnly:
    """A reference seen through ``sample`` alone (no ``sample_into``)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def sample(self, t: Any) -> ReferenceSample:
        return self.inner.sample(t)  # type: ignore[no-any-return]


def _settings(**kw: Any) -> PIDSettings:
    p, a, m = preset_gains("tuned")
    return PIDSettings(p, a, m, **kw)


def _fly(ref: Any, times: np.ndarray, settings: PIDSettings) -> list[tuple[bytes, StepInfo]]:
    """Steps at ``times`` from a state that wanders (a deterministic sequence)."""
    ctrl = CascadedPID(PRM, DT, settings)
    rng = np.random.default_rng(5)
    out = []
    for t in times.tolist():
        x = np.concatenate([0.3 * rng.normal(size=6), rng.normal(size=6)])
        u = ctrl.step(t, x, ref)
        out.append((u.tobytes(), ctrl.info))
    return out


REFS = [Circle(1.0, 0.8, (0.3, -0.2), -2.0, phase=0.4, yaw=0.7), Helix(),
        Hover((0.5, -0.5, -1.5), 3.0, initial=(0.0, 0.0, -1.0), step_time=2.5)]


@pytest.mark.parametrize("ref", REFS, ids=lambda r: type(r).__name__)
@pytest.mark.parametrize("grid", ["on", "off"])
def test_built_in_references_give_the_numbers_of_sample(ref: Any, grid: str) -> None:
    """On the grid ``k dt`` (as in the simulator: several sampling windows, a jump back to
    an earlier time) and off it, with the reference acceleration and yaw rate fed forward."""
    k = np.concatenate([np.arange(2 * AHEAD + 9), np.arange(5, 20), [400, 401, 3]])
    times = k * DT if grid == "on" else k * DT + 0.0123
    st = _settings(feedforward=True)
    fast, plain = _fly(ref, times, st), _fly(SampleOnly(ref), times, st)
    assert [u for u, _ in fast] == [u for u, _ in plain]
    assert [i.extra for _, i in fast] == [i.extra for _, i in plain]
    probe = CascadedPID(PRM, DT, st)
    probe.step(float(times[1]), np.zeros(12), ref)
    assert probe._sample.ahead == (AHEAD if grid == "on" else 0)  # sampled ahead on the grid


def test_a_perturbed_flight_is_the_same_through_either_reference_path() -> None:
    ref = Circle(1.0, 0.8, (0.0, 0.0), -2.0)
    pert = Perturbation(wind=Wind((3.0, -2.0, 0.0), (0.8, 0.8, 0.4), 2.0, 0.3, True, 11),
                        mismatch=ModelMismatch(1.15, (0.85, 1.1, 0.9)), seed=3)
    x0 = np.zeros(12)
    x0[9:12] = (1.8, -0.6, -1.5)
    runs = []
    for r in (ref, SampleOnly(ref)):
        res = simulate(perturbed_plant(pert, PRM), CascadedPID(PRM, DT, _settings()), r, x0,
                       8.0, world=perturbed_world(pert))
        runs.append((res.x.tobytes(), res.u_cmd.tobytes()))
    assert runs[0] == runs[1]


def test_the_step_record_is_built_once_per_step_and_reset_clears_it() -> None:
    ctrl = CascadedPID(PRM, DT)
    assert ctrl.info == StepInfo()
    x = Quadrotor(PRM).hover_state()
    ctrl.step(0.0, x, Hover((5.0, 0.0, 0.0)))  # saturates the tilt
    info = ctrl.info
    assert ctrl.info is info and info.status == "ok" and info.saturated
    assert info.extra["saturation"] == sorted(info.extra["saturation"])
    assert info.extra["saturation_counts"]["tilt"] == 1 and info.step_time_s > 0
    assert type(info) is StepInfo and info.qps is None and info.u_plan is None
    assert math.isnan(info.qp_time_s)  # an explicit law: no QP
    np.testing.assert_array_equal(info.command, ctrl.step(DT, x, Hover((5.0, 0.0, 0.0))))
    info = ctrl.info
    ctrl.step(2 * DT, x, Hover((5.0, 0.0, 0.0)))
    assert ctrl.info is not info and ctrl.info.extra["saturation_counts"]["tilt"] == 3
    assert info.extra["saturation_counts"]["tilt"] == 2  # the earlier record is kept as it was
    ctrl.reset()
    assert ctrl.info == StepInfo()


def test_replaced_settings_take_effect_at_the_next_step() -> None:
    x = Quadrotor(PRM).hover_state()
    x[9] = 0.7
    ref = Hover((0.0, 0.0, 0.0))
    table3, tuned = PIDSettings(), _settings(tilt_max=0.3)
    ctrl = CascadedPID(PRM, DT, table3)
    ctrl.settings = tuned
    ctrl.reset()
    fresh = CascadedPID(PRM, DT, tuned)
    for k in range(5):
        assert ctrl.step(k * DT, x, ref).tobytes() == fresh.step(k * DT, x, ref).tobytes()


class Fixed:
    """A reference at one position with the given velocity (another path than the built-ins)."""

    def __init__(self, position: Any, velocity: Any = (0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
        self.s = ReferenceSample(np.array(position, float), np.array(velocity, float),
                                 np.zeros(3), np.float64(yaw), np.float64(0.0))

    def sample(self, t: Any) -> ReferenceSample:
        return self.s


@pytest.mark.parametrize(("position", "velocity", "yaw", "match"), [
    ((np.nan, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, "not finite"),
    ((0.0, 0.0, 0.0), (0.0, np.inf, 0.0), 0.0, "not finite"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.nan, "not finite"),
    ((1e308, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, "magnitude 1e"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, -2e6), 0.0, "magnitude 2e"),
])
def test_a_reference_out_of_range_is_refused(position: Any, velocity: Any, yaw: float,
                                             match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CascadedPID(PRM, DT).step(0.0, np.zeros(12), Fixed(position, velocity, yaw))


def test_entries_within_the_bound_are_accepted_whatever_their_sum() -> None:
    u = CascadedPID(PRM, DT).step(0.0, np.zeros(12), Fixed((9e5, -9e5, 9e5), (9e5, 9e5, 0.0)))
    assert np.all(np.isfinite(u))


def test_the_yaw_priority_is_skipped_only_where_it_leaves_the_input_as_it_is() -> None:
    """Around and beyond the rotor limits: wherever ``clear`` says the clip can be skipped,
    the clip itself returns False and leaves ``u`` bit for bit; near the limits it runs."""
    from quadmpc.control.pid_mapping import YawPriority

    quad = Quadrotor(PRM)
    yp = YawPriority(PRM)
    rng = np.random.default_rng(11)
    w_max2 = PRM.omega_max**2
    skipped = ran = 0
    for _ in range(4000):
        w = rng.uniform(-0.05, 1.05, 4) * w_max2  # rotors from below zero to above ω_max²
        if rng.random() < 0.2:
            w[rng.integers(4)] = rng.choice([1e-7, 1 - 1e-7, 2e-6, 1 - 2e-6]) * w_max2
        u = (quad.mixing @ w).tolist()
        w2 = (quad.mixing_inverse @ np.array(u)).tolist()
        if yp.clear(w2):
            skipped += 1
            v = list(u)
            assert yp(v) is False and v == u
        else:
            ran += 1
    assert skipped > 1000 and ran > 1000
