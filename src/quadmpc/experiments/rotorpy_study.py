"""Scenarios in RotorPy, and the study: quadmpc's MPC against RotorPy's SE3 controller.

:func:`run_scenario_rotorpy` flies a :class:`~quadmpc.experiments.scenario.Scenario` (its
reference, duration, sample time and controller options) in RotorPy on a RotorPy vehicle and
returns the same :class:`~quadmpc.sim.SimResult` and metrics as the package's own plant;
:func:`run_scenario_se3` flies RotorPy's ``SE3Control`` on the same case.

:func:`run_study` compares MPC (paper mode, preview mode, offset-free) with SE3Control on four
cases (circle r = 1 m at 0.5 rad/s and at 2 rad/s, helix r = 1 m at 1 rad/s climbing 0.1 m/s,
1 m altitude step from hover), with and without a 1 m/s wind from the north, on the Crazyflie
2.0 and the AscTec Hummingbird: 3-D RMSE over the whole run and over t ≥ 5 s, ratios to SE3,
a table, a figure and a JSON file. Needs RotorPy (``pip install "quadmpc[rotorpy]"``).

Run it with ``quadmpc rotorpy-study --out DIR`` (or ``python -m quadmpc.experiments.rotorpy_study
--out DIR``).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadmpc.constraints import table_i_input_box, table_i_state_box
from quadmpc.experiments.factory import build_controller, guard_controller, guard_summary
from quadmpc.experiments.rotorpy_report import plot_study, study_page, study_table
from quadmpc.experiments.scenario import Scenario
from quadmpc.integrations.rotorpy import (
    params_from_rotorpy,
    resolve_vehicle,
    rotorpy_params,
    rotorpy_vehicle,
    simulate_rotorpy,
    simulate_se3,
    vehicle_names,
)
from quadmpc.references.sample import Reference
from quadmpc.references.shapes import Circle, Helix, Hover
from quadmpc.runtime.io import write_json
from quadmpc.sim.result import SimResult
from quadmpc.vehicles.params import BRESCIANI
from quadmpc.vehicles.presets import recommended_dt

__all__ = ["CASES", "CONTROLLERS", "QUICK", "WINDS", "Case", "baseline_entry", "main",
           "run_scenario_rotorpy", "run_scenario_se3", "run_study", "scenario_vehicle"]

ROTORPY_G = 9.81
"""RotorPy's gravity [m/s²] (fixed in its ``Multirotor``)."""


# ------------------------------------------------------------------ scenarios
def _scenario_case(scenario: Scenario, initial: str) -> tuple[Any, Any]:
    if initial not in ("scenario", "trimmed"):
        raise ValueError(f"initial must be 'scenario' or 'trimmed', got {initial!r}")
    x0 = scenario.x0 if initial == "scenario" else None
    end = scenario.reference.sample(scenario.duration)
    start = scenario.reference.sample(0.0)
    setpoint = isinstance(scenario.reference, Hover) or bool(
        np.allclose(start.position, end.position) and np.allclose(start.velocity, 0.0))
    return x0, (np.asarray(end.position) if setpoint else None)


def scenario_vehicle(scenario: Scenario) -> tuple[str, dict[str, Any]]:
    """The RotorPy vehicle that flies a scenario's vehicle: ``(name, quad_params)``.

    RotorPy's own parameter set (full aerodynamics: rotor drag, parasitic drag, translational
    lift) where the scenario's ``params`` are exactly a RotorPy vehicle's
    (:func:`~quadmpc.integrations.rotorpy.params_from_rotorpy`: the Crazyflie and Hummingbird
    presets); otherwise :func:`~quadmpc.integrations.rotorpy.rotorpy_params` of them, with
    the ``[plant]`` motor lag when one is set (RotorPy always models a lag: 1 ms otherwise).

    Raises
    ------
    ValueError
        A gravity other than RotorPy's 9.81 m/s².
    """
    prm = scenario.params
    if prm.g != ROTORPY_G:
        raise ValueError(f"params.g = {prm.g} m/s^2, but RotorPy's gravity is {ROTORPY_G} m/s^2")
    for name in vehicle_names():
        qp = rotorpy_vehicle(name)
        try:
            if params_from_rotorpy(qp) == prm:
                return name, qp
        except ValueError:
            continue
    preset = scenario.vehicle.preset if scenario.vehicle is not None else None
    name = preset or ("bresciani" if prm == BRESCIANI else "scenario")
    return name, rotorpy_params(prm, motor_tau=scenario.motor_tau)


def run_scenario_rotorpy(scenario: Scenario, controller: Any | None = None, *,
                         vehicle: str | dict[str, Any] | None = None, wind: Any = None,
                         plant_rate: float = 100.0, aero: bool = True, command: str = "ctbm",
                         initial: str = "scenario",
                         progress: Callable[[int, int], None] | None = None) -> SimResult:
    """Fly a scenario in RotorPy.

    Parameters
    ----------
    scenario : Scenario
        Reference, duration, ``dt``, vehicle and controller (kind and options) are taken from
        it; its ``[disturbance]`` table is not (wind comes from ``wind``).
    controller : Controller, optional
        Default: the scenario's controller (:meth:`Scenario.build_controller
        <quadmpc.experiments.scenario.Scenario.build_controller>`) or, with ``vehicle``,
        the scenario's controller kind and options built for that vehicle's parameters
        (:func:`~quadmpc.integrations.rotorpy.params_from_rotorpy`).
    vehicle : str or dict, optional
        RotorPy vehicle name or ``quad_params``; default :func:`scenario_vehicle`.
    wind : None, 3 floats (NED) [m/s] or RotorPy wind object
    plant_rate : float
        [Hz].
    aero : bool
        RotorPy's drag on.
    command : {"ctbm", "motor_speeds"}
    initial : {"scenario", "trimmed"}
        Start from the scenario's initial state or on the reference in steady flight.
    progress : callable, optional

    Returns
    -------
    SimResult
        Metrics as :func:`~quadmpc.experiments.scenario.run_scenario` (Table I boxes counted)
        plus ``rmse_steady``.
    """
    if vehicle is None:
        name, qp = scenario_vehicle(scenario)
        params = scenario.params
        ctrl = controller if controller is not None else scenario.build_controller()
    else:
        name, qp = resolve_vehicle(vehicle)
        params = params_from_rotorpy(qp)
        ctrl = controller if controller is not None else build_controller(
            scenario.controller, scenario.controller_options, params, scenario.dt)
    ctrl = guard_controller(ctrl, scenario.guards, params)  # as run_scenario does
    x0, targets = _scenario_case(scenario, initial)
    meta = {"scenario": scenario.name, "controller": scenario.controller,
            "controller_options": scenario.controller_options}
    res = simulate_rotorpy(ctrl, scenario.reference, vehicle=qp | {"name": name},
                           duration=scenario.duration, x0=x0, plant_rate=plant_rate, wind=wind,
                           aero=aero, command=command, state_box=table_i_state_box(),
                           input_box=table_i_input_box(), step_targets=targets, metadata=meta,
                           progress=progress)
    res.metrics.update(guard_summary(ctrl))  # measurement-guard and deadline counts
    return res


def run_scenario_se3(scenario: Scenario, *, vehicle: str | dict[str, Any] | None = None,
                     wind: Any = None, plant_rate: float = 100.0, aero: bool = True,
                     initial: str = "scenario",
                     progress: Callable[[int, int], None] | None = None) -> SimResult:
    """RotorPy's ``SE3Control`` on the scenario's case (arguments as :func:`run_scenario_rotorpy`).

    SE3 runs at the plant rate; its metrics are computed the same way, so
    ``rmse["xyz"]`` and ``rmse_steady["xyz"]`` compare directly with the quadmpc run's.
    """
    name, qp = scenario_vehicle(scenario) if vehicle is None else resolve_vehicle(vehicle)
    x0, targets = _scenario_case(scenario, initial)
    return simulate_se3(scenario.reference, vehicle=qp | {"name": name},
                        duration=scenario.duration, x0=x0, plant_rate=plant_rate, wind=wind,
                        aero=aero, step_targets=targets,
                        metadata={"scenario": scenario.name, "controller": "se3"},
                        progress=progress)


def baseline_entry(baseline: SimResult) -> dict[str, Any]:
    """The ``baseline`` entry of a run's ``metrics.json`` for a :func:`run_scenario_se3` result.

    Returns
    -------
    dict
        ``controller``, ``rmse`` and ``rmse_steady`` (per axis and ``xyz`` [m]),
        ``max_error``, ``exit_reason``, ``t_end`` [s] and the plant description (vehicle,
        plant rate, aero, wind).
    """
    m, meta = baseline.metrics, baseline.metadata
    return {"controller": meta.get("controller", "se3"), "rmse": m["rmse"],
            "rmse_steady": m["rmse_steady"], "max_error": m["max_error"],
            "exit_reason": m["exit_reason"], "t_end": m["t_end"],
            "plant": {k: meta.get(k) for k in ("plant", "vehicle", "plant_rate_hz", "aero",
                                                "wind_ned")}}


# ------------------------------------------------------------------ the study
@dataclass(frozen=True)
class Case:
    """One study case: a reference and how the flight starts.

    ``start_at_rest`` starts in hover at the origin (the step); otherwise on the reference in
    steady flight (:func:`~quadmpc.integrations.rotorpy.trimmed_state`).
    """

    label: str
    reference: Reference
    start_at_rest: bool = False


CASES: dict[str, Case] = {
    "circle": Case("circle r = 1 m, 0.5 rad/s", Circle(radius=1.0, omega=0.5)),
    "circle_fast": Case("circle r = 1 m, 2 rad/s", Circle(radius=1.0, omega=2.0)),
    "helix": Case("helix r = 1 m, 1 rad/s, climbing 0.1 m/s",
                  Helix(radius=1.0, omega=1.0, climb_rate=-0.1)),
    "step": Case("1 m altitude step from hover",
                 Hover((0.0, 0.0, -1.0), initial=(0.0, 0.0, 0.0), step_time=0.0), True),
}
"""The study's cases (NED: the helix climbs, the step goes 1 m up)."""

WINDS: dict[str, tuple[float, float, float] | None] = {"calm": None, "wind": (1.0, 0.0, 0.0)}
"""No wind, and a constant 1 m/s wind blowing towards north (NED +x)."""

CONTROLLERS: dict[str, dict[str, Any]] = {
    "mpc_paper": {"mode": "paper"},
    "mpc_preview": {"mode": "preview"},
    "mpc_offset_free": {"mode": "preview", "offset_free": True},
}
"""MPC variants with the package's defaults (``[controller.mpc]`` options); plus ``se3``."""


QUICK: dict[str, Any] = {"vehicles": ("crazyflie2",), "cases": ("circle", "step"),
                         "winds": ("calm", "wind"), "duration": 2.0}
"""The short study of ``quadmpc rotorpy-study --quick``: one vehicle, two cases, 2 s runs."""


def _one(vehicle: str, case: Case, wind: Any, controller: str, *, duration: float,
         plant_rate: float, dt: float | None) -> dict[str, Any]:
    _, qp = resolve_vehicle(vehicle)
    params = params_from_rotorpy(qp)
    if dt is None:
        dt = recommended_dt(params)
    x0 = np.zeros(12) if case.start_at_rest else None
    targets = np.asarray(case.reference.sample(duration).position) if case.start_at_rest \
        else None
    t0 = time.perf_counter()
    try:
        if controller == "se3":
            res = simulate_se3(case.reference, vehicle=vehicle, duration=duration, x0=x0,
                               plant_rate=plant_rate, wind=wind, step_targets=targets)
        else:
            ctrl = build_controller("mpc", dict(CONTROLLERS[controller]), params, dt)
            res = simulate_rotorpy(ctrl, case.reference, vehicle=vehicle, duration=duration,
                                   x0=x0, plant_rate=plant_rate, wind=wind,
                                   step_targets=targets)
    except Exception as exc:  # a broken run is a result of the study, not its end
        return {"error": f"{type(exc).__name__}: {exc}", "wall_s": time.perf_counter() - t0}
    m = res.metrics
    return {"rmse_xyz": m["rmse"]["xyz"], "rmse_steady_xyz": m["rmse_steady"]["xyz"],
            "rmse": m["rmse"], "rmse_steady": m["rmse_steady"],
            "max_error_xyz": m["max_error"]["xyz"], "exit_reason": m["exit_reason"],
            "t_end": m["t_end"], "fallbacks": m["fallbacks"],
            "wall_s": time.perf_counter() - t0}


def _study_dt(vehicles: tuple[str, ...], dt: float | None) -> float | dict[str, float]:
    """The MPC sample time of the study's record: one number, or one per vehicle."""
    if dt is not None:
        return dt
    dts = {v: recommended_dt(params_from_rotorpy(resolve_vehicle(v)[1])) for v in vehicles}
    return next(iter(dts.values())) if len(set(dts.values())) == 1 else dts


def run_study(out: str | Path | None = None, *, vehicles: tuple[str, ...] = ("crazyflie2",
              "hummingbird"), cases: tuple[str, ...] = tuple(CASES),
              winds: tuple[str, ...] = tuple(WINDS),
              controllers: tuple[str, ...] = (*CONTROLLERS, "se3"), duration: float = 20.0,
              plant_rate: float = 100.0, dt: float | None = None,
              progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the study; with ``out``, write ``rotorpy_study.json`` (every run),
    ``rotorpy_study.md`` (the table), ``rotorpy_study.png`` (the ratios) and ``study.html``
    (table, figure and lost cases on one self-contained page) there.

    Parameters
    ----------
    out : path, optional
        Output folder (created).
    vehicles, cases, winds, controllers : tuple of str
        Subsets of the RotorPy vehicle names, :data:`CASES`, :data:`WINDS` and
        :data:`CONTROLLERS` plus ``"se3"``.
    duration : float
        Length of every run [s].
    plant_rate : float
        RotorPy step rate [Hz].
    dt : float, optional
        MPC sample time [s] (a whole number of plant steps); default each vehicle's
        :func:`quadmpc.vehicles.recommended_dt` (0.02 s for the Crazyflie and Hummingbird).
    progress : callable, optional
        Called with a line of text after each run.

    Returns
    -------
    dict
        ``config``, ``runs`` (one entry per vehicle × case × wind × controller) and ``table``
        (Markdown).
    """
    for kind, given, known in (("case", cases, CASES), ("wind", winds, WINDS),
                               ("controller", controllers, (*CONTROLLERS, "se3"))):
        bad = [g for g in given if g not in known]
        if bad:
            raise ValueError(f"unknown {kind}(s) {bad}; expected some of {list(known)}")
    for v in vehicles:
        resolve_vehicle(v)
    runs: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    for v in vehicles:
        for c in cases:
            for w in winds:
                for k in controllers:
                    r = _one(v, CASES[c], WINDS[w], k, duration=duration,
                             plant_rate=plant_rate, dt=dt)
                    runs.append({"vehicle": v, "case": c, "wind": w, "controller": k, **r})
                    if progress is not None:
                        progress(f"{v:12s} {c:12s} {w:5s} {k:16s} "
                                 + (f"rmse {r['rmse_xyz']:.4f} m  {r['exit_reason']}"
                                    if "error" not in r else r["error"])
                                 + f"  ({r['wall_s']:.1f} s)")
    result: dict[str, Any] = {
        "config": {"vehicles": list(vehicles), "cases": {c: CASES[c].label for c in cases},
                   "winds": {w: WINDS[w] for w in winds}, "controllers": list(controllers),
                   "duration_s": duration, "plant_rate_hz": plant_rate,
                   "mpc_dt_s": _study_dt(vehicles, dt),
                   "aero": True, "steady_from_s": 5.0},
        "runs": runs, "wall_s": time.perf_counter() - t_start}
    result["table"] = study_table(result)
    if out is not None:
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        write_json(d / "rotorpy_study.json", result)
        (d / "rotorpy_study.md").write_text(result["table"])
        plot_study(result, d / "rotorpy_study.png")
        study_page(result, d, "rotorpy_study.png")
    return result


def main(argv: list[str] | None = None) -> int:
    """``python -m quadmpc.experiments.rotorpy_study --out DIR [--duration S] [--vehicles …]``."""
    ap = argparse.ArgumentParser(prog="python -m quadmpc.experiments.rotorpy_study",
                                 description="quadmpc MPC vs RotorPy SE3Control in RotorPy")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--duration", type=float, default=20.0, help="run length [s]")
    ap.add_argument("--vehicles", nargs="+", default=["crazyflie2", "hummingbird"])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--winds", nargs="+", default=list(WINDS), choices=list(WINDS))
    args = ap.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 0):
        ap.error(f"--duration must be a positive number of seconds, got {args.duration}")
    try:
        res = run_study(args.out, vehicles=tuple(args.vehicles), cases=tuple(args.cases),
                        winds=tuple(args.winds), duration=args.duration, progress=print)
    except ValueError as exc:
        ap.error(str(exc))
    print(res["table"])
    print(f"wall time {res['wall_s']:.0f} s -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
