"""Sweeps that scale: run many independent tasks sequentially, on a local process pool, or on a
Dask distributed cluster, with the same results wherever they ran.

Two layers:

* :func:`~quadmpc.experiments.parallel.map_tasks` (re-exported here) — a generic,
  order-preserving parallel ``map`` over a process pool or a Dask cluster.
* :func:`run_sweep` — a Cartesian grid over any scenario/controller parameter (dotted paths
  or the short names of :data:`~quadmpc.experiments.scenario.ALIASES`); each point is a
  :class:`~quadmpc.experiments.tasks.RunSpec` of ``(source, base_overrides | point)`` run by
  :func:`~quadmpc.experiments.tasks.run_spec` and reduced to its metrics.

Reproducibility: the simulator integrates with fixed-step RK4 and every controller is a
deterministic function of its inputs, so a task's numbers do not depend on the process or
machine it ran on (same library versions assumed). Wall-clock quantities (solver times) are
reported separately (:data:`TIMING_PREFIXES`) and excluded from :meth:`SweepResult.numbers`.
"""

from __future__ import annotations

import difflib
import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadmpc.config import ALIASES, FieldError, parse_grid_item
from quadmpc.errors import ConfigError
from quadmpc.experiments.parallel import DASK_HINT, TaskFailure, map_tasks
from quadmpc.experiments.scenario import load_scenario
from quadmpc.experiments.tasks import RunSpec, run_spec, validate_specs
from quadmpc.runtime.io import write_csv, write_json

__all__ = [
    "DASK_HINT",
    "TIMING_PREFIXES",
    "SweepResult",
    "TaskFailure",
    "check_param_names",
    "expand_grid",
    "flatten_metrics",
    "map_tasks",
    "parse_param",
    "run_point",
    "run_sweep",
]

TIMING_PREFIXES = ("solve_time_us",)
"""Metric keys that measure wall-clock time (vary between runs and machines)."""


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


def check_param_names(source: Any, grid: Mapping[str, Sequence[Any]],
                      base: Mapping[str, Any] | None = None) -> None:
    """Check that every name of ``grid`` is a key the scenario accepts (a short name of
    :data:`~quadmpc.config.ALIASES` or a dotted scenario path).

    Parameters
    ----------
    source : str, Path or dict
        Built-in scenario name, TOML file, or scenario table.
    grid : mapping
        Parameter name → values (the grid's first point is loaded).
    base : mapping, optional
        Overrides applied before the parameter.

    Raises
    ------
    FieldError
        Field ``grid``: an unknown name, with the closest accepted name (short names
        included) when one is close.
    """
    first: dict[str, Any] = {}
    for name, values in grid.items():
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
            return  # expand_grid reports it
        first[name] = values[0]
    try:  # the first point as a whole: names that are valid only together stay valid
        load_scenario(source, {**(base or {}), **first})
    except FieldError as exc:
        text, bad = str(exc), exc.field
        given = next((n for n in grid if n == bad or n.startswith(bad + ".")), None)
        if "allowed keys here: " not in text or given is None:
            return  # not an unknown name: validate_specs reports it
        parent = bad.rpartition(".")[0]
        allowed = text.split("allowed keys here: ", 1)[1].split(";")[0].split(", ")
        names = [f"{parent}.{k}" if parent else k for k in allowed]
        if not parent:
            names = [*ALIASES, *(k for k in names if k not in ALIASES)]
        near = difflib.get_close_matches(bad, names, n=1, cutoff=0.6)
        hint = f"; did you mean {near[0] + given[len(bad):]}?" if near else ""
        where = (f"keys under {parent}: {', '.join(allowed)}" if parent else
                 f"accepted: the short names {', '.join(ALIASES)}, or a dotted scenario "
                 f"path starting with {', '.join(allowed)}")
        raise FieldError(f"grid: unknown parameter {given}{hint} ({where})", "grid") from None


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

    The point runs as a :class:`~quadmpc.experiments.tasks.RunSpec` in
    :func:`~quadmpc.experiments.tasks.run_spec` (the runner of studies and Monte-Carlo
    campaigns too), with the scenario's own noise seed; a callable ``metrics_spec`` is the
    spec's reduction. A point whose run raises is returned with ``error`` set and empty
    metrics, so one bad point does not lose the sweep.
    """
    source, overrides, spec = task
    reduce = spec if callable(spec) else None
    rec = run_spec(RunSpec(source, overrides, seed=None, keep_series=False, reduce=reduce))
    if rec.error is not None:
        return {"metrics": {}, "error": rec.error}
    if reduce is not None or callable(spec):
        return {"metrics": dict(rec.metrics), "error": None}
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
    check_param_names(src, grid, base)
    validate_specs([RunSpec(src, {**base, **p}) for p in points])
    tasks = [(src, {**base, **p}, metrics) for p in points]
    name = src if isinstance(src, str) else "<table>"
    res = map_tasks(run_point, tasks, workers=workers, scheduler=scheduler, progress=progress,
                    desc=f"sweep {Path(name).stem if isinstance(src, str) else name}")
    return SweepResult(name, {k: list(v) for k, v in grid.items()}, base, points,
                       [r["metrics"] for r in res], [r["error"] for r in res])
