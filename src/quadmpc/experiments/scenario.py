"""Scenario files: a TOML description of one closed-loop run, validated into a :class:`Scenario`.

A scenario says everything a run needs: duration, sample time, plant parameters and options,
initial state, reference and controller. The built-in ones (``hover``, ``circle``, ``helix``)
ship as TOML files in ``quadmpc/scenarios/``; copy one, edit it, and run it with
``quadmpc run --config FILE``. Every key is checked: unknown keys, wrong types, NaN/inf and
out-of-range values are rejected with a message naming the field, when the scenario loads
(the controller's options included), before anything runs.

``[controller] kind`` may also name a plug-in ``"module:attribute"``: a factory
``f(params, dt, **options) -> Controller`` whose options are the ``[controller.plugin]``
table; ``[reference] kind`` likewise (see :mod:`quadmpc.config.world`).

Frame: NED (z down); angles in the files are in degrees where the key says ``_deg``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.argcheck import truncate
from quadmpc.config import (
    ControllerSettings,
    FieldError,
    GuardSettings,
    PlantSettings,
    Section,
    VehicleSettings,
    apply_overrides,
    is_plugin,
)
from quadmpc.config.perturbation import perturbation_from_dict
from quadmpc.config.run import RunSettings
from quadmpc.config.world import initial_state_from_dict, reference_from_dict
from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import (
    CONTROLLERS,
    controller_from_settings,
    controller_settings,
    guard_controller,
    guard_summary,
    settings_to_dict,
)
from quadmpc.references.sample import Reference
from quadmpc.references.shapes import Hover
from quadmpc.runtime.safeio import parse_toml_bounded, read_text_bounded, shown_path
from quadmpc.sim.loop import Stop, simulate
from quadmpc.sim.result import SimResult
from quadmpc.vehicles.model import Quadrotor
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.world.disturbances import Perturbation
from quadmpc.world.environment import World, perturbed_world

__all__ = [
    "Scenario",
    "builtin_scenarios",
    "load_scenario",
    "read_scenario_table",
    "run_scenario",
]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name, description : str
    duration : float
        [s].
    dt : float
        Controller sample time [s].
    substeps : int
        RK4 steps per sample.
    params : QuadrotorParams
        The plant's parameters, also used for the controller's model.
    plant_model : str
        ``"nonlinear"`` or ``"linear"``.
    rotor_saturation : bool
    motor_tau : float or None
        [s].
    x0 : ndarray, shape (12,)
    reference : Reference
    controller : str
        Controller kind.
    controller_options : dict
        The ``[controller.<kind>]`` table.
    raw : dict
        The full source table (after overrides), for reproducibility and sweeps.
    """

    name: str
    description: str
    duration: float
    dt: float
    substeps: int
    params: QuadrotorParams
    plant_model: str
    rotor_saturation: bool
    motor_tau: float | None
    x0: NDArray[np.float64]
    reference: Reference
    controller: str
    controller_options: dict[str, Any]
    raw: dict[str, Any] = field(repr=False, default_factory=dict)
    perturbation: Perturbation | None = None
    """Wind, forces, plant mismatch, weak motor, sensor noise from the ``[disturbance]`` and
    ``[mismatch]`` tables (:func:`quadmpc.config.perturbation.perturbation_from_dict`); ``None``
    when the world is nominal."""
    controller_settings: ControllerSettings | None = None
    """The controller's validated settings (:class:`~quadmpc.config.MPCSettings`, ...)."""
    vehicle: VehicleSettings | None = None
    """The ``[params]`` table as validated settings (``params`` is ``vehicle.params``)."""
    plant: PlantSettings | None = None
    """The ``[plant]`` table as validated settings."""
    guards: GuardSettings = field(default_factory=GuardSettings)
    """The run-time guards of ``[controller]`` (measurement guard, deadline):
    :meth:`build_controller` wraps the controller in them."""

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Validate a scenario table (e.g. parsed TOML) into a :class:`Scenario`.

        Everything is checked here, the controller's options included, so an invalid
        scenario fails before any run starts.

        Raises
        ------
        FieldError
            Naming the dotted field and the expected form.
        """
        raw = copy.deepcopy(data)
        top = Section(data, "")
        run = RunSettings(**RunSettings.read(top))
        name, description, duration, dt, substeps = (run.name, run.description, run.duration,
                                                      run.dt, run.substeps)
        vehicle = VehicleSettings.from_dict(top.section("params"))
        plant = PlantSettings.from_dict(top.section("plant"))
        x0 = initial_state_from_dict(top.section("initial"))
        reference = reference_from_dict(top.section("reference"))
        perturbation = perturbation_from_dict(top.section("disturbance"),
                                                top.section("mismatch"))
        kind, options, settings, guards = _controller(top.section("controller"))
        top.finish()
        if kind == "mpc":
            _check_reference_in_box(reference, duration, dt)
        return cls(name, description, duration, dt, substeps, vehicle.params, plant.model,
                   plant.rotor_saturation, plant.motor_tau, x0, reference, kind, options, raw,
                   None if perturbation.is_nominal else perturbation, settings, vehicle, plant,
                   guards)

    def build_controller(self, kind: str | None = None, *, guarded: bool = False) -> Any:
        """Construct the scenario's controller (or ``kind``, with its options from the file).

        With ``guarded`` it comes wrapped in the scenario's :attr:`guards`
        (:func:`~quadmpc.experiments.factory.guard_controller`); :func:`run_scenario` does
        that wrapping itself, so a plain controller is what to hand it."""
        k = kind or self.controller
        if k == self.controller and self.controller_settings is not None:
            settings = self.controller_settings
        else:
            table = self.raw.get("controller", {})
            opts = table.get("plugin", {}) if is_plugin(k) else table.get(k, {})
            settings = controller_settings(k, opts)
        ctrl = controller_from_settings(settings, self.params, self.dt, f"controller.{k}")
        return guard_controller(ctrl, self.guards if guarded else None, self.params)

    def describe(self) -> dict[str, Any]:
        """The validated settings as plain data (for run metadata and printing)."""
        return {"name": self.name, "duration": self.duration, "dt": self.dt,
                "substeps": self.substeps,
                "params": (self.vehicle.to_dict() if self.vehicle is not None
                           else self.params.to_dict()),
                "plant": {"model": self.plant_model, "rotor_saturation": self.rotor_saturation,
                          "motor_tau": self.motor_tau},
                "controller": self.controller,
                "controller_settings": (settings_to_dict(self.controller_settings)
                                        if self.controller_settings is not None else {}),
                "guards": self.guards.to_dict()}


def _controller(ctrl: Section) -> tuple[str, dict[str, Any], ControllerSettings,
                                         GuardSettings]:
    """The ``[controller]`` table: kind, its option table, its validated settings, guards.

    The tables of the built-in controllers not flown are validated too (a sweep or a
    ``--controller`` flag may switch to them, and a typo there must not wait until then)."""
    kind_name = ctrl.field_name("kind")
    kind = ctrl.raw("kind", "mpc")
    if not isinstance(kind, str) or (not is_plugin(kind) and kind not in CONTROLLERS):
        raise FieldError(f"{kind_name} must be one of {sorted(CONTROLLERS)} or a plug-in "
                         f"'module:attribute', got {truncate(kind)}", kind_name)
    options: dict[str, Any] = {}
    for k in (*CONTROLLERS, "plugin"):
        sub = ctrl.raw(k, {})
        if not isinstance(sub, dict):
            raise FieldError(f"{ctrl.field_name(k)} must be a table", ctrl.field_name(k))
        if k == kind or (k == "plugin" and is_plugin(kind)):
            options = dict(sub)
        elif k in CONTROLLERS and sub:
            controller_settings(k, sub, ctrl.field_name(k))  # unused, but checked
    guards = GuardSettings.from_dict(ctrl)
    ctrl.finish()
    path = ctrl.field_name("plugin" if is_plugin(kind) else kind)
    return kind, options, controller_settings(kind, options, path), guards


def _check_reference_in_box(reference: Reference, duration: float, dt: float) -> None:
    """The MPC's targets come from the reference: it must stay inside the Table I state box
    (position ±5 m, velocity ±1 m/s, yaw ±45°) over the whole run, sampled every ``dt``."""
    from quadmpc.constraints import table_i_state_box
    from quadmpc.vehicles.model import POS, PSI, VEL, wrap_angle

    box = table_i_state_box()
    ts = np.arange(0.0, duration + 0.5 * dt, dt)
    s = reference.sample(ts)
    checks = (("position", np.asarray(s.position, float).reshape(-1, 3), POS, "m"),
              ("velocity", np.asarray(s.velocity, float).reshape(-1, 3), VEL, "m/s"),
              ("yaw", wrap_angle(np.asarray(s.yaw, float)).reshape(-1, 1),
               slice(PSI, PSI + 1), "rad"))
    for what, v, idx, unit in checks:
        lo, hi = box.lower[idx], box.upper[idx]
        bad = np.any((v < lo - 1e-9) | (v > hi + 1e-9), axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise ConfigError(
                f"reference leaves the MPC constraint box (Table I) at t = {ts[k]:.2f} s: "
                f"{what} {np.round(v[k], 4).tolist()} {unit} outside [{lo.tolist()}, "
                f"{hi.tolist()}]; keep the reference (and duration) inside the box")


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    files = resources.files("quadmpc").joinpath("scenarios")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def read_scenario_table(source: str | Path, kind: str = "auto") -> dict[str, Any]:
    """The table of a built-in scenario or of a TOML file.

    Parameters
    ----------
    source : str or Path
        A built-in scenario name or a path.
    kind : {"auto", "name", "file"}
        ``"auto"``: a built-in name if there is one, else a file; ``"name"``: built-in names
        only; ``"file"``: files only (a built-in name is not looked up).

    Raises
    ------
    ConfigError
        No such scenario or file, a folder, an unreadable file, or invalid TOML.
    """
    s = str(source)
    names = builtin_scenarios()
    if kind not in ("auto", "name", "file"):
        raise ValueError(f"kind must be 'auto', 'name' or 'file', got {kind!r}")
    shown = shown_path(s)
    if kind != "file" and s in names:
        text = resources.files("quadmpc").joinpath("scenarios", f"{s}.toml").read_text()
        origin = f"built-in scenario {s!r}"
    elif kind == "name":
        raise ConfigError(f"no built-in scenario named {truncate(s)}; built-in scenarios: "
                          f"{names}")
    else:
        p = Path(s)
        try:
            present = p.exists() or p.is_symlink()
        except OSError as exc:  # a name too long, say
            raise ConfigError(f"cannot read scenario file {shown}: {exc.strerror}") from exc
        if not present:
            if kind == "file":
                note = (f" ({s!r} is the name of a built-in scenario, not a file)"
                        if s in names else "")
                raise ConfigError(f"no such file: {shown}{note}")
            raise ConfigError(f"no scenario named {truncate(s)} and no such file; built-in "
                              f"scenarios: {names}")
        if p.is_dir():
            raise ConfigError(f"{shown} is a directory; expected a TOML scenario file")
        text = read_text_bounded(p, what="scenario file")  # no devices, FIFOs, huge files
        origin = f"file {shown}"
    return parse_toml_bounded(text, origin=origin)


def load_scenario(source: str | Path | dict[str, Any],
                  overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name, a TOML file by path, or a table, then override.

    Parameters
    ----------
    source : str, Path or dict
        ``"hover"``, ``"circle"``, ``"helix"``, a path to a TOML file, or a parsed table.
    overrides : dict, optional
        Dotted-path overrides (see :func:`apply_overrides`).
    """
    data = source if isinstance(source, dict) else read_scenario_table(source)
    if overrides:
        data = apply_overrides(data, overrides)
    return Scenario.from_dict(data)


def run_scenario(scenario: Scenario, controller: Any | None = None,
                 **sim_kwargs: Any) -> SimResult:
    """Run a scenario in closed loop and return the result.

    Parameters
    ----------
    scenario : Scenario
    controller : Controller, optional
        Defaults to the scenario's own controller. Either flies inside the scenario's
        :attr:`Scenario.guards` (the measurement guard unless ``[controller]
        measurement_guard = false``; a controller already guarded is not wrapped again);
        their counts are added to the metrics.
    **sim_kwargs
        ``disturbance``, ``measurement`` and ``seed`` replace those of the scenario's
        :class:`~quadmpc.world.World`; ``tilt_limit`` and ``position_bound`` [rad, m] those of
        its :class:`~quadmpc.sim.Stop` (or give ``stop=Stop(...)``); anything else
        (``progress``, ``metadata``, ...) is passed on to :func:`~quadmpc.sim.simulate`. The
        plant is the scenario's own: ``substeps``, ``rotor_saturation``, ``motor_tau``,
        ``rotor_effectiveness`` and ``linear`` raise ``TypeError`` (set them in the scenario).
    """
    ctrl = guard_controller(controller if controller is not None
                            else scenario.build_controller(), scenario.guards, scenario.params)
    from quadmpc.constraints import table_i_input_box, table_i_state_box

    pert = scenario.perturbation
    plant = _scenario_plant(scenario, pert)
    meta = {"scenario": scenario.name, "controller": scenario.controller,
            "controller_options": scenario.controller_options,
            "controller_settings": scenario.describe()["controller_settings"],
            "params": scenario.params.to_dict(), "dt": scenario.dt,
            "duration": scenario.duration, "plant_model": scenario.plant_model}
    meta.update(sim_kwargs.pop("metadata", {}))
    ref0 = scenario.reference.sample(0.0)
    ref_end = scenario.reference.sample(scenario.duration)
    # set points (hover, and steps once switched) get settling time and overshoot
    is_setpoint = isinstance(scenario.reference, Hover) or bool(
        np.allclose(ref0.position, ref_end.position) and np.allclose(ref0.velocity, 0.0))
    fixed = sorted(set(sim_kwargs) & set(_PLANT_SETTINGS))
    if fixed:
        raise TypeError(f"run_scenario() flies the scenario's own plant: set {fixed} in the "
                        "scenario ([plant] table, substeps) instead")
    world = perturbed_world(pert) if pert is not None else World()
    world = replace(world, **{k: sim_kwargs.pop(k) for k in ("disturbance", "measurement", "seed")
                              if k in sim_kwargs})
    limits = {k: float(sim_kwargs.pop(k)) for k in ("tilt_limit", "position_bound")
              if k in sim_kwargs}
    stop = sim_kwargs.pop("stop", None)
    if stop is None:
        lost = "stop" if scenario.guards.on_sensor_lost == "stop" else "raise"
        stop = Stop(**limits, on_sensor_lost=lost)
    elif limits:
        raise TypeError(f"run_scenario(): give {sorted(limits)} inside stop=Stop(...)")
    if pert is not None:
        meta["perturbation"] = pert.describe()
    kwargs: dict[str, Any] = {
        "world": world,
        "stop": stop,
        "state_box": table_i_state_box(),
        "input_box": table_i_input_box(),
        "step_targets": np.asarray(ref_end.position) if is_setpoint else None,
        "metadata": meta,
    }
    kwargs.update(sim_kwargs)
    res = simulate(plant, ctrl, scenario.reference, scenario.x0, scenario.duration,
                   scenario.dt, **kwargs)
    res.metrics.update(guard_summary(ctrl))  # measurement-guard and deadline counts
    return res


_PLANT_SETTINGS = ("substeps", "rotor_saturation", "motor_tau", "rotor_effectiveness", "linear")
"""Plant keywords of the scenario itself, not accepted by :func:`run_scenario`."""


def _scenario_plant(scenario: Scenario, pert: Perturbation | None) -> Plant:
    """The scenario's plant: the perturbation's mismatch, weak motor and motor lag (else the
    scenario's lag, else the parameters'), the scenario's saturation, model and substeps."""
    quad = pert.plant(scenario.params) if pert is not None else Quadrotor(scenario.params)
    tau = pert.motor_tau if pert is not None and pert.motor_tau is not None else None
    if tau is None:
        tau = scenario.motor_tau if scenario.motor_tau is not None else quad.params.motor_tau
    wm = None if pert is None else pert.weak_motor
    eff = None if wm is None else tuple(float(v) for v in wm.vector())
    return Plant(quad, Actuators(scenario.rotor_saturation, eff, tau),  # type: ignore[arg-type]
                 linear=scenario.plant_model == "linear", substeps=scenario.substeps)
