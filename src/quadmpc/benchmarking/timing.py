"""Per-call timing of controller steps, interleaved between contenders.

A *contender* is anything that can replay a recorded closed-loop run one control step at a
time (:class:`Contender`). :func:`interleave` times every call of every contender over
several repeats of the whole run; in each repeat the contenders take turns in a rotated
order, so slow drifts of a shared, noisy machine hit all of them alike. Statistics are
robust ones (median, 99th percentile) over every timed call.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = ["Contender", "TimingStats", "interleave", "summarize", "time_calls"]

Array = NDArray[np.float64]


class Contender(Protocol):
    """One way of computing the control move at each step of a recorded run.

    Attributes
    ----------
    name : str
        Short identifier (``"quadmpc"``, ``"cvxpy_osqp"``, ...).
    """

    name: str

    def reset(self) -> None:
        """Forget warm starts and previous plans (called before each repeat)."""
        ...

    def step(self, k: int) -> Array:
        """The absolute input ``u`` (4,) for recorded step ``k``."""
        ...


@dataclass(frozen=True)
class TimingStats:
    """Summary of a set of per-call wall times.

    Attributes
    ----------
    median_us, p99_us, mean_us, min_us, max_us : float
        [µs].
    n : int
        Number of timed calls.
    """

    median_us: float
    p99_us: float
    mean_us: float
    min_us: float
    max_us: float
    n: int

    def to_dict(self) -> dict[str, float | int]:
        """``{"median", "p99", "mean", "min", "max", "n"}`` in µs (``n`` a count)."""
        return {"median": self.median_us, "p99": self.p99_us, "mean": self.mean_us,
                "min": self.min_us, "max": self.max_us, "n": self.n}


def summarize(seconds: Sequence[float] | Array) -> TimingStats:
    """Robust statistics of wall times given in seconds.

    Parameters
    ----------
    seconds : array_like, shape (n,)
        Per-call wall times [s]; at least one.

    Returns
    -------
    TimingStats
        In microseconds.

    Raises
    ------
    ValueError
        If ``seconds`` is empty or not finite.
    """
    a = np.asarray(seconds, dtype=float).reshape(-1) * 1e6
    if a.size == 0:
        raise ValueError("summarize needs at least one timing sample")
    if not np.all(np.isfinite(a)):
        raise ValueError("timing samples must be finite")
    return TimingStats(float(np.median(a)), float(np.percentile(a, 99)), float(a.mean()),
                       float(a.min()), float(a.max()), int(a.size))


def time_calls(fn: Callable[[int], object], n: int) -> tuple[Array, Array, list[object]]:
    """Call ``fn(k)`` for ``k = 0 … n−1`` and time each call.

    Returns
    -------
    wall : ndarray, shape (n,)
        Wall time of each call [s] (``time.perf_counter_ns``).
    cpu : ndarray, shape (n,)
        CPU time of this thread during each call [s] (``time.thread_time_ns``, read just
        outside the wall-clock window, so it includes ~1 µs of clock overhead). Unlike the
        wall time it does not grow when the scheduler lends the core to another process.
    results : list
        What each call returned.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n!r}")
    wall = np.empty(n)
    cpu = np.empty(n)
    results: list[object] = []
    clock = time.perf_counter_ns
    cclock = time.thread_time_ns
    for k in range(n):
        c0 = cclock()
        t0 = clock()
        r = fn(k)
        t1 = clock()
        c1 = cclock()
        wall[k] = (t1 - t0) * 1e-9
        cpu[k] = (c1 - c0) * 1e-9
        results.append(r)
    return wall, cpu, results


def interleave(
    contenders: Sequence[Contender],
    n_steps: int,
    repeats: int,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, Array], dict[str, Array], dict[str, Array]]:
    """Replay ``n_steps`` recorded steps ``repeats`` times for every contender.

    In repeat ``r`` the contenders run in the order rotated by ``r`` (a block of
    ``n_steps`` calls each, after ``reset()``), so each contender sees the run as a
    closed loop would (warm starts carry over from step to step) while the machine's load
    is shared fairly between them. Garbage is collected before each block.

    Parameters
    ----------
    contenders : sequence of Contender
        Distinct names.
    n_steps : int
        Steps per run (>= 1).
    repeats : int
        Number of runs per contender (>= 1).
    progress : callable, optional
        ``progress(message)`` after each block.

    Returns
    -------
    times : dict
        ``{name: wall seconds (repeats·n_steps,)}``.
    cpu : dict
        ``{name: CPU seconds (repeats·n_steps,)}`` (see :func:`time_calls`).
    moves : dict
        ``{name: u (n_steps, 4)}`` from the last repeat (for agreement checks).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats!r}")
    names = [c.name for c in contenders]
    if len(set(names)) != len(names):
        raise ValueError(f"contender names must be distinct, got {names}")
    times: dict[str, list[Array]] = {c.name: [] for c in contenders}
    cpus: dict[str, list[Array]] = {c.name: [] for c in contenders}
    moves: dict[str, Array] = {}
    m = len(contenders)
    for r in range(repeats):
        order = [contenders[(i + r) % m] for i in range(m)]
        for c in order:
            c.reset()
            gc.collect()
            secs, cpu, res = time_calls(c.step, n_steps)
            times[c.name].append(secs)
            cpus[c.name].append(cpu)
            moves[c.name] = np.asarray([np.asarray(u, float).reshape(-1) for u in res])
            if progress is not None:
                progress(f"repeat {r + 1}/{repeats}: {c.name}")
    return ({k: np.concatenate(v) for k, v in times.items()},
            {k: np.concatenate(v) for k, v in cpus.items()}, moves)
