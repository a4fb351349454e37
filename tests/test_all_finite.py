"""``argcheck.all_finite``: exactly ``np.isfinite(x).all()``, whatever the shape and values."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.argcheck import all_finite


@pytest.mark.parametrize("shape", [(0,), (1,), (12,), (4, 5), (2, 3, 4)])
def test_all_finite_is_the_elementwise_test(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(sum(shape))
    x = rng.normal(size=shape)
    assert all_finite(x) is True
    if x.size:
        for bad in (np.nan, np.inf, -np.inf):
            y = x.copy()
            y.flat[x.size // 2] = bad
            assert all_finite(y) is False
            assert all_finite(y.T) is False  # a non-contiguous view too


def test_large_finite_entries_are_finite() -> None:
    """Entries whose sum overflows are still finite (the one-by-one test decides); large
    entries whose sum does not overflow take no warning."""
    x = np.full(12, 1e200)
    with np.errstate(all="raise"):
        assert all_finite(x) and all_finite(-x)
    with np.errstate(over="ignore", invalid="ignore"):  # the sums' own warnings, as numpy's
        assert all_finite(np.array([1.7e308, 1.7e308, -1.7e308]))
        y = x.copy()
        y[3] = np.nan
        assert not all_finite(y)
        assert not all_finite(np.array([np.inf, -np.inf]))  # inf − inf is NaN: caught
