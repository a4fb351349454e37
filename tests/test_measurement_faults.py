"""Measurement faults survived: NaN dropouts, outliers, complex and out-of-range states.

The guard's prediction is checked against closed forms and the model, its screening against
hand-made measurements, and the closed loop (``quadmpc.sim.simulate`` with a ``measurement``
hook injecting the fault) with quadmpc's LQR, DecoupledMPC and OffsetFreeMPC: every faulted
run completes and tracks as well as the fault-free run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from quadmpc import Circle, Hover, Quadrotor, QuadrotorParams, World, simulate
from quadmpc.control.base import StepInfo
from quadmpc.control.faults import MeasurementGuard
from quadmpc.control.lqr import LQRController
from quadmpc.control.measurement import FALLBACK_HOVER, MeasurementLostError
from quadmpc.control.mpc import DecoupledMPC, OffsetFreeMPC
from quadmpc.control.plausibility import PlausibilityBounds, predict_state
from quadmpc.references import Reference
from quadmpc.vehicles.model import PSI, VX, X, Z

PRM = QuadrotorParams()
DT = 0.05
PLANT = Quadrotor(PRM)
CIRCLE = Circle()
X0 = np.zeros(12)
X0[X:Z + 1] = CIRCLE.sample(0.0).position
T_FINAL = 6.0
K_FAULT = 40  # faults start at t = 2 s


class Recorder:
    """A fake controller: hover input, and a log of the states it was handed."""

    def __init__(self) -> None:
        self.dt = DT
        self.params = PRM
        self.seen: list[np.ndarray] = []
        self._info = StepInfo()

    def reset(self) -> None:
        self.seen = []

    @property
    def info(self) -> StepInfo:
        return self._info

    def step(self, t: float, x: np.ndarray, reference: Reference) -> np.ndarray:
        self.seen.append(np.array(x))
        return PLANT.hover_input()


def _rk4_numpy(x: np.ndarray, u: np.ndarray, dt: float, n: int) -> np.ndarray:
    h = dt / n
    for _ in range(n):
        k1 = PLANT.f(x, u)
        k2 = PLANT.f(x + h / 2 * k1, u)
        k3 = PLANT.f(x + h / 2 * k2, u)
        k4 = PLANT.f(x + h * k3, u)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


# ---------------------------------------------------------------------- closed forms
def test_prediction_closed_forms_and_model_agreement() -> None:
    hover = PLANT.hover_state(position=(1.0, -2.0, -3.0), yaw=0.7)
    assert np.array_equal(predict_state(PRM, hover, PLANT.hover_input(), DT), hover)
    # free fall from rest (zero thrust): RK4 is exact on the polynomial v = g t, z = g t²/2
    x = predict_state(PRM, np.zeros(12), np.zeros(4), 0.2, 3)
    assert x[VX + 2] == pytest.approx(PRM.g * 0.2, rel=1e-14)
    assert x[Z] == pytest.approx(PRM.g * 0.2**2 / 2, rel=1e-14)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x0 = rng.normal(0, 0.3, 12)
        u = PLANT.hover_input() + rng.normal(0, 0.5, 4)
        assert np.allclose(predict_state(PRM, x0, u, DT, 2), _rk4_numpy(x0, u, DT, 2),
                           rtol=1e-12, atol=1e-13)
    assert np.all(np.isnan(predict_state(PRM, np.full(12, 1e308), np.full(4, 1e308), DT)))


def _predict_lists(x: np.ndarray, u: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """The guard's former prediction: RK4 of eqs 3-6 on lists, one stage per call."""
    Ix, Iy, Iz, m, g = PRM.Ix, PRM.Iy, PRM.Iz, PRM.m, PRM.g
    cx, cy, cz = (Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz
    ft, tx, ty, tz = (float(v) for v in u)

    def f(s: list[float]) -> list[float]:
        phi, th, psi, p, q, r, vx, vy, vz = s[:9]
        cf, sf, ct, st, tt = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th), \
            math.tan(th)
        cp, sp = math.cos(psi), math.sin(psi)
        a = ft / m
        return [p + r * cf * tt + q * sf * tt, q * cf - r * sf, r * cf / ct + q * sf / ct,
                cx * r * q + tx / Ix, cy * p * r + ty / Iy, cz * p * q + tz / Iz,
                -a * (sf * sp + cf * cp * st), -a * (cf * sp * st - cp * sf),
                g - a * (ct * cf), vx, vy, vz]

    h = dt / substeps
    xs: list[float] = x.tolist()
    for _ in range(substeps):
        k1 = f(xs)
        k2 = f([a + h / 2 * b for a, b in zip(xs, k1, strict=True)])
        k3 = f([a + h / 2 * b for a, b in zip(xs, k2, strict=True)])
        k4 = f([a + h * b for a, b in zip(xs, k3, strict=True)])
        xs = [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
              for a, b1, b2, b3, b4 in zip(xs, k1, k2, k3, k4, strict=True)]
    return np.array(xs)


def test_prediction_is_bit_for_bit_the_classical_scheme_on_lists() -> None:
    """The written-out stages evaluate RK4 in the order of a list RK4 of the model."""
    rng = np.random.default_rng(11)
    for k in range(300):
        x0 = rng.normal(0, [0.5] * 3 + [2.0] * 3 + [3.0] * 3 + [5.0] * 3)
        u = PLANT.hover_input() * rng.uniform(0, 2) + rng.normal(0, [2.0, 0.3, 0.3, 0.05])
        n = 1 + k % 4
        np.testing.assert_array_equal(predict_state(PRM, x0, u, DT, n),
                                      _predict_lists(x0, u, DT, n))


def test_bounds_for_the_vehicle() -> None:
    b = PlausibilityBounds.for_vehicle(PRM)
    w2 = PRM.omega_max**2
    assert b.max_accel == pytest.approx(2 * (4 * PRM.b * w2 / PRM.m + PRM.g))
    assert b.max_angular_accel == pytest.approx(2 * PRM.b * PRM.L * w2 / PRM.Ix)
    a = b.allowance(DT, 0.0)
    assert a[X] == pytest.approx(b.max_speed * DT + b.position_noise)
    assert a[0] == pytest.approx(3 * b.max_rate * DT + b.angle_noise)
    for bad in (0.0, -1.0, math.nan, math.inf, True):
        with pytest.raises(ValueError, match="max_speed"):
            PlausibilityBounds(max_speed=bad)
    with pytest.raises(TypeError, match="params"):
        PlausibilityBounds.for_vehicle({"m": 1.0})  # type: ignore[arg-type]


# ------------------------------------------------------------------------- screening
def _guard(**kw: Any) -> tuple[MeasurementGuard, Recorder]:
    rec = Recorder()
    return MeasurementGuard(rec, **kw), rec


REF = Hover(position=(0.0, 0.0, -1.0))
HOVER_X = PLANT.hover_state(position=(0.0, 0.0, -1.0))


def test_quick_screen_agrees_with_the_full_rule_at_the_thresholds() -> None:
    """The float screen (with or without computing the prediction) passes a measurement
    exactly when the rule finds nothing wrong, from calm and from violent states."""
    rng = np.random.default_rng(5)
    seen = {True: 0, False: 0}
    quick_without_prediction = 0
    for k in range(3000):
        if k % 300 == 0:  # a new state acted on: calm, fast-rotating, or steeply pitched
            guard, _ = _guard()
            x_acted = HOVER_X.copy()
            if k:
                x_acted[:6] = np.clip(rng.normal(0, [0.3, 0.3 * (k // 600), 1.0, 3, 3, 3])
                                      * (1 + 4 * (k // 1500)), -np.r_[1, 1.4, 3, 30, 30, 30],
                                      np.r_[1, 1.4, 3, 30, 30, 30])
            guard.step(0.0, x_acted, REF)
            pend = guard._pending
            assert pend is not None
            pred = guard._prediction()
            if pred is None:
                continue
        guard._held = k % 3
        allow = guard.bounds.allowance((guard._held + 1) * DT, float(pred[1]))
        x = pred + allow * rng.uniform(-1.05, 1.05, 12) * (rng.random(12) < 0.3)
        if k % 7 == 0:
            x[rng.integers(12)] = rng.choice([np.nan, np.inf, -np.inf, 50.0, 2e4, 1.5708])
        if k % 11 == 0:  # exactly on an allowance edge
            i = int(rng.integers(12))
            x[i] = pred[i] + allow[i]
        guard._pending, guard._pred, guard._pred_list = pend, None, None
        quick = guard._plausible(x.tolist())
        quick_without_prediction += quick and guard._pred is None
        guard._pending, guard._pred, guard._pred_list = pend, None, None
        assert quick == (guard._diagnose(x)[0] is None), x
        seen[quick] += 1
    assert min(seen.values()) > 300 and quick_without_prediction > 300


def test_prediction_reach_bounds_every_prediction() -> None:
    """``prediction_reach`` bounds how far the prediction moves, on calm and violent states
    (and declines where the rates or the pitch are too large to bound)."""
    from quadmpc.control.plausibility import prediction_reach

    rng = np.random.default_rng(9)
    bounded = 0
    for k in range(2000):
        scale = 10.0 ** rng.uniform(-2, 1.5)
        x0 = rng.normal(0, [0.5, 0.5, 2.0, 1, 1, 1, 3, 3, 3, 5, 5, 5]) * \
            np.r_[np.ones(3), scale * np.ones(3), np.ones(6)]
        x0[1] = rng.uniform(-1.45, 1.45) if k % 4 == 0 else x0[1]
        u = (PLANT.hover_input() * rng.uniform(0, 2.5)
             + rng.normal(0, [3.0, 0.5, 0.5, 0.1]) * rng.uniform(0, 2))
        dt = float(rng.choice([0.01, 0.05, 0.2]))
        reach = prediction_reach(PRM, x0.tolist(), u.tolist(), dt)
        if reach is None:
            continue
        bounded += 1
        for n in (1, 2, 5):
            moved = np.abs(predict_state(PRM, x0, u, dt, n) - x0)
            assert np.all(moved <= np.array(reach)), (k, n, moved - np.array(reach))
    assert 500 < bounded < 2000



def _surely_within_by_definition(bounds: PlausibilityBounds, xm: list[float], x: list[float],
                                 u: list[float], dt: float, elapsed: float) -> bool:
    """``|x_meas − x| + prediction_reach ≤ allowance`` per component (θ = 0 allowance, shrunk
    by a relative 1e-9), as lists."""
    from quadmpc.control.plausibility import prediction_reach

    reach = prediction_reach(PRM, x, u, dt)
    if reach is None:
        return False
    b, lim = bounds, 1 - 1e-9
    allow = [(b.max_rate * 3.0 * elapsed + b.angle_noise) * lim,
             (b.max_angular_accel * elapsed + b.rate_noise) * lim,
             (b.max_accel * elapsed + b.velocity_noise) * lim,
             (b.max_speed * elapsed + b.position_noise) * lim]
    return all(abs(m - v) + e <= allow[i // 3]
               for i, (m, v, e) in enumerate(zip(xm, x, reach, strict=True)))


def test_reach_test_decides_as_its_definition() -> None:
    """``surely_within`` (the guard's ``ReachTest``, the reach compared as it is formed)
    decides exactly as ``|x_meas − x| + prediction_reach ≤ allowance`` on every input: random
    calm and violent states, measurements near and on the allowance edges, NaN."""
    from quadmpc.control.plausibility import ReachTest, prediction_reach, surely_within

    rng = np.random.default_rng(21)
    bounds = PlausibilityBounds.for_vehicle(PRM)
    tests = {dt: ReachTest(bounds, PRM, dt) for dt in (0.01, 0.05, 0.2)}
    seen = {True: 0, False: 0}
    for k in range(4000):
        scale = 10.0 ** rng.uniform(-2, 1.5)
        x0 = rng.normal(0, [0.5, 0.5, 2.0, 1, 1, 1, 3, 3, 3, 5, 5, 5]) * \
            np.r_[np.ones(3), scale * np.ones(3), np.ones(6)]
        u = (PLANT.hover_input() * rng.uniform(0, 2.5)
             + rng.normal(0, [3.0, 0.5, 0.5, 0.1]) * rng.uniform(0, 2))
        dt = float(rng.choice([0.01, 0.05, 0.2]))
        elapsed = dt * int(rng.integers(1, 4))
        xm = x0 + rng.normal(0, 1, 12) * 10.0 ** rng.uniform(-4, 0)
        reach = prediction_reach(PRM, x0.tolist(), u.tolist(), dt)
        if reach is not None and k % 3 == 0:  # put one component on its allowance edge
            i = int(rng.integers(12))
            allow = tests[dt].allowances(elapsed)[min(i // 3, 3)]
            xm[i] = x0[i] + (allow - reach[i]) * rng.choice([1.0, -1.0])
        if k % 500 == 0:
            xm[int(rng.integers(12))] = np.nan
        args = (xm.tolist(), x0.tolist(), u.tolist())
        want = _surely_within_by_definition(bounds, *args, dt, elapsed)
        assert tests[dt].surely_within(*args, elapsed) is want, k
        assert surely_within(bounds, PRM, *args, dt, elapsed) is want, k
        seen[want] += 1
    assert min(seen.values()) > 800


@pytest.mark.parametrize(("bad", "reason"), [
    (np.full(12, np.nan), "non_finite"),
    (np.where(np.arange(12) == 4, np.inf, HOVER_X), "non_finite"),
    (HOVER_X + 1j * (np.arange(12) == 9), "complex"),
    (np.where(np.arange(12) == VX, 100.0, HOVER_X), "out_of_range"),
    (np.where(np.arange(12) == 1, math.pi / 2, HOVER_X), "out_of_range"),
    (np.where(np.arange(12) == X, 100.0, HOVER_X), "jump"),
    (np.where(np.arange(12) == X, 1e308, HOVER_X), "out_of_range"),
])
def test_implausible_measurements_are_replaced_by_the_prediction(bad: np.ndarray,
                                                                 reason: str) -> None:
    g, rec = _guard()
    g.reset()
    g.step(0.0, HOVER_X, REF)
    g.step(DT, bad, REF)
    assert g.last_flag.reason == reason and g.last_flag.action == "predicted"
    assert g.last_flag.held_steps == 1 and not g.last_flag.accepted
    assert np.allclose(rec.seen[-1], HOVER_X, rtol=0, atol=1e-12)  # hover predicts hover
    assert g.info.extra["measurement"]["reason"] == reason
    g.step(2 * DT, HOVER_X, REF)  # a good measurement again is passed on
    assert g.last_flag.action == "measured" and g.counts == {"measured": 2, "predicted": 1,
                                                             reason: 1}


@pytest.mark.parametrize("good", [
    HOVER_X + np.r_[np.zeros(9), 0.2, -0.2, 0.25],  # position noise within the allowance
    np.where(np.arange(12) == PSI, 2 * math.pi, HOVER_X),  # the same yaw, wrapped
    HOVER_X + 0j,  # complex dtype, zero imaginary parts
])
def test_plausible_measurements_pass_unchanged(good: np.ndarray) -> None:
    g, rec = _guard()
    g.reset()
    g.step(0.0, HOVER_X, REF)
    g.step(DT, good, REF)
    assert g.last_flag.action == "measured"
    assert np.array_equal(rec.seen[-1], np.real(good))


def test_first_step_without_measurement_and_shape_errors() -> None:
    g, _ = _guard()
    g.reset()
    with pytest.raises(MeasurementLostError, match="no earlier state"):
        g.step(0.0, np.full(12, np.nan), REF)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        g.step(0.0, np.zeros(3), REF)
    for kw, err in (({"max_hold_steps": -1}, ValueError), ({"max_hold_steps": 1.5}, ValueError),
                    ({"on_exhausted": "land"}, ValueError), ({"substeps": 0}, ValueError),
                    ({"params": {"m": 1}}, TypeError)):
        with pytest.raises(err):
            MeasurementGuard(Recorder(), **kw)
    with pytest.raises(TypeError, match="controller protocol"):
        MeasurementGuard(object())  # type: ignore[arg-type]


def test_wrapper_delegates_to_the_controller() -> None:
    inner = OffsetFreeMPC(DecoupledMPC(PRM, DT))
    g = MeasurementGuard(inner)
    assert g.dt == DT and g.params is inner.params
    assert set(g.disturbance_estimate) == set(inner.disturbance_estimate)  # from the inner
    assert not hasattr(MeasurementGuard(LQRController(PRM, DT)), "observe_rotor_speeds")


# ----------------------------------------------------------------------- closed loop
CONTROLLERS = {
    "lqr": lambda: LQRController(PRM, DT),
    "mpc": lambda: DecoupledMPC(PRM, DT),
}


def _dropout(n: int, start: int = K_FAULT) -> Any:
    def meas(t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.full(12, np.nan) if start <= round(t / DT) < start + n else x
    return meas


def _outlier(t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if round(t / DT) == K_FAULT:
        x = x.copy()
        x[X] += 100.0  # one 100 m position outlier at t = 2 s
    return x


_CLEAN: dict[str, float] = {}


def _clean_rmse(name: str) -> float:
    if name not in _CLEAN:
        r = simulate(PLANT, CONTROLLERS[name](), CIRCLE, X0, T_FINAL, DT)
        _CLEAN[name] = r.metrics["rmse"]["xyz"]
    return _CLEAN[name]


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_fault_free_runs_are_bit_identical_with_the_guard(name: str) -> None:
    plain = simulate(PLANT, CONTROLLERS[name](), CIRCLE, X0, T_FINAL, DT)
    guard = MeasurementGuard(CONTROLLERS[name]())
    wrapped = simulate(PLANT, guard, CIRCLE, X0, T_FINAL, DT)
    assert np.array_equal(plain.x, wrapped.x) and np.array_equal(plain.u_cmd, wrapped.u_cmd)
    assert guard.counts == {"measured": len(plain.status)}


@pytest.mark.parametrize("name", list(CONTROLLERS))
@pytest.mark.parametrize("n", [1, 5, 20])
def test_nan_dropouts_are_survived(name: str, n: int) -> None:
    with pytest.raises(ValueError, match="non-finite"):  # without the guard the run is lost
        simulate(PLANT, CONTROLLERS[name](), CIRCLE, X0, T_FINAL, DT,
                 world=World(measurement=_dropout(n)))
    guard = MeasurementGuard(CONTROLLERS[name]())
    r = simulate(PLANT, guard, CIRCLE, X0, T_FINAL, DT, world=World(measurement=_dropout(n)))
    assert r.exit_reason.value == "completed"
    assert r.metrics["rmse"]["xyz"] == pytest.approx(_clean_rmse(name), abs=1e-3)
    assert guard.counts["predicted"] == guard.counts["non_finite"] == n
    held = [f.held_steps for f in guard.history[K_FAULT:K_FAULT + n]]
    assert held == list(range(1, n + 1))
    assert guard.history[K_FAULT + n].action == "measured"


@pytest.mark.parametrize("name", ["lqr", "mpc", "offset_free"])
def test_one_100_m_outlier_is_ignored(name: str) -> None:
    make = {**CONTROLLERS, "offset_free": lambda: OffsetFreeMPC(DecoupledMPC(PRM, DT))}[name]
    clean = simulate(PLANT, make(), CIRCLE, X0, T_FINAL, DT)
    guard = MeasurementGuard(make())
    r = simulate(PLANT, guard, CIRCLE, X0, T_FINAL, DT, world=World(measurement=_outlier))
    assert r.exit_reason.value == "completed"
    assert np.max(np.abs(r.x - clean.x)) < 1e-9  # the outlier never reached the controller
    assert guard.counts == {"measured": len(r.status) - 1, "predicted": 1, "jump": 1}


def test_dropout_longer_than_the_bound_raises_a_clear_error() -> None:
    guard = MeasurementGuard(DecoupledMPC(PRM, DT), max_hold_steps=20)
    with pytest.raises(MeasurementLostError, match="21 consecutive steps"):
        simulate(PLANT, guard, CIRCLE, X0, T_FINAL, DT, world=World(measurement=_dropout(21)))


def test_hover_fallback_then_resync() -> None:
    x0 = HOVER_X.copy()
    guard = MeasurementGuard(LQRController(PRM, DT), max_hold_steps=5, on_exhausted="hover")
    r = simulate(PLANT, guard, REF, x0, 4.0, DT, world=World(measurement=_dropout(30)))
    assert r.exit_reason.value == "completed"
    c = guard.counts
    assert (c["predicted"], c["hover"], c["resync"]) == (5, 25, 1)
    assert r.fallback.count(FALLBACK_HOVER) == 25
    assert np.all(r.u_cmd[K_FAULT + 5:K_FAULT + 30] == PLANT.hover_input())
    assert np.max(np.abs(r.x[:, X:Z + 1] - np.array([0.0, 0.0, -1.0]))) < 1e-6


def test_persistent_sensor_offset_is_accepted_after_the_bound() -> None:
    # the position source re-zeroes by 50 m, a real lasting change: held for the bound, then
    # the guard trusts the sensor again
    g, rec = _guard(max_hold_steps=8)
    g.reset()
    shifted = HOVER_X + 50.0 * (np.arange(12) == X)
    for k in range(20):
        g.step(k * DT, HOVER_X if k < 5 else shifted, REF)
    actions = [f.action for f in g.history]
    assert actions == ["measured"] * 5 + ["predicted"] * 8 + ["resync"] + ["measured"] * 6
    assert np.array_equal(rec.seen[13], shifted) and np.array_equal(rec.seen[-1], shifted)
    assert g.counts["jump"] == 9


def test_a_moderate_offset_is_accepted_once_it_is_plausible() -> None:
    # 5 m is more than 20 m/s moves in one sample but not in 0.25 s: the allowance grows with
    # the time since the last accepted measurement
    g, _ = _guard(max_hold_steps=20)
    g.reset()
    shifted = HOVER_X + 5.0 * (np.arange(12) == X)
    for k in range(12):
        g.step(k * DT, HOVER_X if k < 2 else shifted, REF)
    b = g.bounds
    n_held = math.ceil((5.0 - b.position_noise) / (b.max_speed * DT)) - 1
    assert [f.action for f in g.history[2:2 + n_held + 1]] == ["predicted"] * n_held + \
        ["measured"]


def test_position_noise_is_not_flagged() -> None:
    def noisy(t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        x = x.copy()
        x[X:Z + 1] += rng.normal(0.0, 0.05, 3)
        return x

    guard = MeasurementGuard(DecoupledMPC(PRM, DT))
    r = simulate(PLANT, guard, CIRCLE, X0, T_FINAL, DT, world=World(measurement=noisy, seed=1))
    assert r.exit_reason.value == "completed"
    assert guard.counts == {"measured": len(r.status)}


def test_hostile_measurement_streams_never_reach_the_controller() -> None:
    from hypothesis import given, settings
    from hypothesis import strategies as st

    entry = st.one_of(st.floats(), st.floats(-1e3, 1e3), st.just(0.0))
    meas = st.one_of(st.lists(entry, min_size=12, max_size=12).map(np.array),
                     st.just(HOVER_X), st.just(HOVER_X + 1j))
    tried = 0

    @settings(max_examples=150, derandomize=True, database=None, deadline=None)
    @given(st.lists(meas, min_size=1, max_size=30))
    def prop(stream: list[np.ndarray]) -> None:
        nonlocal tried
        tried += 1
        g, rec = _guard(max_hold_steps=3, on_exhausted="hover")
        g.reset()
        g.step(0.0, HOVER_X, REF)
        for k, x in enumerate(stream, start=1):
            u = g.step(k * DT, x, REF)
            assert u.shape == (4,) and np.all(np.isfinite(u))
        for seen in rec.seen:  # the controller only ever saw real, finite, in-range states
            assert seen.dtype == np.float64 and np.all(np.isfinite(seen))
            assert abs(seen[1]) < math.pi / 2
        assert len(g.history) == len(stream) + 1
        assert all(f.held_steps <= 3 for f in g.history if f.action == "predicted")
        hover = [f.action == "hover" for f in g.history]
        assert all(f.reason != "jump" for f, h in zip(g.history, hover, strict=True) if h)

    prop()
    assert tried == 150
