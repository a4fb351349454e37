"""``quadmpc sweep``: one scenario over a grid of parameters, on a local pool or a Dask cluster."""

from __future__ import annotations

import argparse
import time
from typing import Any

from quadmpc.commands._common import (
    add_progress_argument,
    add_scenario_arguments,
    check_workers,
    open_output,
    progress_enabled,
    scenario_table,
    vehicle_overrides_from_args,
)
from quadmpc.commands.run import CONTROLLER_HELP
from quadmpc.errors import ConfigError

NAME = "sweep"
HELP = ("run a scenario over a parameter grid (e.g. --param horizon=3,5,10,20 "
        "--param q_scale=0.1,1,10) and write sweep.csv + sweep.json")
FLAGS = {"overrides": "--set", "grid": "--param"}
"""Library field names → the flags that set them (for error messages)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``sweep``."""
    add_scenario_arguments(p)
    p.add_argument("--param", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="a swept parameter: an alias (horizon, mode, coupled, terminal, q_scale, "
                        "r_scale, controller, duration, dt) or any dotted scenario path such as "
                        "reference.radius; repeat for a Cartesian grid")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="fixed override applied to every point (repeatable)")
    p.add_argument("--controller", metavar="NAME",
                   help="for every point (default: the scenario's); " + CONTROLLER_HELP)
    p.add_argument("--workers", type=int, help="local process-pool size (default: all CPUs; "
                                                "1 = sequential)")
    p.add_argument("--dask-scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786 "
                        "(needs: pip install quadmpc[dask])")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    add_progress_argument(p)


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc sweep``."""
    from quadmpc.config import parse_overrides
    from quadmpc.experiments.parallel import check_scheduler
    from quadmpc.experiments.scenario import load_scenario
    from quadmpc.experiments.sweep import (
        check_param_names,
        expand_grid,
        parse_param,
        run_sweep,
    )
    from quadmpc.experiments.tasks import RunSpec, validate_specs

    source, _ = scenario_table(args)
    if not args.param:
        raise ConfigError("give at least one --param NAME=V1,V2,...")
    check_workers(args.workers)
    grid: dict[str, list[Any]] = {}
    for text in args.param:
        name, values = parse_param(text)
        if name in grid:
            raise ConfigError(f"--param {name} given twice")
        grid[name] = values
    base: dict[str, Any] = {**vehicle_overrides_from_args(args), **parse_overrides(args.set)}
    if args.controller:
        base["controller.kind"] = args.controller
    load_scenario(source, base)  # the base scenario's own error first
    check_param_names(source, grid, base)
    validate_specs([RunSpec(source, {**base, **p}) for p in expand_grid(grid)])
    check_scheduler(args.dask_scheduler, connect=True)
    with open_output(args, NAME) as out:
        return _sweep(args, out, source, grid, base, run_sweep)


def _sweep(args: argparse.Namespace, out: Any, source: str, grid: dict[str, list[Any]],
           base: dict[str, Any], run_sweep: Any) -> int:
    t = out.files("sweep.csv", "sweep.json")
    csv_path, json_path = t["sweep.csv"], t["sweep.json"]
    from quadmpc.argcheck import sanitize_name

    label = sanitize_name(args.config or source)
    n = 1
    for v in grid.values():
        n *= len(v)
    where = f"on the Dask scheduler {args.dask_scheduler}" if args.dask_scheduler else (
        "sequentially" if args.workers == 1 else
        f"on {args.workers} local workers" if args.workers else "on a local process pool")
    print(f"sweep {label}: {n} point{'s' if n != 1 else ''} {where}")
    t0 = time.perf_counter()
    res = run_sweep(source, grid, base, workers=args.workers, scheduler=args.dask_scheduler,
                    progress=progress_enabled(args))
    wall = time.perf_counter() - t0
    res.to_csv(csv_path)
    res.to_json(json_path)
    failed = [(p, e) for p, e in zip(res.points, res.errors, strict=True) if e]
    for p, e in failed:
        print(f"  failed point {p}: {e}")
    print(f"{n - len(failed)}/{n} points ran in {wall:.1f} s -> {csv_path}, {json_path}")
    return 0 if not failed else 1
