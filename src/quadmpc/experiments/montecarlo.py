"""Monte-Carlo robustness campaigns: many perturbed worlds, every controller on the same draws.

Each draw ``i`` (seeded by ``SeedSequence([seed, i])``, so draw ``i`` is the same whatever the
number of runs) picks:

* an initial state: position within ±1 m (per axis) of the reference's start, roll and pitch
  within ±30°, any yaw (±180°), at rest;
* parameter errors: plant mass and each principal inertia scaled by a factor in [0.8, 1.2]
  (the controllers keep the nominal model);
* wind: a horizontal mean wind of 0–5 m/s in any direction, with gusts of standard deviation
  0–1 m/s (0.5 m/s vertically at most), acting as drag on the air-relative velocity
  (``c = 0.3`` N·s/m per axis on the paper's 1 kg vehicle,
  :class:`~quadmpc.world.forces.Wind`);
* one weak motor (a random rotor at 65–100 % effectiveness).

Every controller flies every draw (a circle of radius 1 m at 0.5 rad/s,
at 2 m altitude). A run counts as **tracked** when it completes and its 3-D position RMSE
after the settling time (default 5 s) is below the threshold (default 0.15 m). Per
controller the report gives the tracked fraction with its 95 % Wilson interval, the p50/p95
of that RMSE (over the runs that completed), hard input-bound violations (commands outside
the Table I input box on the paper's vehicle, outside
:func:`~quadmpc.constraints.vehicle_input_box` on any other), fallback steps, and early exits
by reason.

**Any vehicle.** ``vehicle`` names a preset of :mod:`quadmpc.vehicles`: the plant and every
controller's model are that vehicle, the sample time defaults to
:func:`~quadmpc.vehicles.recommended_dt`, and the absolute sizes of the draws scale with it
(:class:`~quadmpc.experiments.montecarlo_scale.VehicleScale`: the drag coefficient with the
weight; angles, air speeds and factors unchanged), so a 30 g and a 1 kg vehicle face the same
relative difficulty. The paper's vehicle (the default) flies the unscaled campaign.

**One runner.** A draw of one controller is a :class:`~quadmpc.experiments.tasks.RunSpec`
(:func:`draw_spec`): the campaign's scenario table (:func:`scenario_table`: vehicle,
reference, controller, duration), the draw's :class:`~quadmpc.world.disturbances.Perturbation` and
initial state, the noise seed, and :class:`DrawOutcome` as the reduction to a row; it runs in
:func:`~quadmpc.experiments.tasks.run_spec`, the runner of sweeps and studies. Tasks run over
:func:`~quadmpc.experiments.parallel.map_tasks` (one local pool or Dask client per campaign), a
chunk of draws of one controller per task (:func:`run_chunk`). Only the plant changes between
draws, so the specs ask for ``reuse_controller``: a worker builds each controller once and
reuses it, reset before every run, for all the chunks it flies
(:func:`~quadmpc.experiments.tasks.cached_controller`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from quadmpc import vehicles
from quadmpc.config import is_plugin
from quadmpc.constraints import table_i_input_box, vehicle_input_box
from quadmpc.constraints.polytopes import Box
from quadmpc.control.mpc.clipping import ReferenceClippedWarning
from quadmpc.errors import ConfigError
from quadmpc.experiments.montecarlo_config import CONTROLLER_SPECS, Draw, MonteCarloConfig, draw
from quadmpc.experiments.montecarlo_rows import draw_columns, row_problem
from quadmpc.experiments.montecarlo_stats import definitions, summarize
from quadmpc.experiments.parallel import TaskFailure, map_tasks
from quadmpc.experiments.tasks import (
    RunSpec,
    cached_controller,
    run_spec,
    validate_specs,
)
from quadmpc.sim.result import SimResult
from quadmpc.vehicles.model import POS, Quadrotor

__all__ = [
    "CampaignResult",
    "DrawFailed",
    "DrawOutcome",
    "campaign_controller",
    "draw_spec",
    "run_campaign",
    "run_chunk",
    "scenario_table",
]

def scenario_table(cfg: MonteCarloConfig, name: str) -> dict[str, Any]:
    """The scenario every draw of controller ``name`` flies (before its perturbation and
    initial state): the campaign's vehicle, duration, sample time and reference, and the
    controller of :data:`CONTROLLER_SPECS` (or the plug-in ``"module:attribute"``, called as
    ``factory(params, dt)``), with ``on_sensor_lost = "stop"``."""
    kind, options = CONTROLLER_SPECS.get(name, (name, {}))
    # a draw whose sensor is lost (the vehicle tumbling out of the guard's range) is a lost
    # draw with exit reason "sensor_lost", not a failed chunk
    controller: dict[str, Any] = {"kind": kind, "on_sensor_lost": "stop"}
    if not is_plugin(kind):
        controller[kind] = dict(options)
    return {"name": f"montecarlo/{name}", "duration": cfg.duration, "dt": cfg.sample_time,
            "substeps": cfg.substeps, "params": {"preset": cfg.vehicle},
            "reference": cfg.reference_table(), "controller": controller}


@dataclass(frozen=True, eq=False)
class DrawOutcome:
    """The reduction of one run to the outcome columns of a row
    (:data:`~quadmpc.experiments.montecarlo_rows.RESULT_FIELDS` but controller and draw).

    Attributes
    ----------
    settle_time : float
        [s].
    threshold : float
        [m].
    input_box : Box
        Hard input bounds on the deviation input ``u − ū`` [N, N·m].
    u_hover : tuple of 4 floats
        The nominal model's hover input ``ū``.
    """

    settle_time: float
    threshold: float
    input_box: Box
    u_hover: tuple[float, ...]

    @classmethod
    def of(cls, cfg: MonteCarloConfig) -> DrawOutcome:
        """The outcome of ``cfg``'s campaign (the Table I input box on the paper's vehicle,
        :func:`~quadmpc.constraints.vehicle_input_box` on any other)."""
        prm = cfg.params()
        box = table_i_input_box() if vehicles.is_paper_vehicle(prm) else vehicle_input_box(prm)
        ubar = Quadrotor(prm).hover_input()
        return cls(cfg.settle_time, cfg.threshold, box, tuple(float(v) for v in ubar))

    def __call__(self, res: SimResult) -> dict[str, Any]:
        """Outcome columns of ``res``: exit reason, end time, RMSE and max error after
        the settling time (``None`` unless completed), tracked, input violations (commands
        outside :attr:`input_box`), fallback steps, steps, replaced measurements."""
        err = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
        completed = res.exit_reason.value == "completed"
        after = res.t >= self.settle_time - 1e-9
        rmse = float(np.sqrt(np.mean(err[after] ** 2))) if completed and after.any() else None
        ubar = np.asarray(self.u_hover)
        viol = (int(np.sum(~self.input_box.contains(res.u_cmd - ubar, tol=1e-6)))
                if res.u_cmd.size else 0)
        return {
            "exit_reason": res.exit_reason.value,
            "t_end": float(res.t[-1]), "rmse_after_settle": rmse,
            "max_error_after_settle": (float(np.max(err[after])) if completed and after.any()
                                       else None),
            "tracked": bool(completed and rmse is not None and rmse < self.threshold),
            "input_violations": viol, "fallback_steps": int(res.metrics["fallbacks"]),
            "steps": int(res.metrics["steps"]),
            "measurement_replaced": int(res.metrics.get("measurement_guard", {})
                                        .get("replaced", 0)),
        }


def draw_spec(cfg: MonteCarloConfig, name: str, index: int, d: Draw | None = None,
              outcome: DrawOutcome | None = None) -> RunSpec:
    """Draw ``index`` of controller ``name`` as a :class:`~quadmpc.experiments.tasks.RunSpec`:
    :func:`scenario_table`, the draw's perturbation, initial state and noise seed, reduced by
    :class:`DrawOutcome`, with the controller reused within a process.

    ``d`` and ``outcome`` (``draw(cfg, index)`` and ``DrawOutcome.of(cfg)``) may be passed
    when already at hand.
    """
    d = draw(cfg, index) if d is None else d
    return RunSpec(scenario_table(cfg, name), {}, d.perturbation(cfg), None,
                   f"{name}/{index}", name, False, d.x0,
                   DrawOutcome.of(cfg) if outcome is None else outcome, True)


class DrawFailed(RuntimeError):
    """A draw could not be flown (its record's error; the chunk counts as failed)."""


def campaign_controller(cfg: MonteCarloConfig, name: str) -> Any:
    """The controller this process flies for ``name`` in ``cfg``'s campaign (built on first
    use, then reused: :func:`~quadmpc.experiments.tasks.cached_controller`)."""
    return cached_controller(draw_spec(cfg, name, 0).scenario())


def run_chunk(task: tuple[MonteCarloConfig, str, list[int]]) -> list[dict[str, Any]]:
    """Fly controller ``name`` on draws ``indices``; one row per draw.

    Each draw runs as :func:`draw_spec` in :func:`~quadmpc.experiments.tasks.run_spec`.
    The MPC's once-per-run warning that it clipped the reference to its box is not shown
    (a campaign flies many runs; a clipped run shows in its RMSE).

    Raises
    ------
    DrawFailed
        A draw could not be flown (bad plug-in, an exception in the controller): the chunk
        fails, and the campaign lists it among its failures.
    """
    cfg, name, indices = task
    outcome = DrawOutcome.of(cfg)
    out = []
    for i in indices:
        d = draw(cfg, i)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ReferenceClippedWarning)
            rec = run_spec(draw_spec(cfg, name, i, d, outcome))
        if rec.error is not None:
            raise DrawFailed(f"draw {i}: {rec.error}")
        out.append({"draw": i, "controller": name, **rec.metrics, **draw_columns(d)})
    return out


def vehicle_record(cfg: MonteCarloConfig) -> dict[str, Any]:
    """The campaign's vehicle for ``montecarlo.json``: name, mass [kg], weight [N], moment
    arm [m], sample time [s] and the :class:`VehicleScale` factors of its draws."""
    prm, sc = cfg.params(), cfg.scale()
    return {"name": cfg.vehicle, "mass_kg": prm.m, "weight_n": prm.hover_thrust,
            "moment_arm_m": prm.moment_arm, "dt_s": cfg.sample_time,
            "force_scale": sc.force, "torque_scale": sc.torque,
            "drag_coefficient_ns_per_m": cfg.drag_coefficient * sc.force}


@dataclass
class CampaignResult:
    """Rows (one per draw and controller), the summary, and the draws."""

    config: MonteCarloConfig
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    draws: list[Draw] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    complete: bool = True

    def to_dict(self) -> dict[str, Any]:
        """The ``montecarlo.json`` content."""
        cfg = asdict(self.config)
        cfg["controllers"] = list(self.config.controllers)
        return {
            "config": cfg,
            "vehicle": vehicle_record(self.config),
            "definitions": definitions(self.config.settle_time, self.config.threshold),
            "complete": self.complete,
            "failures": self.failures,
            "controllers": self.summary,
        }


def run_campaign(cfg: MonteCarloConfig, workers: int | None = None, scheduler: Any = None,
                 progress: bool = True,
                 on_rows: Callable[[list[dict[str, Any]]], None] | None = None,
                 done: Sequence[dict[str, Any]] = ()) -> CampaignResult:
    """Run the campaign (every controller on every draw) and summarize it.

    Parameters
    ----------
    cfg : MonteCarloConfig
    workers, scheduler, progress
        As :func:`~quadmpc.experiments.parallel.map_tasks`.
    on_rows : callable, optional
        Called with the rows of each chunk as it finishes (to save partial results).
    done : sequence of dict
        Rows already flown (a resumed campaign, :func:`.montecarlo_rows.read_rows`): their
        (controller, draw) pairs are not flown again, and they are part of the result.
        Draw ``i`` is the same whenever it is flown, so a resumed campaign gives the rows
        of an uninterrupted one. Each is checked
        (:func:`~quadmpc.experiments.montecarlo_rows.row_problem`): a summary is never built
        from a row that cannot be this campaign's.

    Returns
    -------
    CampaignResult
        Rows sorted by (controller order, draw).

    Raises
    ------
    ConfigError
        The campaign's scenario of some controller is invalid, or a row of ``done`` cannot
        be one of the campaign's (both checked before any run).
    """
    validate_specs([draw_spec(cfg, name, 0) for name in cfg.controllers], "controller")
    indices = list(range(cfg.runs))
    draws = [draw(cfg, i) for i in indices]
    for k, r in enumerate(done):
        i = r.get("draw")
        known = (draw_columns(draws[i]) if isinstance(i, int) and not isinstance(i, bool)
                 and 0 <= i < cfg.runs else None)
        problem = row_problem(r, cfg, known)
        if problem is not None:
            raise ConfigError(f"done[{k}]: {problem}: not a row of this campaign")
    chunks = [indices[i:i + cfg.chunk] for i in range(0, cfg.runs, cfg.chunk)]
    have = {(r["controller"], r["draw"]) for r in done}
    tasks = [(cfg, name, todo) for ch in chunks for name in cfg.controllers
             if (todo := [i for i in ch if (name, i) not in have])]
    collected: list[dict[str, Any]] = list(done)

    def on_result(i: int, res: Any) -> None:
        if not isinstance(res, TaskFailure):
            collected.extend(res)
            if on_rows is not None:
                on_rows(list(res))

    results = map_tasks(run_chunk, tasks, workers=workers, scheduler=scheduler,
                        progress=progress, desc="montecarlo", return_exceptions=True,
                        on_result=on_result)
    rows: list[dict[str, Any]] = list(done)
    failures: list[str] = []
    for task, res in zip(tasks, results, strict=True):
        if isinstance(res, TaskFailure):
            failures.append(f"{task[1]} draws {task[2][0]}-{task[2][-1]}: {res.error}")
        else:
            rows.extend(res)
    order = {n: k for k, n in enumerate(cfg.controllers)}
    rows.sort(key=lambda r: (order[r["controller"]], r["draw"]))
    return CampaignResult(cfg, rows, summarize(rows, cfg), draws, failures, not failures)
