"""One closed-loop run as a picklable task: :class:`RunSpec` in,
:class:`~quadmpc.runtime.io.RunRecord`
out, through :func:`run_spec` — the one runner of sweeps, studies and Monte-Carlo campaigns.

A spec names a scenario (built-in name, file or table), dotted-path overrides, and what a
batch varies from run to run without writing it into the table:

* ``perturbation`` — a :class:`~quadmpc.world.disturbances.Perturbation` that replaces the
  scenario's own world (wind, plant mismatch, weak motor, motor lag, sensor noise);
* ``x0`` — the initial state, exactly as given (no round trip through degrees);
* ``seed`` — the seed of the run's random streams (sensor noise);
* ``reduce`` — a picklable function ``SimResult -> dict`` whose result is the record's
  metrics (a sweep's own metrics, a Monte-Carlo row's outcome), computed in the worker;
* ``reuse_controller`` — fly a controller built once per process for every spec with the
  same controller settings, vehicle, sample time and guards (:func:`cached_controller`).
  The simulator resets a controller before every run, and a reset controller flies bit
  for bit like a new one (tested), so this only saves the construction (an MPC's terminal
  cost and QP setup) when many runs share a controller.

:func:`validate_specs` loads every spec's scenario first, so a batch (a sweep, a campaign)
with one invalid point fails before any run starts; :func:`run_spec` never raises: a failure
is recorded in the record.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import settings_to_dict
from quadmpc.experiments.scenario import Scenario, load_scenario, run_scenario
from quadmpc.runtime.io import RunRecord
from quadmpc.sim.result import SimResult
from quadmpc.world.disturbances import Perturbation

__all__ = ["SCENARIO_CACHE_SIZE", "RunSpec", "cached_controller", "cached_scenario",
           "clear_controller_cache", "run_spec", "validate_specs"]

Reduce = Callable[[SimResult], Mapping[str, Any]]
"""A picklable ``SimResult -> dict`` that replaces a record's metrics."""


@dataclass(frozen=True)
class RunSpec:
    """What one run needs.

    Attributes
    ----------
    source : str, Path or dict
        Built-in scenario name, TOML file or scenario table.
    overrides : dict
        Dotted-path overrides (short names allowed, see :data:`~quadmpc.config.ALIASES`).
    perturbation : Perturbation or None
        Replaces the scenario's ``[disturbance]``/``[mismatch]`` world when given (one
        Monte-Carlo draw, for instance).
    seed : int or None
        Seed of the run's random streams (sensor noise), ≥ 0; ``None``: the scenario's own
        (``[disturbance] seed``, or the perturbation's).
    key, label : str
        Identifier and display label, copied into the record.
    keep_series : bool
        Keep the time series in the record (off for sweeps that need only metrics).
    x0 : tuple of 12 floats or None
        Initial state (NED, SI; eq. 9 order) replacing the scenario's ``[initial]`` table.
    reduce : callable or None
        Picklable ``SimResult -> dict``: when given, its result is the record's metrics.
    reuse_controller : bool
        Fly the controller :func:`cached_controller` keeps for this spec's controller
        settings in this process instead of building a new one.
    """

    source: str | Path | dict[str, Any]
    overrides: Mapping[str, Any] = field(default_factory=dict)
    perturbation: Perturbation | None = None
    seed: int | None = 0
    key: str = ""
    label: str = ""
    keep_series: bool = True
    x0: tuple[float, ...] | None = None
    reduce: Reduce | None = None
    reuse_controller: bool = False

    def __post_init__(self) -> None:
        s = self.seed
        if s is not None and (isinstance(s, bool) or not isinstance(s, int) or s < 0):
            raise ValueError(f"seed must be an integer >= 0 or None, got {s!r}")
        if self.x0 is not None:
            x0 = np.asarray(self.x0, dtype=float)
            if x0.shape != (12,) or not np.all(np.isfinite(x0)):
                raise ValueError(f"x0 must be 12 finite numbers, got {self.x0!r:.80}")
        if self.reduce is not None and not callable(self.reduce):
            raise TypeError(f"reduce must be callable, got {type(self.reduce).__name__}")

    @property
    def source_name(self) -> str:
        """The source as text (``"<table>"`` for a table)."""
        return "<table>" if isinstance(self.source, dict) else str(self.source)

    def scenario(self) -> Scenario:
        """The validated scenario of this spec (its perturbation and initial state applied).

        Raises
        ------
        ConfigError
            The scenario or an override is invalid (naming the field).
        """
        sc = cached_scenario(self.source, self.overrides)
        if self.perturbation is not None:
            sc = dataclasses.replace(sc, perturbation=self.perturbation)
        if self.x0 is not None:
            sc = dataclasses.replace(sc, x0=np.asarray(self.x0, dtype=float))
        return sc

    def run_seed(self, scenario: Scenario) -> int:
        """The seed the run uses: :attr:`seed`, else the scenario's perturbation's (else 0)."""
        if self.seed is not None:
            return self.seed
        return int(scenario.perturbation.seed) if scenario.perturbation is not None else 0


def validate_specs(specs: Sequence[RunSpec], what: str = "point") -> list[Scenario]:
    """Load every spec's scenario; raise if any is invalid.

    Raises
    ------
    ConfigError
        Listing the invalid specs (index, overrides, reason), before anything runs.
    """
    scenarios: list[Scenario] = []
    bad: list[str] = []
    for i, spec in enumerate(specs):
        try:
            scenarios.append(spec.scenario())
        except ConfigError as exc:
            bad.append(f"{what} {i} {dict(spec.overrides)}: {exc}")
    if bad:
        more = f" (and {len(bad) - 3} more)" if len(bad) > 3 else ""
        raise ConfigError(f"{len(bad)} of {len(specs)} {what}s are invalid: "
                          + "; ".join(bad[:3]) + more)
    return scenarios


SCENARIO_CACHE_SIZE = 8
"""Scenario tables whose loaded :class:`~quadmpc.experiments.scenario.Scenario` each process
keeps (:func:`cached_scenario`): a batch loads the same table for every run."""

_SCENARIO_CACHE: OrderedDict[str, Scenario] = OrderedDict()
_SCENARIO_LOCK = threading.Lock()
_PLAIN = (str, int, float, bool, type(None))


def _plain_repr(obj: Any) -> str | None:
    """``repr(obj)`` when ``obj`` is built only of dicts with string keys, lists, tuples,
    strings, numbers, booleans and ``None`` (so the repr determines the value exactly),
    else ``None``."""
    stack = [obj]
    while stack:
        o = stack.pop()
        if isinstance(o, dict):
            if not all(type(k) is str for k in o):
                return None
            stack.extend(o.values())
        elif isinstance(o, (list, tuple)):
            stack.extend(o)
        elif type(o) not in _PLAIN:
            return None
    return repr(obj)


def cached_scenario(source: str | Path | dict[str, Any],
                    overrides: Mapping[str, Any] | None = None) -> Scenario:
    """``load_scenario(source, overrides)``, remembered per process for a scenario table.

    A table (a dict of plain values: strings, numbers, booleans, ``None``, lists, dicts)
    with the same overrides gives the same scenario, so the last
    :data:`SCENARIO_CACHE_SIZE` are kept, keyed by their exact ``repr``; a file or built-in
    name is loaded every time (the file may change). Loading is validation only (the
    scenario is a frozen record), so a cached scenario runs exactly like a fresh one.

    Raises
    ------
    ConfigError
        The scenario or an override is invalid (never cached).
    """
    ov = dict(overrides or {})
    key = _plain_repr((source, ov)) if isinstance(source, dict) else None
    if key is None:
        return load_scenario(source, ov)
    with _SCENARIO_LOCK:
        sc = _SCENARIO_CACHE.get(key)
        if sc is not None:
            _SCENARIO_CACHE.move_to_end(key)
            return sc
    sc = load_scenario(source, ov)
    with _SCENARIO_LOCK:
        _SCENARIO_CACHE[key] = sc
        while len(_SCENARIO_CACHE) > SCENARIO_CACHE_SIZE:
            _SCENARIO_CACHE.popitem(last=False)
    return sc


_CONTROLLER_CACHE: dict[str, Any] = {}


def controller_key(scenario: Scenario) -> str:
    """What identifies a scenario's controller: kind, settings, model parameters, sample
    time and guards (exact: floats by their shortest round-trip repr)."""
    settings = (settings_to_dict(scenario.controller_settings)
                if scenario.controller_settings is not None else scenario.controller_options)
    return repr((scenario.controller, settings, scenario.params.to_dict(), scenario.dt,
                 scenario.guards.to_dict()))


def cached_controller(scenario: Scenario) -> Any:
    """The scenario's controller, inside its guards, built on first use in this process.

    Later calls with a scenario of the same :func:`controller_key` return the same object:
    the simulator resets it before every run, and a reset controller flies exactly like
    a new one (tested), so many runs of one controller (a Monte-Carlo campaign: only the
    plant changes between draws) build it once per worker.
    """
    key = controller_key(scenario)
    ctrl = _CONTROLLER_CACHE.get(key)
    if ctrl is None:
        ctrl = scenario.build_controller(guarded=True)
        _CONTROLLER_CACHE[key] = ctrl
    return ctrl


def clear_controller_cache() -> None:
    """Forget the controllers :func:`cached_controller` built in this process."""
    _CONTROLLER_CACHE.clear()


def run_spec(spec: RunSpec, wrap: Callable[[Any], Any] | None = None) -> RunRecord:
    """Run one spec in closed loop; any failure is recorded in the record, never raised.

    ``wrap``, if given, receives the scenario's controller and returns the controller to fly
    (e.g. a monitor that records every step).
    """
    from quadmpc.vehicles.model import Quadrotor

    t0 = time.perf_counter()
    name, ov = spec.source_name, dict(spec.overrides)
    seed = spec.seed or 0
    try:
        sc = spec.scenario()
        seed = spec.run_seed(sc)
        ctrl = cached_controller(sc) if spec.reuse_controller else sc.build_controller()
        res = run_scenario(sc, wrap(ctrl) if wrap is not None else ctrl, seed=seed)
        metrics = dict(spec.reduce(res)) if spec.reduce is not None else dict(res.metrics)
    except Exception as exc:
        return RunRecord(spec.key, name, ov, spec.label,
                         error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0,
                         seed=seed)
    if not spec.keep_series:
        return RunRecord(spec.key, name, ov, spec.label, None, res.exit_reason.value,
                         metrics, wall_s=time.perf_counter() - t0, seed=seed)
    quad = Quadrotor(sc.params)
    w2 = np.clip(res.u_applied @ quad.mixing_inverse.T, 0.0, None)
    return RunRecord(spec.key, name, ov, spec.label, None, res.exit_reason.value,
                     metrics, res.t, res.x, res.ref_position, res.u_applied,
                     np.sqrt(w2), time.perf_counter() - t0, seed)
