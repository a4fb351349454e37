"""One closed-loop run as a picklable task: :class:`RunSpec` in, :class:`~quadmpc.io.RunRecord`
out.

A spec names a scenario (built-in name, file or table), dotted-path overrides, an optional
:class:`~quadmpc.disturbances.Perturbation` that replaces the scenario's own world, and the
seed of the run's random streams. :func:`validate_specs` loads every spec's scenario first,
so a batch (a sweep, a campaign) with one invalid point fails before any run starts;
:func:`run_spec` never raises: a failure is recorded in the record.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..disturbances import Perturbation
from ..errors import ConfigError
from ..io import RunRecord
from .scenario import Scenario, load_scenario, run_scenario

__all__ = ["RunSpec", "run_spec", "validate_specs"]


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
    seed : int
        Seed of the run's random streams (sensor noise), ≥ 0.
    key, label : str
        Identifier and display label, copied into the record.
    keep_series : bool
        Keep the time series in the record (off for sweeps that need only metrics).
    """

    source: str | Path | dict[str, Any]
    overrides: Mapping[str, Any] = field(default_factory=dict)
    perturbation: Perturbation | None = None
    seed: int = 0
    key: str = ""
    label: str = ""
    keep_series: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")

    @property
    def source_name(self) -> str:
        """The source as text (``"<table>"`` for a table)."""
        return "<table>" if isinstance(self.source, dict) else str(self.source)

    def scenario(self) -> Scenario:
        """The validated scenario of this spec (its perturbation applied).

        Raises
        ------
        ConfigError
            The scenario or an override is invalid (naming the field).
        """
        sc = load_scenario(self.source, dict(self.overrides))
        if self.perturbation is not None:
            sc = dataclasses.replace(sc, perturbation=self.perturbation)
        return sc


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


def run_spec(spec: RunSpec, wrap: Callable[[Any], Any] | None = None) -> RunRecord:
    """Run one spec in closed loop; any failure is recorded in the record, never raised.

    ``wrap``, if given, receives the scenario's controller and returns the controller to fly
    (e.g. a monitor that records every step).
    """
    from ..model import Quadrotor

    t0 = time.perf_counter()
    name, ov = spec.source_name, dict(spec.overrides)
    try:
        sc = spec.scenario()
        ctrl = sc.build_controller()
        res = run_scenario(sc, wrap(ctrl) if wrap is not None else ctrl, seed=spec.seed)
    except Exception as exc:
        return RunRecord(spec.key, name, ov, spec.label,
                         error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0,
                         seed=spec.seed)
    if not spec.keep_series:
        return RunRecord(spec.key, name, ov, spec.label, None, res.exit_reason.value,
                         dict(res.metrics), wall_s=time.perf_counter() - t0, seed=spec.seed)
    quad = Quadrotor(sc.params)
    w2 = np.clip(res.u_applied @ quad.mixing_inverse.T, 0.0, None)
    return RunRecord(spec.key, name, ov, spec.label, None, res.exit_reason.value,
                     dict(res.metrics), res.t, res.x, res.ref_position, res.u_applied,
                     np.sqrt(w2), time.perf_counter() - t0, spec.seed)
