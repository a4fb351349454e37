"""Shared fixtures and constants of the test suite.

Every random stream in the tests is seeded from fixed integers (never from ``hash()``, which
is salted per process), so each test sees the same cases on every run and xdist worker.
"""

from __future__ import annotations


def _interruptible() -> None:
    """Restore Python's Ctrl-C handler where this process inherited SIGINT ignored (a
    suite started as a background job of a non-interactive shell): the interrupt tests send
    SIGINT to this process and to the programs it starts, which inherit the disposition."""
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


_interruptible()

import zlib  # noqa: E402
from collections.abc import Iterator  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

from quadmpc.vehicles.params import QuadrotorParams  # noqa: E402

# Property tests must not fail because the machine is busy: no per-example deadline and no
# health check that measures time (a test's own @settings still overrides what it names).
settings.register_profile(
    "quadmpc", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("quadmpc")

PRM = QuadrotorParams()
"""The default vehicle (Bresciani 2008 parameters)."""

DT = 0.05
"""The controller sample time of the built-in scenarios [s]."""

TESTS_DIR = Path(__file__).resolve().parent


def stable_seed(*parts: object) -> int:
    """A seed that depends only on ``parts`` (CRC-32 of their text), the same in every
    process, unlike ``hash()``."""
    return zlib.crc32(repr(parts).encode())


@pytest.fixture
def params() -> QuadrotorParams:
    """The default vehicle's parameters."""
    return PRM


@pytest.fixture
def dt() -> float:
    """The built-in scenarios' sample time [s]."""
    return DT


@pytest.fixture
def rng(request: pytest.FixtureRequest) -> np.random.Generator:
    """A generator seeded from the test's name (stable across runs and workers)."""
    return np.random.default_rng(stable_seed(request.node.nodeid))


@pytest.fixture
def plugin_path(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """Put the example plug-ins of ``tests/plugins/`` on ``sys.path``."""
    d = TESTS_DIR / "plugins"
    monkeypatch.syspath_prepend(str(d))
    yield d
