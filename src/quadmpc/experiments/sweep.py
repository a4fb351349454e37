"""Sweeps that scale: run many independent tasks sequentially, on a local process pool, or on a
Dask distributed cluster, with the same results wherever they ran.

Two layers:

* :func:`map_tasks` — a generic, order-preserving parallel ``map`` of a picklable top-level
  function over a list of items (sequential, :class:`concurrent.futures.ProcessPoolExecutor`,
  or ``dask.distributed``), with a tqdm progress bar. The Monte-Carlo and reproduction
  studies are built on it.
* :func:`run_sweep` — a Cartesian grid over any scenario/controller parameter (dotted paths
  or the short names of :data:`~quadmpc.experiments.scenario.ALIASES`); each point is
  ``load_scenario(source, base_overrides | point)`` followed by ``run_scenario``, reduced to
  its metrics.

Reproducibility: the simulator integrates with fixed-step RK4 and every controller is a
deterministic function of its inputs, so a task's numbers do not depend on the process or
machine it ran on (same library versions assumed). Wall-clock quantities (solver times) are
reported separately (:data:`TIMING_PREFIXES`) and excluded from :meth:`SweepResult.numbers`.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import sys
import traceback
import uuid
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from ..config import parse_grid_item
from ..errors import ConfigError
from ..io import write_csv, write_json
from .scenario import load_scenario, run_scenario
from .tasks import RunSpec, run_spec, validate_specs

__all__ = [
    "DASK_HINT",
    "TIMING_PREFIXES",
    "SweepResult",
    "TaskFailure",
    "expand_grid",
    "flatten_metrics",
    "map_tasks",
    "parse_param",
    "run_point",
    "run_sweep",
]

T = TypeVar("T")
R = TypeVar("R")

DASK_HINT = "pip install quadmpc[dask]"
"""What to install for ``--dask-scheduler``."""

TIMING_PREFIXES = ("solve_time_us",)
"""Metric keys that measure wall-clock time (vary between runs and machines)."""


@dataclass(frozen=True)
class TaskFailure:
    """A task that raised, returned in its place by ``map_tasks(..., return_exceptions=True)``.

    Attributes
    ----------
    index : int
        Position of the item in the input.
    error : str
        ``"ExceptionType: message"``.
    traceback : str
        The formatted traceback (from the worker).
    """

    index: int
    error: str
    traceback: str = ""


class _Guarded:
    """Picklable wrapper of ``func`` over ``(index, item)``; with ``catch`` an exception
    becomes a :class:`TaskFailure`, otherwise it propagates unchanged."""

    def __init__(self, func: Callable[[Any], Any], catch: bool) -> None:
        self.func = func
        self.catch = catch

    def __call__(self, indexed: tuple[int, Any]) -> Any:
        i, item = indexed
        if not self.catch:
            return self.func(item)
        try:
            return self.func(item)
        except Exception as exc:
            return TaskFailure(i, f"{type(exc).__name__}: {exc}", traceback.format_exc())


def _progress_bar(total: int, desc: str, enabled: bool) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc or "tasks", disable=not enabled, file=sys.stderr,
                dynamic_ncols=True, leave=False)


def _default_workers(n_items: int) -> int:
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, n_items))


def _dask_client(scheduler: Any) -> tuple[Any, bool]:
    """A ``distributed.Client`` for ``scheduler`` (address string or an existing Client);
    the flag says whether we created it (and must close it)."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise ConfigError(
            f"--dask-scheduler needs Dask distributed, which is not installed: {DASK_HINT}"
        ) from exc
    if isinstance(scheduler, Client):
        return scheduler, False
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise ConfigError(
            f"dask scheduler must be an address like 'tcp://127.0.0.1:8786', got {scheduler!r}")
    try:
        return Client(scheduler.strip(), timeout=10, set_as_default=False), True
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from exc


def map_tasks(
    func: Callable[[T], R],
    items: Iterable[T],
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool = True,
    desc: str = "",
    *,
    return_exceptions: bool = False,
    on_result: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """Apply ``func`` to every item, in parallel, and return the results in input order.

    Parameters
    ----------
    func : callable
        ``func(item) -> result``. Must be a picklable top-level function (or a picklable
        callable object) unless it runs sequentially; items and results must be picklable.
    items : iterable
        The task inputs.
    workers : int, optional
        Local process-pool size; default: the CPUs available (at most one per item).
        ``1`` runs sequentially in this process (no pickling). Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        Address of a Dask distributed scheduler (``"tcp://127.0.0.1:8786"``) or an existing
        ``Client``: the tasks run on that cluster. Needs ``pip install quadmpc[dask]``.
    progress : bool
        Show a tqdm progress bar on stderr.
    desc : str
        Progress-bar label.
    return_exceptions : bool
        If true, a task that raises yields a :class:`TaskFailure` in its place and the others
        still run; otherwise the first failure is re-raised with its own type (after
        cancelling the tasks not yet started).
    on_result : callable, optional
        ``on_result(index, result)``, called in this process as each task finishes (in
        completion order), e.g. to save partial results as they arrive.

    Returns
    -------
    list
        ``[func(item) for item in items]``, the same whichever backend ran them.

    Raises
    ------
    ConfigError
        Bad ``workers``, a missing Dask installation, or an unreachable scheduler.
    """
    seq = list(items)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigError(f"workers must be a positive integer, got {workers!r}")
    guarded = _Guarded(func, return_exceptions)
    indexed = list(enumerate(seq))
    out: list[Any] = [None] * len(seq)
    client, owned = _dask_client(scheduler) if scheduler is not None else (None, False)
    bar = _progress_bar(len(seq), desc, progress)
    try:
        if client is not None:
            _run_dask(guarded, indexed, client, out, bar, on_result)
        else:
            n_workers = _default_workers(len(seq)) if workers is None else workers
            if n_workers == 1 or len(seq) <= 1:
                for i, item in indexed:
                    out[i] = guarded((i, item))
                    _done(i, out, bar, on_result)
            else:
                _run_pool(guarded, indexed, min(n_workers, len(seq)), out, bar, on_result)
    finally:
        bar.close()
        if owned and client is not None:
            client.close()
    return out


def _done(i: int, out: list[Any], bar: Any, on_result: Callable[[int, Any], None] | None) -> None:
    bar.update(1)
    if on_result is not None:
        on_result(i, out[i])


def _run_pool(guarded: _Guarded, indexed: list[tuple[int, Any]], n: int, out: list[Any],
              bar: Any, on_result: Callable[[int, Any], None] | None) -> None:
    # "spawn": fresh interpreters, safe whatever threads the parent runs (tqdm, Dask, BLAS).
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
        futures = {pool.submit(guarded, it): it[0] for it in indexed}
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                out[i] = fut.result()
                _done(i, out, bar, on_result)
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _run_dask(guarded: _Guarded, indexed: list[tuple[int, Any]], client: Any,
              out: list[Any], bar: Any, on_result: Callable[[int, Any], None] | None) -> None:
    from distributed import as_completed as dask_as_completed

    run_id = uuid.uuid4().hex[:12]
    keys = [f"quadmpc-task-{run_id}-{i}" for i, _ in indexed]
    futures = client.map(guarded, indexed, key=keys, pure=False)
    pos = {f.key: i for f, (i, _) in zip(futures, indexed, strict=True)}
    try:
        for fut in dask_as_completed(futures, loop=client.loop):
            i = pos[fut.key]
            out[i] = fut.result()
            _done(i, out, bar, on_result)
    except BaseException:
        client.cancel(futures)
        raise


# ---------------------------------------------------------------------------- grids and sweeps
def parse_param(text: str) -> tuple[str, list[Any]]:
    """Parse ``"name=v1,v2,..."`` into ``(name, [values])`` (one swept parameter).

    Values are read as TOML scalars (``3``, ``0.1``, ``true``, ``"paper"``); bare words are
    strings. ``name`` is a dotted scenario path or a short alias (``horizon``, ``q_scale``...).
    Errors name the field ``grid`` (see :func:`~quadmpc.config.parse_grid_item`).
    """
    return parse_grid_item(text, "grid")


def expand_grid(grid: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Cartesian product of a grid, first parameter slowest.

    Parameters
    ----------
    grid : mapping
        ``{"horizon": [3, 5], "q_scale": [0.1, 1]}``.

    Returns
    -------
    list of dict
        ``[{"horizon": 3, "q_scale": 0.1}, {"horizon": 3, "q_scale": 1}, ...]``.
    """
    names = list(grid)
    for n in names:
        vals = grid[n]
        if isinstance(vals, (str, bytes)) or not isinstance(vals, Sequence) or len(vals) == 0:
            raise ConfigError(f"sweep parameter {n!r} needs a non-empty list of values, "
                              f"got {vals!r}")
    return [dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(list(grid[n]) for n in names))]


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested metrics to dotted keys with scalar values (``rmse.x``, ...)."""
    flat: dict[str, Any] = {}
    for k, v in metrics.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            flat.update(flatten_metrics(v, key + "."))
        elif isinstance(v, (list, tuple)):
            continue
        else:
            flat[key] = v.item() if hasattr(v, "item") else v
    return flat


MetricsSpec = Sequence[str] | Callable[[Any], Mapping[str, Any]] | None
"""Which metrics a sweep keeps: dotted keys of ``SimResult.metrics``, a picklable function
``SimResult -> dict``, or ``None`` (all scalar metrics, flattened)."""


def run_point(task: tuple[Any, dict[str, Any], MetricsSpec]) -> dict[str, Any]:
    """Run one sweep point: ``(source, overrides, metrics_spec) -> {"metrics", "error"}``.

    A point whose run raises is returned with ``error`` set and empty metrics, so one bad
    point does not lose the sweep.
    """
    source, overrides, spec = task
    if callable(spec):
        try:
            result = run_scenario(load_scenario(source, overrides))
        except Exception as exc:
            return {"metrics": {}, "error": f"{type(exc).__name__}: {exc}"}
        return {"metrics": dict(spec(result)), "error": None}
    rec = run_spec(RunSpec(source, overrides, keep_series=False))
    if rec.error is not None:
        return {"metrics": {}, "error": rec.error}
    flat = flatten_metrics(rec.metrics)
    metrics = flat if spec is None else {k: flat.get(k) for k in spec}
    return {"metrics": metrics, "error": None}


@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`.

    Attributes
    ----------
    source : str
        The scenario (name or path, or ``"<table>"`` for a dict).
    grid : dict
        Parameter name → values.
    base_overrides : dict
    points : list of dict
        One dict of parameter values per grid point, in grid order.
    metrics : list of dict
        Flattened metrics per point (empty for a failed point).
    errors : list of (str or None)
        Why a point failed, ``None`` if it ran.
    """

    source: str
    grid: dict[str, list[Any]]
    base_overrides: dict[str, Any]
    points: list[dict[str, Any]]
    metrics: list[dict[str, Any]]
    errors: list[str | None] = field(default_factory=list)

    def rows(self, include_timing: bool = True) -> list[dict[str, Any]]:
        """One flat dict per point: parameters, metrics and ``error``."""
        out = []
        for p, m, e in zip(self.points, self.metrics, self.errors, strict=True):
            mm = m if include_timing else {k: v for k, v in m.items()
                                           if not k.startswith(TIMING_PREFIXES)}
            out.append({**p, **mm, "error": e or ""})
        return out

    def numbers(self) -> list[dict[str, Any]]:
        """The deterministic part of :meth:`rows` (no wall-clock timings): what must be
        identical wherever the sweep ran."""
        return self.rows(include_timing=False)

    def to_csv(self, path: str | Path) -> Path:
        """Write the rows as CSV (grid columns first, union of all metric columns, blanks
        where a point lacks one, ``error`` last)."""
        cols: list[str] = list(self.grid)
        for r in self.rows():
            cols.extend(k for k in r if k not in cols and k != "error")
        return write_csv(path, self.rows(), [*cols, "error"])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description of the sweep."""
        return {"source": self.source, "grid": self.grid, "base_overrides": self.base_overrides,
                "points": [{"params": p, "metrics": m, "error": e}
                           for p, m, e in zip(self.points, self.metrics, self.errors,
                                              strict=True)]}

    def to_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON (non-finite numbers become null)."""
        return write_json(path, self.to_dict())


def run_sweep(
    source: str | Path | dict[str, Any],
    grid: Mapping[str, Sequence[Any]],
    base_overrides: Mapping[str, Any] | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    metrics: MetricsSpec = None,
    progress: bool = True,
) -> SweepResult:
    """Run a scenario over the Cartesian product of a parameter grid.

    Parameters
    ----------
    source : str, Path or dict
        Built-in scenario name, TOML file, or scenario table.
    grid : mapping
        Parameter → list of values, e.g. ``{"horizon": [3, 5, 10, 20], "q_scale": [0.1, 1]}``.
        Names are dotted scenario paths (``reference.radius``) or aliases (``horizon``).
    base_overrides : mapping, optional
        Applied to every point before the point's own values.
    workers, scheduler, progress
        See :func:`map_tasks`.
    metrics : sequence of str or callable, optional
        See :data:`MetricsSpec`.

    Returns
    -------
    SweepResult
        Points in grid order (first parameter slowest); failed points carry their error.

    Raises
    ------
    ConfigError
        An empty grid, a base scenario that does not load, or any invalid point: every
        point is validated before the first one runs.
    """
    if not grid:
        raise ConfigError("a sweep needs at least one parameter with values")
    base = dict(base_overrides or {})
    src: Any = source if isinstance(source, dict) else str(source)
    load_scenario(src, base)  # a bad base scenario fails with its own message
    points = expand_grid(grid)
    validate_specs([RunSpec(src, {**base, **p}) for p in points])
    tasks = [(src, {**base, **p}, metrics) for p in points]
    name = src if isinstance(src, str) else "<table>"
    res = map_tasks(run_point, tasks, workers=workers, scheduler=scheduler, progress=progress,
                    desc=f"sweep {Path(name).stem if isinstance(src, str) else name}")
    return SweepResult(name, {k: list(v) for k, v in grid.items()}, base, points,
                       [r["metrics"] for r in res], [r["error"] for r in res])
