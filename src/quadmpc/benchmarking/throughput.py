"""Closed-loop throughput: one 20 s run, Monte-Carlo batches over a process pool, and where
the time goes.

* :func:`closed_loop_wall` — wall time of whole :func:`~quadmpc.sim.simulate` runs (plant
  integration, controller, logging and metrics), the number a user waits for.
* :func:`monte_carlo_throughput` — independent runs with seeded random initial offsets,
  spread over :func:`~quadmpc.experiments.parallel.map_tasks` process pools of several sizes,
  reported as runs per second (pool start-up included, as a user of the pool sees it).
* :func:`profile_breakdown` — a cProfile of one run, with the time of every call made
  directly by ``simulate`` filed under *controller*, *integrator*, *reference*, *metrics*
  or *bookkeeping* (the simulator's own lines: logging, saturation, checks).
"""

from __future__ import annotations

import cProfile
import dataclasses
import math
import pstats
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import Controller
from quadmpc.experiments.scenario import Scenario, load_scenario, run_scenario
from quadmpc.vehicles.model import PHI, POS, PSI, THETA

__all__ = [
    "MonteCarloTask",
    "closed_loop_wall",
    "monte_carlo_throughput",
    "perturbed_initial_state",
    "profile_breakdown",
    "project_runs",
    "run_monte_carlo_chunk",
]

Array = NDArray[np.float64]


def closed_loop_wall(scenario: Scenario, make_controller: Callable[[], Controller],
                     repeats: int = 3) -> dict[str, Any]:
    """Wall time of complete closed-loop runs of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        What to run (its duration, plant model, sample time).
    make_controller : callable
        ``make_controller() -> Controller``; called once, outside the timing (construction
        cost is reported separately as ``build_s``).
    repeats : int
        Number of timed runs (>= 1); the controller is reset by the simulator each time.

    Returns
    -------
    dict
        ``wall_s`` (median over repeats) [s], ``wall_s_all`` [s], ``build_s`` [s],
        ``steps``, ``us_per_step`` (median wall / steps) [µs], ``exit_reason``,
        ``rmse_xyz`` [m].
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats!r}")
    t0 = time.perf_counter()
    ctrl = make_controller()
    build = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run_scenario(scenario, ctrl)
        walls.append(time.perf_counter() - t0)
    wall = float(np.median(walls))
    steps = int(result.metrics["steps"])
    return {"wall_s": wall, "wall_s_all": [float(w) for w in walls], "build_s": float(build),
            "steps": steps, "us_per_step": wall / max(steps, 1) * 1e6,
            "duration_s": float(scenario.duration), "plant": scenario.plant_model,
            "exit_reason": result.exit_reason.value,
            "rmse_xyz": float(result.metrics["rmse"]["xyz"])}


# --------------------------------------------------------------------------- Monte-Carlo
def perturbed_initial_state(x0: Array, rng: np.random.Generator, position_m: float = 0.2,
                            attitude_rad: float = math.radians(5.0)) -> Array:
    """``x0`` with uniform random offsets on position (±``position_m`` [m] per axis) and on
    roll, pitch and yaw (±``attitude_rad`` [rad]).

    Returns
    -------
    ndarray, shape (12,)
    """
    x = np.array(x0, dtype=float)
    x[POS] += rng.uniform(-position_m, position_m, 3)
    for i in (PHI, THETA, PSI):
        x[i] += rng.uniform(-attitude_rad, attitude_rad)
    return x


@dataclass(frozen=True)
class MonteCarloTask:
    """A chunk of independent Monte-Carlo runs for one worker (picklable).

    Attributes
    ----------
    scenario : str or dict
        A built-in scenario name, a TOML path, or a scenario table.
    overrides : dict
        Dotted-path overrides (see :func:`~quadmpc.experiments.scenario.load_scenario`).
    run_ids : tuple of int
        Which runs; run ``i`` draws its initial offset from ``default_rng([seed, i])``.
    seed : int
        Base seed of the batch.
    """

    scenario: str | dict[str, Any]
    overrides: dict[str, Any] = field(default_factory=dict)
    run_ids: tuple[int, ...] = ()
    seed: int = 0


def run_monte_carlo_chunk(task: MonteCarloTask) -> list[dict[str, Any]]:
    """Run every run of ``task`` (one controller built per chunk, reset per run).

    Returns
    -------
    list of dict
        Per run: ``run``, ``exit_reason``, ``rmse_xyz`` [m], ``wall_s`` [s].
    """
    sc = load_scenario(task.scenario, dict(task.overrides))
    ctrl = sc.build_controller()
    out = []
    for i in task.run_ids:
        rng = np.random.default_rng([task.seed, i])
        run_sc = dataclasses.replace(sc, x0=perturbed_initial_state(sc.x0, rng))
        t0 = time.perf_counter()
        res = run_scenario(run_sc, ctrl)
        out.append({"run": int(i), "exit_reason": res.exit_reason.value,
                    "rmse_xyz": float(res.metrics["rmse"]["xyz"]),
                    "wall_s": time.perf_counter() - t0})
    return out


def _chunks(n_runs: int, n_chunks: int) -> list[tuple[int, ...]]:
    n_chunks = max(1, min(n_chunks, n_runs))
    return [tuple(range(c, n_runs, n_chunks)) for c in range(n_chunks)]


def monte_carlo_throughput(
    scenario: str | dict[str, Any],
    overrides: dict[str, Any] | None = None,
    n_runs: int = 40,
    workers: Sequence[int] = (1, 2),
    seed: int = 0,
    chunks_per_worker: int = 2,
    progress: bool = False,
) -> dict[str, Any]:
    """Runs per second of a Monte-Carlo batch versus the process-pool size.

    The batch (``n_runs`` runs of the scenario from seeded random initial offsets) is split
    into ``chunks_per_worker · w`` chunks and mapped over a pool of ``w`` processes with
    :func:`~quadmpc.experiments.parallel.map_tasks` (``w = 1`` runs in this process). The wall
    time includes the pool's start-up, as a user sees it.

    Parameters
    ----------
    scenario : str or dict
        Scenario name, path or table.
    overrides : dict, optional
        Dotted-path overrides.
    n_runs : int
        Runs per batch (>= 1).
    workers : sequence of int
        Pool sizes to measure.
    seed : int
        Base seed; every pool size runs the same runs.
    chunks_per_worker : int
        Chunks per worker (load balancing versus per-chunk controller construction).
    progress : bool
        Show the pool's progress bar.

    Returns
    -------
    dict
        ``runs``, ``duration_s``, ``by_workers`` ``{w: {"wall_s", "runs_per_s",
        "speedup", "completed", "run_wall_s_median", "run_wall_s_mean", "fixed_s"}}``,
        ``identical_results`` (the runs agree across pool sizes), ``projected_1000_runs_s``
        ``{w: seconds}`` (:func:`project_runs`: fixed cost once, per-run cost × 1000).
    """
    from quadmpc.experiments.parallel import map_tasks

    if n_runs < 1:
        raise ValueError(f"n_runs must be >= 1, got {n_runs!r}")
    if not workers or any(int(w) < 1 for w in workers):
        raise ValueError(f"workers must be positive integers, got {list(workers)!r}")
    ov = dict(overrides or {})
    duration = load_scenario(scenario, ov).duration
    by: dict[str, dict[str, float]] = {}
    outcomes: list[list[tuple[int, str, float]]] = []
    base_rate = None
    for w in workers:
        tasks = [MonteCarloTask(scenario, ov, ids, seed)
                 for ids in _chunks(n_runs, int(w) * chunks_per_worker)]
        t0 = time.perf_counter()
        results = map_tasks(run_monte_carlo_chunk, tasks, workers=int(w), progress=progress,
                            desc=f"monte-carlo ({w} worker{'s' if w > 1 else ''})")
        wall = time.perf_counter() - t0
        runs = sorted((r["run"], r["exit_reason"], r["rmse_xyz"]) for ch in results for r in ch)
        outcomes.append(runs)
        rate = n_runs / wall
        base_rate = rate if base_rate is None else base_rate
        run_walls = [r["wall_s"] for ch in results for r in ch]
        # what is paid once per batch (pool start-up, controller builds, scenario loads)
        fixed = max(wall - float(np.sum(run_walls)) / int(w), 0.0)
        by[str(w)] = {"wall_s": wall, "runs_per_s": rate, "speedup": rate / base_rate,
                      "completed": sum(1 for r in runs if r[1] == "completed"),
                      "run_wall_s_median": float(np.median(run_walls)),
                      "run_wall_s_mean": float(np.mean(run_walls)), "fixed_s": fixed}
    identical = all(o == outcomes[0] for o in outcomes)
    return {"runs": n_runs, "duration_s": duration, "scenario": scenario
            if isinstance(scenario, str) else "custom", "overrides": ov, "seed": seed,
            "by_workers": by, "identical_results": identical,
            "projected_1000_runs_s": {w: project_runs(v, int(w), 1000)
                                      for w, v in by.items()}}


def project_runs(entry: dict[str, float], workers: int, runs: int,
                 duration_scale: float = 1.0) -> float:
    """Projected wall time [s] of ``runs`` runs on ``workers`` processes from one measured
    batch ``entry`` (of :func:`monte_carlo_throughput`): the fixed cost once, plus the mean
    per-run time (scaled by ``duration_scale`` for runs of another duration) per worker."""
    return float(entry["fixed_s"] + runs * entry["run_wall_s_mean"] * duration_scale
                 / workers)


# --------------------------------------------------------------------------- profile
_CATEGORIES = ("controller", "integrator", "reference", "metrics", "bookkeeping")


def _category(func: tuple[str, int, str]) -> str:
    filename, _, name = func
    fn = filename.replace("\\", "/")
    if name in ("step", "observe_rotor_speeds") or "/control/" in fn:
        return "controller"
    if (name.startswith(("_rk4", "_advance", "advance", "_integrate"))
            or fn.endswith(("/vehicles/model.py", "/vehicles/dynamics.py",
                            "/vehicles/rk4.py"))):
        return "integrator"
    if "/references/" in fn:
        return "reference"
    if name == "compute_metrics" or fn.endswith("/sim/metrics.py"):
        return "metrics"
    return "bookkeeping"


def profile_breakdown(scenario: Scenario, controller: Controller) -> dict[str, Any]:
    """Where one closed-loop run spends its time, from a cProfile of ``simulate``.

    Every function called directly by ``simulate`` is filed by what it is (controller
    ``step``; the RK4 integrator and model right-hand side; reference sampling; metrics);
    the rest of ``simulate``'s time (its own lines, other helpers) is *bookkeeping*. Profiling slows
    small calls more than large ones, so read the fractions as a guide.

    Returns
    -------
    dict
        ``total_s`` (profiled run) [s], ``fraction`` ``{category: share}``, ``seconds``
        ``{category: s}``, ``top`` (the five costliest functions by own time).
    """
    prof = cProfile.Profile()
    prof.enable()
    run_scenario(scenario, controller)
    prof.disable()
    st = pstats.Stats(prof)
    raw: dict[Any, Any] = st.stats  # type: ignore[attr-defined]
    sim_key = next((k for k in raw if k[2] == "simulate" and k[0].endswith("/sim/loop.py")), None)
    if sim_key is None:
        raise RuntimeError("the profile holds no call of quadmpc.sim.simulate")
    secs = dict.fromkeys(_CATEGORIES, 0.0)
    total = float(raw[sim_key][3])
    for func, (_cc, _nc, _tt, _ct, callers) in raw.items():
        edge = callers.get(sim_key)
        if edge is not None:
            secs[_category(func)] += float(edge[3])
    # simulate's own lines, its other helpers and the profiler's rounding
    secs["bookkeeping"] = max(total - sum(v for k, v in secs.items() if k != "bookkeeping"),
                              0.0)
    top = sorted(raw.items(), key=lambda kv: -kv[1][2])[:5]
    return {"total_s": total,
            "seconds": secs,
            "fraction": {k: (v / total if total > 0 else 0.0) for k, v in secs.items()},
            "top": [{"function": f"{f[0].rsplit('/', 1)[-1]}:{f[1]}({f[2]})",
                     "own_s": float(v[2]), "calls": int(v[1])} for f, v in top]}
