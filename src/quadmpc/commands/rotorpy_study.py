"""``quadmpc rotorpy-study``: the package's MPC against RotorPy's SE3Control, in RotorPy.

Also the RotorPy side of ``quadmpc run --plant rotorpy`` (:func:`fly`). RotorPy is imported
only when one of them runs; without it both exit with status 2 and a line naming the extra
to install.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from types import ModuleType
from typing import Any

from quadmpc.commands._common import add_progress_argument, open_output, progress_enabled
from quadmpc.errors import ConfigError

NAME = "rotorpy-study"
HELP = ("fly MPC (paper, preview, offset-free) and RotorPy's SE3Control in RotorPy on the "
        "Crazyflie and the Hummingbird, with and without wind; table, figure, study.html")

CASE_NAMES = ("circle", "circle_fast", "helix", "step")
WIND_NAMES = ("calm", "wind")
CONTROLLER_NAMES = ("mpc_paper", "mpc_preview", "mpc_offset_free", "se3")
OUTPUTS = ("rotorpy_study.json", "rotorpy_study.md", "rotorpy_study.png", "study.html")


def load_study(what: str = "this command") -> ModuleType:
    """:mod:`quadmpc.experiments.rotorpy_study`, or a :class:`ConfigError` naming the extra
    when RotorPy is not installed."""
    try:
        return importlib.import_module("quadmpc.experiments.rotorpy_study")
    except ImportError as exc:
        if importlib.util.find_spec("rotorpy") is None:
            raise ConfigError(f"{what} needs RotorPy, which is not installed; install it with "
                              'pip install "quadmpc[rotorpy]"') from exc
        raise


def check_case(scenario: Any) -> None:
    """Refuse, before anything runs, what ``--plant rotorpy`` cannot fly: RotorPy missing, or
    a scenario with ``[disturbance]``/``[mismatch]`` tables (RotorPy's plant takes wind only,
    from ``--wind``)."""
    load_study("--plant rotorpy")
    if getattr(scenario, "perturbation", None) is not None:
        raise ConfigError("--plant rotorpy does not apply the scenario's [disturbance] and "
                          "[mismatch] tables; remove them (wind: --wind SPEED)")


def fly(scenario: Any, controller: Any, *, wind: float | None, baseline: str | None,
        progress: Any = None) -> tuple[Any, dict[str, Any]]:
    """Fly ``scenario`` with ``controller`` in RotorPy (``quadmpc run --plant rotorpy``).

    Parameters
    ----------
    scenario : Scenario
        Its vehicle is flown (RotorPy's own parameter set for the Crazyflie and the
        Hummingbird presets); it starts from the scenario's initial state.
    controller : Controller
        Built for the scenario.
    wind : float or None
        Constant wind speed [m/s] blowing towards north (NED +x).
    baseline : {"se3"} or None
        Also fly RotorPy's SE3Control on the same case.
    progress : callable, optional
        ``progress(k, n)`` after each controller step.

    Returns
    -------
    (SimResult, dict)
        The flight and the extra ``metrics.json`` entries: ``plant`` (simulator, vehicle,
        rate, drag, wind) and, with a baseline, ``baseline`` (``rmse``, ``rmse_steady``, …).
    """
    study = load_study("--plant rotorpy")
    name, qp = study.scenario_vehicle(scenario)
    wind_ned = None if wind is None else (float(wind), 0.0, 0.0)
    res = study.run_scenario_rotorpy(scenario, controller, vehicle=qp | {"name": name},
                                     wind=wind_ned, progress=progress)
    meta = res.metadata
    extra: dict[str, Any] = {"plant": {k: meta.get(k) for k in (
        "plant", "vehicle", "plant_rate_hz", "aero", "control_abstraction", "wind_ned")}}
    if baseline == "se3":
        se3 = study.run_scenario_se3(scenario, vehicle=qp | {"name": name}, wind=wind_ned)
        extra["baseline"] = study.baseline_entry(se3)
    return res, extra


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``rotorpy-study``."""
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quick", action="store_true",
                   help="a short study: Crazyflie, circle and step, calm and wind, 2 s runs")
    p.add_argument("--duration", type=float, help="run length [s] (default 20, --quick 2)")
    p.add_argument("--vehicles", nargs="+", choices=["crazyflie2", "hummingbird"],
                   metavar="NAME", help="crazyflie2 and/or hummingbird (default both)")
    p.add_argument("--cases", nargs="+", choices=CASE_NAMES, metavar="CASE",
                   help=f"some of {', '.join(CASE_NAMES)} (default all)")
    p.add_argument("--winds", nargs="+", choices=WIND_NAMES, metavar="WIND",
                   help="calm and/or wind (1 m/s towards north; default both)")
    p.add_argument("--controllers", nargs="+", choices=CONTROLLER_NAMES, metavar="NAME",
                   help=f"some of {', '.join(CONTROLLER_NAMES)} (default all)")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    add_progress_argument(p)


def _settings(args: argparse.Namespace) -> dict[str, Any]:
    kw: dict[str, Any] = {}
    if args.quick:
        kw.update({"vehicles": ("crazyflie2",), "cases": ("circle", "step"),
                   "winds": WIND_NAMES, "duration": 2.0})
    for key in ("vehicles", "cases", "winds", "controllers"):
        if getattr(args, key):
            kw[key] = tuple(getattr(args, key))
    if args.duration is not None:
        from quadmpc.defaults import check_duration

        try:
            kw["duration"] = check_duration(args.duration, "--duration")
        except (TypeError, ValueError) as exc:
            raise ConfigError(str(exc)) from exc
    return kw


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc rotorpy-study``."""
    kw = _settings(args)
    study = load_study("quadmpc rotorpy-study")
    n = 1
    for key, default in (("vehicles", 2), ("cases", 4), ("winds", 2), ("controllers", 4)):
        n *= len(kw[key]) if key in kw else default
    with open_output(args, "rotorpy-study") as out:
        out.files(*OUTPUTS)  # refuse to overwrite before anything is flown
        bar = None
        if progress_enabled(args):
            from tqdm import tqdm

            bar = tqdm(total=n, desc="rotorpy-study", unit="run", file=sys.stderr)

        def progress(line: str) -> None:
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(" ".join(line.split()[:4]), refresh=True)

        try:
            res = study.run_study(out.root, progress=progress, **kw)
        finally:
            if bar is not None:
                bar.close()
    from quadmpc.experiments.rotorpy_report import losses

    lost = losses(res)
    print(res["table"], end="")
    verdict = (f"preview/offset-free runs not beating SE3: {len(lost)}"
               if "se3" in res["config"]["controllers"] else "SE3 not flown: no comparison")
    print(f"{len(res['runs'])} runs in {res['wall_s']:.0f} s; {verdict}  -> "
          f"{out.root / 'study.html'}")
    return 0
