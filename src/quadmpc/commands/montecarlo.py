"""``quadmpc montecarlo``: robustness campaign over random worlds, every controller on the same
draws; writes ``montecarlo.json``, ``runs.csv`` and ``montecarlo.png``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from ..config import MonteCarloSettings
from ..errors import ConfigError
from ..experiments.montecarlo import (
    CONTROLLER_SPECS,
    CampaignResult,
    MonteCarloConfig,
    plot_errors,
    run_campaign,
    summarize,
)
from ..io import write_csv
from ._common import OutputDir, add_progress_argument, progress_enabled, write_json

NAME = "montecarlo"
HELP = ("Monte-Carlo robustness campaign: random initial states, mass/inertia errors, wind with "
        "gusts and a weak motor; every controller on the same draws")

FLAGS = {"runs": "--runs", "seed": "--seed", "duration": "--duration",
         "settle_time": "--settle-time", "threshold": "--threshold", "reference": "--reference",
         "controllers": "--controllers", "motor_tau": "--motor-tau", "noise_position": "--noise"}
"""Settings field names → the flags that set them (for error messages)."""

ROW_FIELDS = ("controller", "draw", "exit_reason", "t_end", "rmse_after_settle",
              "max_error_after_settle", "tracked", "input_violations", "fallback_steps", "steps")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``montecarlo``."""
    p.add_argument("--runs", type=int, required=True, help="number of random draws (>= 1)")
    p.add_argument("--seed", type=int, default=0, help="campaign seed (default 0)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--workers", type=int, help="local process-pool size (default: all CPUs; "
                                                "1 = sequential)")
    p.add_argument("--dask-scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster (needs quadmpc[dask])")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    p.add_argument("--duration", type=float, default=12.0, help="run length [s] (default 12)")
    p.add_argument("--settle-time", type=float, default=5.0,
                   help="RMSE is measured after this time [s] (default 5)")
    p.add_argument("--threshold", type=float, default=0.15,
                   help="tracked if that 3-D RMSE is below this [m] (default 0.15)")
    p.add_argument("--reference", choices=["circle", "hover"], default="circle",
                   help="reference: the 1 m circle at 0.5 rad/s (default) or a hover point")
    p.add_argument("--controllers", default=",".join(CONTROLLER_SPECS),
                   help=f"comma-separated subset of {','.join(CONTROLLER_SPECS)}")
    p.add_argument("--motor-tau", type=float, help="add a first-order motor lag [s]")
    p.add_argument("--noise", type=float, default=0.0,
                   help="add sensor noise: position std [m] (other states scaled alike)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    add_progress_argument(p)


def settings_from_args(args: argparse.Namespace) -> MonteCarloSettings:
    """The campaign's validated settings from the flags (errors name the settings field)."""
    return MonteCarloSettings.from_dict(
        {"runs": args.runs, "seed": args.seed, "duration": args.duration,
         "settle_time": args.settle_time, "threshold": args.threshold,
         "reference": args.reference, "controllers": str(args.controllers),
         "motor_tau": args.motor_tau, "noise_position": args.noise},
        known_controllers=list(CONTROLLER_SPECS))


def _config(args: argparse.Namespace) -> MonteCarloConfig:
    settings = settings_from_args(args)
    try:
        return MonteCarloConfig(**settings.to_dict())
    except (TypeError, ValueError) as exc:
        raise ConfigError(str(exc)) from exc


def _write_rows(path: Path, rows: list[dict[str, Any]]) -> None:
    write_csv(path, rows, ROW_FIELDS)


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc montecarlo``."""
    cfg = _config(args)
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    out = OutputDir(args.out, args.force)
    json_path, csv_path = out.file("montecarlo.json"), out.file("runs.csv")
    fig_path = None if args.no_plot else out.file("montecarlo.png")
    print(f"montecarlo: {cfg.runs} draws x {len(cfg.controllers)} controllers "
          f"({', '.join(cfg.controllers)}), seed {cfg.seed}, {cfg.duration:g} s runs")
    t0 = time.perf_counter()

    def save_partial(rows: list[dict[str, Any]]) -> None:
        _write_rows(csv_path, rows)  # nothing lost if the campaign is interrupted

    try:
        result = run_campaign(cfg, workers=args.workers, scheduler=args.dask_scheduler,
                              progress=progress_enabled(args), on_rows=save_partial)
    except KeyboardInterrupt:
        print(f"montecarlo: interrupted; partial rows kept in {csv_path}")
        raise
    wall = time.perf_counter() - t0
    _write_rows(csv_path, result.rows)
    doc = result.to_dict()
    doc["wall_time_s"] = wall
    write_json(json_path, doc)
    if fig_path is not None:
        plot_errors(result, fig_path)
    _print_table(result)
    if result.failures:
        print(f"montecarlo: {len(result.failures)} task(s) failed: {result.failures[0]}")
    print(f"montecarlo: {wall:.1f} s -> {out.root}")
    return 0 if not result.failures else 1


def _print_table(result: CampaignResult) -> None:
    s = result.summary or summarize(result.rows, result.config)
    print(f"{'controller':<16} {'tracked':>8} {'95% Wilson':>15} {'p50 [m]':>9} {'p95 [m]':>9} "
          f"{'viol':>5} {'fallb':>6}  early exits")
    for name, v in s.items():
        lo, hi = v["fraction_tracked_wilson95"]
        p50 = "-" if v["rmse_p50_m"] is None else f"{v['rmse_p50_m']:.3f}"
        p95 = "-" if v["rmse_p95_m"] is None else f"{v['rmse_p95_m']:.3f}"
        exits = ", ".join(f"{k}: {n}" for k, n in v["early_exits"].items()) or "none"
        print(f"{name:<16} {100 * v['fraction_tracked']:7.1f}% [{100 * lo:5.1f}, {100 * hi:5.1f}]% "
              f"{p50:>9} {p95:>9} {v['input_violation_steps']:>5} {v['fallback_steps']:>6}  "
              f"{exits}")
