"""Monte-Carlo robustness campaigns: many perturbed worlds, every controller on the same draws.

Each draw ``i`` (seeded by ``SeedSequence([seed, i])``, so draw ``i`` is the same whatever the
number of runs) picks:

* an initial state: position within ±1 m (per axis) of the reference's start, roll and pitch
  within ±30°, any yaw (±180°), at rest;
* parameter errors: plant mass and each principal inertia scaled by a factor in [0.8, 1.2]
  (the controllers keep the nominal model);
* wind: a horizontal mean wind of 0–5 m/s in any direction, with gusts of standard deviation
  0–1 m/s (0.5 m/s vertically at most), acting as drag on the air-relative velocity
  (``c = 0.3`` N·s/m per axis on the paper's 1 kg vehicle, :class:`~quadmpc.disturbances.Wind`);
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
reference, controller, duration), the draw's :class:`~quadmpc.disturbances.Perturbation` and
initial state, the noise seed, and :class:`DrawOutcome` as the reduction to a row; it runs in
:func:`~quadmpc.experiments.tasks.run_spec`, the runner of sweeps and studies. Tasks run over
:func:`~quadmpc.experiments.sweep.map_tasks` (one local pool or Dask client per campaign), a
chunk of draws of one controller per task (:func:`run_chunk`). Only the plant changes between
draws, so the specs ask for ``reuse_controller``: a worker builds each controller once and
reuses it, reset before every run, for all the chunks it flies
(:func:`~quadmpc.experiments.tasks.cached_controller`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import vehicles
from ..argcheck import truncate
from ..config import MAX_RUNS, is_plugin
from ..config.world import reference_from_dict
from ..constraints import table_i_input_box, vehicle_input_box
from ..disturbances import ModelMismatch, Perturbation, SensorNoise, WeakMotor, Wind
from ..errors import ConfigError
from ..model import POS, Quadrotor
from ..params import QuadrotorParams
from ..polytopes import Box
from ..references import Reference
from ..sim import SimResult
from .montecarlo_plot import plot_errors
from .montecarlo_rows import draw_columns
from .montecarlo_scale import VehicleScale
from .montecarlo_stats import definitions, summarize, wilson_interval
from .sweep import TaskFailure, map_tasks
from .tasks import RunSpec, cached_controller, clear_controller_cache, run_spec, validate_specs

__all__ = [
    "CONTROLLER_SPECS",
    "CampaignResult",
    "Draw",
    "DrawFailed",
    "DrawOutcome",
    "MonteCarloConfig",
    "VehicleScale",
    "campaign_controller",
    "clear_controller_cache",
    "draw",
    "draw_spec",
    "plot_errors",
    "run_campaign",
    "run_chunk",
    "scenario_table",
    "summarize",
    "wilson_interval",
]

Array = NDArray[np.float64]

CONTROLLER_SPECS: dict[str, tuple[str, dict[str, Any]]] = {
    "mpc_paper": ("mpc", {"mode": "paper"}),
    "mpc_preview": ("mpc", {"mode": "preview"}),
    "mpc_offset_free": ("mpc", {"mode": "preview", "offset_free": True}),
    "pid": ("pid", {"preset": "table3"}),
    "pid_tuned": ("pid", {"preset": "tuned"}),
}
"""Campaign controller name → (controller kind, ``[controller.<kind>]`` options)."""


@dataclass(frozen=True)
class MonteCarloConfig:
    """Settings of a campaign (all SI).

    Attributes
    ----------
    runs : int
        Number of draws (every controller flies each).
    seed : int
        Campaign seed.
    duration : float
        Run length [s].
    dt : float or None
        Controller sample time [s]; ``None``: :func:`quadmpc.vehicles.recommended_dt` of the
        vehicle (0.05 s on the paper's, 0.02 s on any other).
    substeps : int
        RK4 steps per sample.
    settle_time : float
        RMSE is measured on ``t ≥ settle_time`` [s].
    threshold : float
        A run is tracked when that RMSE is below this [m].
    reference : str
        ``"circle"`` (radius 1 m, 0.5 rad/s, 2 m altitude) or ``"hover"`` (hold (0, 0, −2)).
    controllers : tuple of str
        Names from :data:`CONTROLLER_SPECS`, or plug-ins ``"module:attribute"`` (a factory
        ``(params, dt) -> controller``, importable in the worker processes too).
    position_spread, tilt_spread_deg : float
        Initial position offset per axis [m] and roll/pitch range [deg] (uniform ±).
    param_spread : float
        Mass/inertia factors uniform in ``[1 − s, 1 + s]``.
    wind_max, gust_max : float
        Mean wind speed uniform in ``[0, wind_max]`` [m/s]; gust std in ``[0, gust_max]``.
    drag_coefficient : float
        [N·s/m] on the paper's vehicle; on another it is scaled by the weight ratio
        (:class:`~quadmpc.experiments.montecarlo_scale.VehicleScale`).
    weak_motor_min : float
        The weak rotor's effectiveness uniform in ``[weak_motor_min, 1]``.
    motor_tau : float or None
        Optional first-order motor lag [s] in every run.
    noise_position : float
        Optional sensor noise: position std [m] (velocity std = 2×, angles 0.2°, rates
        0.01 rad/s scaled by the same factor / 0.01 m); 0 = noise-free.
    chunk : int
        Draws per task.
    vehicle : str
        A preset of :mod:`quadmpc.vehicles` (default ``"bresciani"``, the paper's): the plant
        and every controller's model.
    """

    runs: int = 100
    seed: int = 0
    duration: float = 12.0
    dt: float | None = None
    substeps: int = 5
    settle_time: float = 5.0
    threshold: float = 0.15
    reference: str = "circle"
    controllers: tuple[str, ...] = tuple(CONTROLLER_SPECS)
    position_spread: float = 1.0
    tilt_spread_deg: float = 30.0
    param_spread: float = 0.2
    wind_max: float = 5.0
    gust_max: float = 1.0
    drag_coefficient: float = 0.3
    weak_motor_min: float = 0.65
    motor_tau: float | None = None
    noise_position: float = 0.0
    chunk: int = 10
    vehicle: str = "bresciani"

    def __post_init__(self) -> None:
        def pos(name: str, v: float, allow_zero: bool = False) -> None:
            ok = math.isfinite(v) and (v >= 0 if allow_zero else v > 0)
            if not ok:
                raise ConfigError(f"montecarlo {name} must be {'>= 0' if allow_zero else '> 0'}"
                                  f", got {v!r}")

        if isinstance(self.runs, bool) or not isinstance(self.runs, int) \
                or not 1 <= self.runs <= MAX_RUNS:
            raise ConfigError(f"--runs must be an integer in [1, {MAX_RUNS}], got "
                              f"{truncate(self.runs)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"--seed must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.vehicle, str) or self.vehicle not in vehicles.names():
            raise ConfigError(f"--vehicle must be one of {vehicles.names()}, got "
                              f"{truncate(self.vehicle)}")
        if self.dt is None:
            object.__setattr__(self, "dt", vehicles.recommended_dt(self.params()))
        pos("duration", self.duration)
        pos("dt", self.sample_time)
        if self.sample_time > self.duration:
            raise ConfigError(f"montecarlo dt ({self.dt}) must not exceed duration "
                              f"({self.duration})")
        pos("settle_time", self.settle_time, allow_zero=True)
        if self.settle_time >= self.duration:
            raise ConfigError(f"--settle-time ({self.settle_time} s) must be shorter than "
                              f"--duration ({self.duration} s)")
        pos("threshold", self.threshold)
        for name in ("position_spread", "tilt_spread_deg", "param_spread", "wind_max",
                     "gust_max", "drag_coefficient", "noise_position"):
            pos(name, float(getattr(self, name)), allow_zero=True)
        if self.tilt_spread_deg >= 90:
            raise ConfigError(f"tilt_spread_deg must be < 90, got {self.tilt_spread_deg}")
        if self.param_spread >= 1:
            raise ConfigError(f"param_spread must be < 1, got {self.param_spread}")
        if not 0 < self.weak_motor_min <= 1:
            raise ConfigError(f"weak_motor_min must be in (0, 1], got {self.weak_motor_min}")
        if self.motor_tau is not None:
            pos("motor_tau", self.motor_tau)
        if self.reference not in ("circle", "hover"):
            raise ConfigError(f"--reference must be 'circle' or 'hover', got {self.reference!r}")
        if not self.controllers:
            raise ConfigError("give at least one controller")
        if len(set(self.controllers)) != len(self.controllers):
            raise ConfigError(f"controllers must not repeat a name, got "
                              f"{truncate(list(self.controllers))}")
        for c in self.controllers:
            if c not in CONTROLLER_SPECS and not is_plugin(c):
                raise ConfigError(f"unknown controller {c!r}; expected some of "
                                  f"{list(CONTROLLER_SPECS)} or a plug-in 'module:attribute'")
        if isinstance(self.chunk, bool) or not isinstance(self.chunk, int) or self.chunk < 1:
            raise ConfigError(f"chunk must be an integer >= 1, got {self.chunk!r}")
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) \
                or self.substeps < 1:
            raise ConfigError(f"substeps must be an integer >= 1, got {self.substeps!r}")

    @property
    def sample_time(self) -> float:
        """The controller sample time [s] (:attr:`dt`, resolved for the vehicle)."""
        if self.dt is None:  # resolved in __post_init__
            raise ValueError("MonteCarloConfig.dt was not resolved")
        return float(self.dt)

    def params(self) -> QuadrotorParams:
        """The vehicle's parameters (plant and controller model)."""
        return vehicles.get(self.vehicle)

    def scale(self) -> VehicleScale:
        """How the draws' absolute sizes scale on this vehicle (1 on the paper's)."""
        return VehicleScale.of(self.params())

    def reference_table(self) -> dict[str, Any]:
        """The ``[reference]`` table of the campaign (NED: altitude 2 m is z = −2)."""
        if self.reference == "circle":
            return {"kind": "circle", "radius": 1.0, "omega": 0.5, "centre": [0.0, 0.0],
                    "altitude": -2.0}
        return {"kind": "hover", "position": [0.0, 0.0, -2.0]}

    def make_reference(self) -> Reference:
        """The campaign's reference: :meth:`reference_table` read as a scenario does."""
        return reference_from_dict(self.reference_table())


@dataclass(frozen=True)
class Draw:
    """One random world (see the module docstring)."""

    index: int
    x0: tuple[float, ...]
    mass_scale: float
    inertia_scale: tuple[float, float, float]
    wind_velocity: tuple[float, float, float]
    gust_std: tuple[float, float, float]
    weak_rotor: int
    weak_effectiveness: float
    wind_seed: int
    noise_seed: int

    def perturbation(self, cfg: MonteCarloConfig) -> Perturbation:
        """The draw as a :class:`~quadmpc.disturbances.Perturbation`, its absolute sizes
        scaled to the campaign's vehicle (:meth:`MonteCarloConfig.scale`)."""
        noise = None
        if cfg.noise_position > 0:
            s = cfg.noise_position / 0.01
            noise = SensorNoise(math.radians(0.2) * s, 0.01 * s, 2 * cfg.noise_position,
                                cfg.noise_position)
        return cfg.scale().perturbation(Perturbation(
            wind=Wind(self.wind_velocity, self.gust_std, 2.0, cfg.drag_coefficient, True,
                      self.wind_seed),
            mismatch=ModelMismatch(self.mass_scale, self.inertia_scale),
            weak_motor=WeakMotor(self.weak_rotor, self.weak_effectiveness),
            motor_tau=cfg.motor_tau, noise=noise, seed=self.noise_seed))


def draw(cfg: MonteCarloConfig, index: int) -> Draw:
    """Draw ``index`` of the campaign (independent of ``cfg.runs``)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, index]))
    start = np.asarray(cfg.make_reference().sample(0.0).position, float)
    x0 = np.zeros(12)
    x0[POS] = start + rng.uniform(-cfg.position_spread, cfg.position_spread, 3)
    tilt = math.radians(cfg.tilt_spread_deg)
    x0[0:2] = rng.uniform(-tilt, tilt, 2)
    x0[2] = rng.uniform(-math.pi, math.pi)
    s = cfg.param_spread
    mass = float(rng.uniform(1 - s, 1 + s))
    inertia = rng.uniform(1 - s, 1 + s, 3)
    speed = float(rng.uniform(0.0, cfg.wind_max))
    heading = float(rng.uniform(0.0, 2 * math.pi))
    wind = (speed * math.cos(heading), speed * math.sin(heading), 0.0)
    g = float(rng.uniform(0.0, cfg.gust_max))
    gust = (g, g, 0.5 * g)
    rotor = int(rng.integers(0, 4))
    eff = float(rng.uniform(cfg.weak_motor_min, 1.0))
    wind_seed, noise_seed = (int(v) for v in rng.integers(0, 2**31 - 1, 2))
    return Draw(index, tuple(float(v) for v in x0), mass,
                (float(inertia[0]), float(inertia[1]), float(inertia[2])), wind, gust, rotor,
                eff, wind_seed, noise_seed)


def scenario_table(cfg: MonteCarloConfig, name: str) -> dict[str, Any]:
    """The scenario every draw of controller ``name`` flies (before its perturbation and
    initial state): the campaign's vehicle, duration, sample time and reference, and the
    controller of :data:`CONTROLLER_SPECS` (or the plug-in ``"module:attribute"``, called as
    ``factory(params, dt)``)."""
    kind, options = CONTROLLER_SPECS.get(name, (name, {}))
    controller: dict[str, Any] = {"kind": kind}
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
        As :func:`~quadmpc.experiments.sweep.map_tasks`.
    on_rows : callable, optional
        Called with the rows of each chunk as it finishes (to save partial results).
    done : sequence of dict
        Rows already flown (a resumed campaign, :func:`.montecarlo_rows.read_rows`): their
        (controller, draw) pairs are not flown again, and they are part of the result.
        Draw ``i`` is the same whenever it is flown, so a resumed campaign gives the rows
        of an uninterrupted one.

    Returns
    -------
    CampaignResult
        Rows sorted by (controller order, draw).

    Raises
    ------
    ConfigError
        The campaign's scenario of some controller is invalid (checked before any run).
    """
    validate_specs([draw_spec(cfg, name, 0) for name in cfg.controllers], "controller")
    indices = list(range(cfg.runs))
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
    return CampaignResult(cfg, rows, summarize(rows, cfg), [draw(cfg, i) for i in indices],
                          failures, not failures)
