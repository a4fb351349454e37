"""``quadmpc montecarlo``: robustness campaign over random worlds, every controller on the same
draws; writes ``campaign.json``, ``runs.csv``, ``montecarlo.json`` and ``montecarlo.png``.

Rows are appended to ``runs.csv`` as each chunk of draws finishes; an interrupted campaign
leaves them there (and the folder's ``PARTIAL.json`` marker), and ``--resume`` flies only the
draws still missing. ``--vehicle NAME`` flies the campaign on a preset of
:mod:`quadmpc.vehicles`, its perturbations scaled to that vehicle
(:class:`~quadmpc.experiments.montecarlo_scale.VehicleScale`).
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from quadmpc.commands._common import (
    add_progress_argument,
    add_vehicle_argument,
    check_workers,
    open_output,
    progress_enabled,
    write_json,
)
from quadmpc.errors import ConfigError

NAME = "montecarlo"
HELP = ("Monte-Carlo robustness campaign: random initial states, mass/inertia errors, wind with "
        "gusts and a weak motor; every controller on the same draws")

FLAGS = {"runs": "--runs", "seed": "--seed", "duration": "--duration",
         "settle_time": "--settle-time", "threshold": "--threshold", "reference": "--reference",
         "controllers": "--controllers", "motor_tau": "--motor-tau", "noise_position": "--noise",
         "vehicle": "--vehicle"}
"""Settings field names → the flags that set them (for error messages)."""

CAMPAIGN_CONTROLLERS = ("mpc_paper", "mpc_preview", "mpc_offset_free", "pid", "pid_tuned")
"""The campaign's controller names (the keys of
:data:`quadmpc.experiments.montecarlo_config.CONTROLLER_SPECS`, listed here so that ``--help``
needs no import of the experiments)."""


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
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted campaign in --out: fly only the draws "
                        "missing from its runs.csv (same settings required)")
    p.add_argument("--duration", type=float, default=12.0, help="run length [s] (default 12)")
    p.add_argument("--settle-time", type=float, default=5.0,
                   help="RMSE is measured after this time [s] (default 5)")
    p.add_argument("--threshold", type=float, default=0.15,
                   help="tracked if that 3-D RMSE is below this [m] (default 0.15)")
    p.add_argument("--reference", choices=["circle", "hover"], default="circle",
                   help="reference: the 1 m circle at 0.5 rad/s (default) or a hover point")
    p.add_argument("--controllers", default=",".join(CAMPAIGN_CONTROLLERS),
                   help=f"comma-separated subset of {','.join(CAMPAIGN_CONTROLLERS)}, and "
                        "plug-ins module:attribute (a factory (params, dt) -> controller)")
    p.add_argument("--motor-tau", type=float, help="add a first-order motor lag [s]")
    p.add_argument("--noise", type=float, default=0.0,
                   help="add sensor noise: position std [m] (other states scaled alike)")
    add_vehicle_argument(p, "the plant and every controller's model, its recommended dt "
                            "(0.02 s but on the paper's vehicle), the draws' forces scaled "
                            "with its weight (default: bresciani, the paper's)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    add_progress_argument(p)


def settings_from_args(args: argparse.Namespace) -> Any:
    """The campaign's validated :class:`~quadmpc.config.MonteCarloSettings` from the flags
    (errors name the settings field)."""
    from quadmpc.config import MonteCarloSettings

    return MonteCarloSettings.from_dict(
        {"runs": args.runs, "seed": args.seed, "duration": args.duration,
         "settle_time": args.settle_time, "threshold": args.threshold,
         "reference": args.reference, "controllers": str(args.controllers),
         "motor_tau": args.motor_tau, "noise_position": args.noise,
         **({} if args.vehicle is None else {"vehicle": args.vehicle})},
        known_controllers=list(CAMPAIGN_CONTROLLERS))


def _config(args: argparse.Namespace) -> Any:
    from quadmpc.experiments.montecarlo_config import MonteCarloConfig

    settings = settings_from_args(args)
    try:
        return MonteCarloConfig(**settings.to_dict())
    except (TypeError, ValueError) as exc:
        raise ConfigError(str(exc)) from exc


def campaign_record(cfg: Any) -> dict[str, Any]:
    """What ``campaign.json`` holds: every setting that decides the draws and their rows."""
    from dataclasses import asdict

    d = asdict(cfg)
    d["controllers"] = list(cfg.controllers)
    return d


def _check_resumable(out: Any, cfg: Any) -> None:
    """A resumed campaign must have the settings of the one it continues."""
    p = out.root / "campaign.json"
    if not p.is_file():
        raise ConfigError(f"--resume: {out.root} holds no campaign.json (nothing to resume)")
    from quadmpc.runtime.safeio import read_text_bounded

    try:
        before = json.loads(read_text_bounded(p, what="campaign record"))
    except ValueError as exc:
        raise ConfigError(f"--resume: {p} is not readable JSON ({exc})") from exc
    now = json.loads(json.dumps(campaign_record(cfg)))
    if not isinstance(before, dict):
        raise ConfigError(f"--resume: {p} does not hold a campaign record")
    before.setdefault("vehicle", "bresciani")  # records written before vehicles were named
    diff = sorted(k for k in set(before) | set(now) if before.get(k) != now.get(k))
    if diff:
        k = diff[0]
        raise ConfigError(f"--resume: the settings differ from the campaign in {out.root} "
                          f"({', '.join(diff[:6])}; e.g. {k} was {before.get(k)!r:.60}, now "
                          f"{now.get(k)!r:.60}); give the same flags, or start afresh with "
                          "--force")


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc montecarlo``."""
    from quadmpc.experiments.parallel import check_scheduler

    cfg = _config(args)
    check_workers(args.workers)
    check_scheduler(args.dask_scheduler, connect=True)
    if args.resume and args.force:
        raise ConfigError("give --resume (continue the campaign in --out) or --force (start "
                          "afresh, overwriting it), not both")
    with open_output(args, NAME) as out:
        return _campaign(args, cfg, out)


def _campaign(args: argparse.Namespace, cfg: Any, out: Any) -> int:
    from quadmpc.experiments.montecarlo import run_campaign
    from quadmpc.experiments.montecarlo_plot import plot_errors
    from quadmpc.experiments.montecarlo_rows import RowLog, read_rows

    resume = bool(args.resume)
    if resume:
        _check_resumable(out, cfg)
    names = ("montecarlo.json", "runs.csv", "campaign.json",
             *(() if args.no_plot else ("montecarlo.png",)))
    t = out.files(*names, allow_existing=resume)
    json_path, csv_path, fig_path = t["montecarlo.json"], t["runs.csv"], t.get("montecarlo.png")
    try:  # every row read back is checked: a summary is never built from a wrong one
        done = read_rows(csv_path, cfg.controllers, cfg.runs, campaign=cfg) if resume else []
    except ConfigError as exc:
        raise ConfigError(f"--resume: {exc} (delete that line to fly its draw again, or start "
                          "afresh with --force)") from exc
    out.write_text("campaign.json", json.dumps(campaign_record(cfg), indent=1) + "\n",
                   allow_existing=resume)
    total = cfg.runs * len(cfg.controllers)
    print(f"montecarlo: {cfg.runs} draws x {len(cfg.controllers)} controllers "
          f"({', '.join(cfg.controllers)}) on {cfg.vehicle}, seed {cfg.seed}, "
          f"{cfg.duration:g} s runs at dt = {cfg.dt:g} s"
          + (f"; resuming: {len(done)} of {total} runs already done" if resume else ""))
    t0 = time.perf_counter()
    with RowLog(csv_path, done) as log:  # rows appended as chunks finish
        try:
            result = run_campaign(cfg, workers=args.workers, scheduler=args.dask_scheduler,
                                  progress=progress_enabled(args), on_rows=log.add, done=done)
        except KeyboardInterrupt:
            print(f"montecarlo: interrupted; the finished runs are in {csv_path} (continue "
                  "with --resume)", flush=True)
            raise
    wall = time.perf_counter() - t0
    with RowLog(csv_path, result.rows):  # the whole table again, sorted
        pass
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


def _print_table(result: Any) -> None:
    s = result.summary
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
