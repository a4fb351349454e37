"""The per-step time budget: overruns of a deliberately slow fake controller are flagged,
counted, and (optionally) answered with the previous input.

Exact accounting uses an injected fake clock; the real-clock tests use ``time.sleep`` in a
fake controller (a sleep lasts at least as long as asked), never a timing claim about real
code.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from quadmpc import Circle, Quadrotor, QuadrotorParams, simulate
from quadmpc.control.base import StepInfo
from quadmpc.control.deadline import FALLBACK_PREVIOUS, DeadlineGuard
from quadmpc.control.faults import MeasurementGuard
from quadmpc.control.mpc import DecoupledMPC
from quadmpc.references import Reference

PRM = QuadrotorParams()
DT = 0.05


class FakeClock:
    """Advances only when the fake controller says it worked."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class SlowFake:
    """Returns ``[k, 0, 0, 0]`` at step ``k`` after taking ``delays[k]`` seconds (on the fake
    clock if given, else really sleeping)."""

    def __init__(self, delays: Sequence[float], clock: FakeClock | None = None) -> None:
        self.dt = DT
        self.delays = list(delays)
        self.clock = clock
        self.k = 0
        self.seen: list[np.ndarray] = []
        self._info = StepInfo()

    def reset(self) -> None:
        self.k = 0

    @property
    def info(self) -> StepInfo:
        return self._info

    def step(self, t: float, x: np.ndarray, reference: Reference) -> np.ndarray:
        d = self.delays[self.k % len(self.delays)]
        if self.clock is not None:
            self.clock.now += d
        elif d:
            time.sleep(d)
        self.seen.append(x)
        self._info = StepInfo(status="ok", extra={"k": self.k})
        u = np.array([float(self.k), 0.0, 0.0, 0.0])
        self.k += 1
        return u


REF = Circle()
X = np.zeros(12)


@pytest.mark.parametrize("mode", ["flag", "previous"])
def test_overruns_counted_exactly_on_a_fake_clock(mode: str) -> None:
    clock = FakeClock()
    budget = 2.0**-6  # dyadic times: the fake clock's differences are exact
    delays = [2.0**-10, 0.25, 2.0**-10, 0.25, 0.25, budget, budget + 2.0**-10]
    g = DeadlineGuard(SlowFake(delays, clock), budget, on_overrun=mode, clock=clock)  # type: ignore[arg-type]
    g.reset()
    out = [g.step(k * DT, X, REF)[0] for k in range(len(delays))]
    assert g.overruns == 4 and g.overrun_steps == [1, 3, 4, 6]  # the budget itself is on time
    assert g.step_times_s == pytest.approx(delays)
    if mode == "flag":
        assert out == [0, 1, 2, 3, 4, 5, 6]
        assert g.info.fallback == "none"
    else:  # the last on-time command is held through consecutive overruns
        assert out == [0, 0, 2, 2, 2, 5, 5]
        assert g.info.fallback == FALLBACK_PREVIOUS
    flag = g.info.extra["deadline"]
    assert flag["overrun"] and flag["budget_s"] == budget
    assert flag["fallback_applied"] == (mode == "previous")
    assert g.info.extra["k"] == 6  # the inner info is kept
    s = g.summary()
    assert (s["steps"], s["overruns"], s["max_step_s"]) == (7, 4, 0.25)
    g.reset()
    assert (g.overruns, g.overrun_steps, g.step_times_s) == (0, [], [])


def test_first_step_overrun_has_no_previous_input() -> None:
    clock = FakeClock()
    g = DeadlineGuard(SlowFake([1.0], clock), 0.5, on_overrun="previous", clock=clock)  # type: ignore[arg-type]
    assert g.step(0.0, X, REF)[0] == 0.0
    assert g.overruns == 1 and not g.info.extra["deadline"]["fallback_applied"]


def test_a_sleeping_controller_is_flagged_with_the_real_clock() -> None:
    g = DeadlineGuard(SlowFake([0.0, 0.25, 0.0, 0.25]), 0.2, on_overrun="previous")  # type: ignore[arg-type]
    out = [g.step(k * DT, X, REF)[0] for k in range(4)]
    assert {1, 3} <= set(g.overrun_steps)  # a sleep lasts at least as long as asked
    assert out[1] == 0.0 and out[3] in (0.0, 2.0)
    assert all(g.step_times_s[k] >= 0.25 for k in (1, 3))


def test_in_closed_loop_a_slow_step_holds_the_previous_input() -> None:
    class Sleepy:
        """The real MPC, asleep for 0.06 s on every 10th step."""

        def __init__(self) -> None:
            self.mpc = DecoupledMPC(PRM, DT)
            self.dt = DT
            self.k = 0

        def reset(self) -> None:
            self.mpc.reset()
            self.k = 0

        @property
        def info(self) -> StepInfo:
            return self.mpc.info

        def step(self, t: float, x: np.ndarray, reference: Reference) -> np.ndarray:
            if self.k % 10 == 5:
                time.sleep(0.06)
            self.k += 1
            return self.mpc.step(t, x, reference)

    x0 = np.zeros(12)
    x0[9:12] = REF.sample(0.0).position
    g = DeadlineGuard(Sleepy(), 0.05, on_overrun="previous")  # type: ignore[arg-type]
    r = simulate(Quadrotor(PRM), g, REF, x0, 4.0, DT)
    clean = simulate(Quadrotor(PRM), DecoupledMPC(PRM, DT), REF, x0, 4.0, DT)
    slow = [k for k in range(80) if k % 10 == 5]
    assert set(slow) <= set(g.overrun_steps)
    assert len(g.overrun_steps) <= len(slow) + 3  # slack only for a heavily loaded machine
    for k in slow:
        assert r.fallback[k] == FALLBACK_PREVIOUS
        assert np.array_equal(r.u_cmd[k], r.u_cmd[k - 1])
    assert r.exit_reason.value == "completed"
    assert r.metrics["rmse"]["xyz"] == pytest.approx(clean.metrics["rmse"]["xyz"], abs=0.01)
    assert r.metrics["fallbacks"] == len(g.overrun_steps)


def test_guards_compose_and_pass_the_raw_measurement_on() -> None:
    clock = FakeClock()
    inner = SlowFake([0.0], clock)
    g = DeadlineGuard(MeasurementGuard(inner, params=PRM), 1.0, clock=clock)  # type: ignore[arg-type]
    g.reset()
    g.step(0.0, Quadrotor(PRM).hover_state(), REF)
    g.step(DT, np.full(12, np.nan), REF)  # the measurement guard inside replaces it
    assert np.all(np.isfinite(inner.seen[-1]))
    assert g.info.extra["measurement"]["action"] == "predicted"
    assert "deadline" in g.info.extra and g.dt == DT
    assert g.counts["predicted"] == 1  # delegated to the measurement guard


@pytest.mark.parametrize(("kw", "err"), [
    ({"budget_s": 0.0}, ValueError), ({"budget_s": -1.0}, ValueError),
    ({"budget_s": float("nan")}, ValueError), ({"budget_s": float("inf")}, ValueError),
    ({"budget_s": True}, ValueError), ({"budget_s": 0.01, "on_overrun": "skip"}, ValueError),
])
def test_bad_arguments(kw: dict[str, object], err: type[Exception]) -> None:
    with pytest.raises(err):
        DeadlineGuard(SlowFake([0.0]), **kw)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="controller protocol"):
        DeadlineGuard(object(), 0.01)  # type: ignore[arg-type]


def test_with_extra_copies_the_record_and_keeps_its_type() -> None:
    """The wrappers' copy of a step record has the new ``extra`` entry (and fallback), the
    same other fields and the type of the record (a subclass too), and never changes the
    original."""
    from quadmpc.control.base import with_extra

    class Richer(StepInfo):
        note = "n"

    names = ("status", "step_time_s", "fallback", "slack", "iterations", "saturated",
             "target_unreachable", "qp_time_s", "command", "clipped", "clipped_steps")

    def fields(r: StepInfo) -> tuple[Any, ...]:
        return tuple(getattr(r, n) for n in names)

    for info in (StepInfo("fallback", 0.25, "shifted_plan", 0.1, 7, True, True, {"a": 1},
                          0.125, command=np.ones(4), clipped=True, clipped_steps=3),
                 Richer(status="x", extra={"b": 2})):
        before, extra = fields(info), dict(info.extra)
        for fb in (None, FALLBACK_PREVIOUS):
            got = with_extra(info, "deadline", {"overrun": True}, fb)
            assert type(got) is type(info) and got is not info
            assert got.extra == {**extra, "deadline": {"overrun": True}}
            want = before if fb is None else (before[0], before[1], fb, *before[3:])
            assert fields(got) == want
        assert fields(info) == before and info.extra == extra
