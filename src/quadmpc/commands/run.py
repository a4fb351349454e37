"""``quadmpc run``: one scenario, one controller, closed loop; metrics, trajectory, figure."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Callable, Iterator
from typing import Any

from quadmpc.commands._common import (
    add_progress_argument,
    add_scenario_arguments,
    open_output,
    progress_enabled,
    scenario_table,
    vehicle_overrides_from_args,
    write_json,
)
from quadmpc.commands.rotorpy_study import check_case, fly
from quadmpc.errors import ConfigError

NAME = "run"
HELP = "run one scenario (hover, circle, helix or a TOML file) in closed loop"
FLAGS = {"overrides": "--set", "params.preset": "--vehicle"}
"""Library field names → the flags that set them (for error messages)."""

_OPTION_FIELDS = {"controller": "controller.kind", "duration": "duration",
                  "horizon": "controller.mpc.horizon", "mode": "controller.mpc.mode",
                  "terminal": "controller.mpc.terminal"}


def flag_map(args: argparse.Namespace) -> dict[str, str]:
    """:data:`FLAGS` plus the scenario fields set by the flags given on this command line."""
    out = dict(FLAGS)
    for opt, fld in _OPTION_FIELDS.items():
        if getattr(args, opt, None) is not None:
            out[fld] = "--" + opt
    return out

CONTROLLER_HELP = ("controller: mpc, lqr, pid (the stable 'tuned' gains unless the scenario "
                   "names a preset), or a plug-in module:attribute (a factory "
                   "f(params, dt, **options) -> controller; options from [controller.plugin])")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``run``."""
    add_scenario_arguments(p)
    p.add_argument("--controller", metavar="NAME", help=CONTROLLER_HELP)
    p.add_argument("--mode", choices=["paper", "preview"], help="MPC target mode")
    p.add_argument("--horizon", type=int, help="MPC horizon N (>= 1)")
    p.add_argument("--coupled", action="store_true", help="one 12-state MPC instead of four")
    p.add_argument("--terminal", choices=["none", "cost", "set"], help="MPC terminal ingredient")
    p.add_argument("--offset-free", action="store_true",
                   help="MPC with a disturbance estimator (offset-free tracking)")
    p.add_argument("--duration", type=float, help="run length [s]")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any scenario key by its dotted path, e.g. "
                        "--set reference.radius=2 (repeatable)")
    p.add_argument("--plant", choices=["native", "rotorpy"], default="native",
                   help="simulator: the package's own plant, or RotorPy (needs "
                        'pip install "quadmpc[rotorpy]"; see docs/rotorpy.md)')
    p.add_argument("--wind", type=float, metavar="SPEED",
                   help="with --plant rotorpy: constant wind [m/s] blowing towards north")
    p.add_argument("--baseline", choices=["se3"],
                   help="with --plant rotorpy: also fly RotorPy's SE3Control on the same case "
                        "(its numbers under 'baseline' in metrics.json)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    add_progress_argument(p)


@contextlib.contextmanager
def _progress_bar(label: str, enabled: bool) -> Iterator[Callable[[int, int], None] | None]:
    """A ``progress(k, n)`` callback drawing a tqdm bar on stderr, or ``None``."""
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=None, desc=label, unit="step", file=sys.stderr, leave=False)

    def update(k: int, n: int) -> None:
        if bar.total != n:
            bar.total = n
        bar.update(k - bar.n)

    try:
        yield update
    finally:
        bar.close()


def overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Dotted-path overrides from the flags of ``run``."""
    from quadmpc.config import parse_overrides

    ov: dict[str, Any] = {**vehicle_overrides_from_args(args), **parse_overrides(args.set)}
    if args.controller:
        ov["controller.kind"] = args.controller
    if args.duration is not None:
        ov["duration"] = args.duration
    mpc_flags = {"horizon": args.horizon, "mode": args.mode, "terminal": args.terminal,
                 "coupled": True if args.coupled else None,
                 "offset_free": True if args.offset_free else None}
    used = {k: v for k, v in mpc_flags.items() if v is not None}
    if used:
        kind = ov.get("controller.kind")
        if kind not in (None, "mpc"):
            names = ", ".join("--" + k.replace("_", "-") for k in used)
            raise ConfigError(f"{names} apply to --controller mpc, not {kind}")
        ov["controller.kind"] = "mpc"
        for k, v in used.items():
            ov[f"controller.mpc.{k}"] = v
    return ov


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc run``."""
    from quadmpc.argcheck import sanitize_name
    from quadmpc.experiments.scenario import load_scenario, run_scenario

    _, table = scenario_table(args)
    scenario = load_scenario(table, overrides_from_args(args))
    rotorpy = args.plant == "rotorpy"
    if not rotorpy and (args.wind is not None or args.baseline):
        raise ConfigError("--wind and --baseline need --plant rotorpy")
    if args.wind is not None and not (math.isfinite(args.wind) and abs(args.wind) <= 50):
        raise ConfigError(f"--wind must be a speed in [-50, 50] m/s, got {args.wind}")
    if rotorpy:
        check_case(scenario)
    controller = scenario.build_controller()  # validate everything before touching --out
    with open_output(args, NAME) as out:
        names = ("metrics.json", "trajectory.csv", "result.json",
                 *(() if args.no_plot else ("run.png",)))
        targets = out.files(*names)
        fig_path = targets.get("run.png")
        name = sanitize_name(scenario.name, 80)
        with _progress_bar(f"{name}/{scenario.controller}",
                           progress_enabled(args)) as progress:
            if rotorpy:
                result, extra = fly(scenario, controller, wind=args.wind,
                                    baseline=args.baseline, progress=progress)
            else:
                result, extra = run_scenario(scenario, controller, progress=progress), {}
        result.save(out.root)
        write_json(targets["metrics.json"], {**result.metrics, "scenario": scenario.name,
                                             "controller": scenario.controller,
                                             "controller_options": scenario.controller_options,
                                             "settings": scenario.describe(), **extra})
        if fig_path is not None:
            from quadmpc.plots.runs import plot_run, vehicle_label

            plot_run(result, fig_path, vehicle=vehicle_label(
                scenario.params, scenario.vehicle.preset if scenario.vehicle else None))
    r = result.metrics["rmse"]
    print(f"{name} / {sanitize_name(scenario.controller, 80)}: "
          f"exit={result.exit_reason.value}  "
          f"RMSE x={r['x']:.4g} y={r['y']:.4g} z={r['z']:.4g} m"
          + (f"  (SE3 baseline: 3-D {extra['baseline']['rmse']['xyz']:.4g} m, "
             f"{extra['baseline']['exit_reason']})" if "baseline" in extra else "")
          + f"  -> {out.root}")
    return 0
