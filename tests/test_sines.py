"""Sums of sinusoids on many times (:mod:`quadmpc.world.sines`): the angle-addition grid agrees
with the direct evaluation, and anything that is not an even grid is evaluated directly."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.world.environment import stage_times
from quadmpc.world.forces import Wind
from quadmpc.world.sines import GRID_MIN_TIMES, sum_of_sines


def _direct(t: np.ndarray, freq: np.ndarray, phase: np.ndarray, amp: np.ndarray) -> np.ndarray:
    arg = np.multiply.outer(t, freq) + phase
    return (amp * np.sin(arg)).sum(axis=-1)


def _wind_terms(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    w = Wind((1.0, -2.0, 0.0), (1.0, 0.8, 0.5), 2.0, 0.3, True, seed)
    return w._freq, w._phase, w._amp


@pytest.mark.parametrize(("n", "dt", "substeps"), [(240, 0.05, 5), (400, 0.05, 5),
                                                   (2000, 0.01, 3), (90, 0.1, 10)])
def test_stage_times_take_the_grid_and_agree_with_direct_sines(n: int, dt: float,
                                                               substeps: int) -> None:
    """A run's stage times (an even grid with near-duplicates one rounding unit apart, where
    one interval ends and the next begins): within a few units of the largest argument."""
    t = stage_times(n, dt, substeps)
    assert t.size >= GRID_MIN_TIMES and np.diff(t).min() < 1e-15  # the near-duplicates
    for seed in (1, 2, 3):
        freq, phase, amp = _wind_terms(seed)
        got, want = sum_of_sines(t, freq, phase, amp), _direct(t, freq, phase, amp)
        assert got.shape == want.shape == (t.size, 3)
        arg_ulp = np.spacing(np.abs(np.multiply.outer(t, freq) + phase).max())
        assert np.max(np.abs(got - want)) <= 50 * arg_ulp * np.abs(amp).sum(axis=1).max()
        assert np.max(np.abs(got - want)) > 0.0 or t.size < 2  # the grid path was taken


def test_uneven_short_or_non_finite_times_are_evaluated_directly() -> None:
    freq, phase, amp = _wind_terms(4)
    rng = np.random.default_rng(5)
    cases = [np.sort(rng.uniform(0.0, 10.0, 1000)),            # uneven
             np.linspace(0.0, 10.0, GRID_MIN_TIMES - 1),        # too few
             np.concatenate([np.linspace(0.0, 1.0, 400), [np.nan]]),  # not finite
             np.full(500, 2.5),                                 # one time
             np.linspace(0.0, 1.0, 300)[::-1].copy()]           # decreasing
    for t in cases:
        np.testing.assert_array_equal(sum_of_sines(t, freq, phase, amp),
                                      _direct(t, freq, phase, amp))


def test_a_grid_with_gaps_is_taken_point_by_point() -> None:
    """Times on an even grid with points missing (each time still within rounding of its
    grid point) take the grid; a grid more than 4× sparser than the times does not."""
    freq, phase, amp = _wind_terms(6)
    t = np.arange(3000) * 0.004
    kept = t[np.random.default_rng(7).random(t.size) < 0.6]
    np.testing.assert_allclose(sum_of_sines(kept, freq, phase, amp),
                               _direct(kept, freq, phase, amp), rtol=0, atol=1e-13)
    sparse = np.concatenate([t[:300], [1e3]])
    np.testing.assert_array_equal(sum_of_sines(sparse, freq, phase, amp),
                                  _direct(sparse, freq, phase, amp))


def test_wind_velocity_keeps_its_shapes() -> None:
    w = Wind((1.0, 0.0, 0.0), (0.5, 0.5, 0.2), 2.0, 0.3, True, 9)
    t = stage_times(300, 0.05, 5)
    assert w.wind_velocity(1.25).shape == (3,)
    assert w.wind_velocity(t).shape == (t.size, 3)
    assert w.wind_velocity(t.reshape(-1, 1)).shape == (t.size, 1, 3)
    np.testing.assert_allclose(w.wind_velocity(t)[17], w.wind_velocity(t[17]), rtol=0,
                               atol=1e-13)
