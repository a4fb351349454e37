"""Shared fixtures and constants of the test suite.

Every random stream in the tests is seeded from fixed integers (never from ``hash()``, which
is salted per process), so each test sees the same cases on every run and xdist worker.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from quadmpc.params import QuadrotorParams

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
