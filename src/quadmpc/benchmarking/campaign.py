"""The Monte-Carlo campaign's throughput and the package's start-up time.

* :func:`flight_cpu` — CPU time of one perturbed flight of ``quadmpc montecarlo`` per
  controller (the draws of a campaign chunk, flown in this process as a worker flies them).
* :func:`campaign_wall` — wall time of whole campaigns (every controller on every draw) on a
  process pool, at two sizes, and the 1000-draw campaign projected from them.
* :func:`startup_times` — ``import quadmpc`` (``python -X importtime``) and
  ``quadmpc --help``, each in a fresh interpreter.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from collections.abc import Sequence
from typing import Any

from quadmpc.experiments.montecarlo import run_campaign, run_chunk
from quadmpc.experiments.montecarlo_config import MonteCarloConfig
from quadmpc.world.environment import clear_wind_tables

__all__ = ["campaign_wall", "flight_cpu", "startup_times"]


def flight_cpu(controllers: Sequence[str] | None = None, seed: int = 2026, draws: int = 8,
               batches: int = 3) -> dict[str, Any]:
    """CPU time of one perturbed campaign flight per controller [s].

    Each controller flies draw 0 once (its construction and first-use costs), then
    ``batches`` batches of draws ``1 … draws`` with the wind tables cleared before each
    batch (a worker computes each draw's wind once); the figure is the best batch's CPU
    time (``time.process_time``) divided by ``draws``.

    Parameters
    ----------
    controllers : sequence of str, optional
        Campaign controller names (default: all of ``quadmpc montecarlo``'s).
    seed : int
        Campaign seed.
    draws, batches : int
        Draws per batch and batches (>= 1).

    Returns
    -------
    dict
        ``{"duration_s", "draws", "batches", "by_controller": {name: {"cpu_s",
        "cpu_s_batches"}}}``.
    """
    if draws < 1 or batches < 1:
        raise ValueError(f"draws and batches must be >= 1, got {draws!r}, {batches!r}")
    cfg = MonteCarloConfig(runs=draws + 1, seed=seed)
    names = list(controllers) if controllers is not None else list(cfg.controllers)
    out: dict[str, Any] = {}
    for name in names:
        run_chunk((cfg, name, [0]))
        per = []
        for _ in range(batches):
            clear_wind_tables()
            t0 = time.process_time()
            run_chunk((cfg, name, list(range(1, draws + 1))))
            per.append((time.process_time() - t0) / draws)
        out[name] = {"cpu_s": min(per), "cpu_s_batches": per}
    return {"duration_s": float(cfg.duration), "draws": draws, "batches": batches,
            "by_controller": out}


def campaign_wall(sizes: tuple[int, int] = (20, 60), workers: int = 2, seed: int = 2026,
                  project_to: int = 1000) -> dict[str, Any]:
    """Wall time of whole campaigns at two sizes, and ``project_to`` draws projected.

    A campaign costs a fixed part (the pool's start-up, each chunk's controller builds) and
    a part per draw; the two sizes give both (``per_draw = Δwall / Δdraws``, ``fixed = wall
    − per_draw · draws``), so the projection is ``fixed + per_draw · project_to``.

    Parameters
    ----------
    sizes : (int, int)
        Draws of the two campaigns (``0 < sizes[0] < sizes[1]``).
    workers : int
        Process-pool size.
    seed : int
    project_to : int
        Draws of the projected campaign.

    Returns
    -------
    dict
        ``{"workers", "controllers", "runs": [r1, r2], "wall_s": [w1, w2], "per_draw_s",
        "fixed_s", "projected_runs", "projected_wall_s"}``.
    """
    if not 0 < sizes[0] < sizes[1]:
        raise ValueError(f"sizes must be two draw counts 0 < a < b, got {sizes!r}")
    walls = []
    for runs in sizes:
        cfg = MonteCarloConfig(runs=runs, seed=seed)
        clear_wind_tables()
        t0 = time.perf_counter()
        res = run_campaign(cfg, workers=workers, progress=False)
        walls.append(time.perf_counter() - t0)
        if res.failures:
            raise RuntimeError(f"the {runs}-draw campaign had failures: {res.failures}")
    per = (walls[1] - walls[0]) / (sizes[1] - sizes[0])
    fixed = max(walls[0] - per * sizes[0], 0.0)
    return {"workers": workers, "controllers": list(MonteCarloConfig().controllers),
            "runs": list(sizes), "wall_s": walls, "per_draw_s": per, "fixed_s": fixed,
            "projected_runs": project_to, "projected_wall_s": fixed + per * project_to}


def _run(args: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, check=True, timeout=120)
    return time.perf_counter() - t0, done.stderr


def startup_times(repeats: int = 3) -> dict[str, Any]:
    """``import quadmpc`` and ``quadmpc --help``, each in a fresh interpreter (best of
    ``repeats``).

    Returns
    -------
    dict
        ``import_s`` (cumulative ``quadmpc`` import time reported by ``-X importtime``)
        [s], ``help_wall_s`` (wall time of ``python -m quadmpc --help``, interpreter start
        included) [s].
    """
    imp, helps = [], []
    for _ in range(max(int(repeats), 1)):
        _, err = _run([sys.executable, "-X", "importtime", "-c", "import quadmpc"])
        got = re.findall(r"\|\s*(\d+)\s*\|\s*quadmpc\s*$", err, re.MULTILINE)
        if got:
            imp.append(int(got[-1]) * 1e-6)
        helps.append(_run([sys.executable, "-m", "quadmpc", "--help"])[0])
    return {"import_s": min(imp) if imp else None, "help_wall_s": min(helps),
            "repeats": max(int(repeats), 1)}
