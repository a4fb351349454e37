"""Scenario files: a TOML description of one closed-loop run, validated into a :class:`Scenario`.

A scenario says everything a run needs: duration, sample time, plant parameters and options,
initial state, reference and controller. The built-in ones (``hover``, ``circle``, ``helix``)
ship as TOML files in ``quadmpc/scenarios/``; copy one, edit it, and run it with
``quadmpc run --config FILE``. Every key is checked: unknown keys, wrong types, NaN/inf and
out-of-range values are rejected with a message naming the field.

Frame: NED (z down); angles in the files are in degrees where the key says ``_deg``.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..configio import Section
from ..disturbances import Perturbation
from ..errors import ConfigError
from ..model import Quadrotor
from ..params import QuadrotorParams
from ..references import Circle, FigureEight, Helix, Hover, Reference
from ..sim import SimResult, simulate
from .factory import CONTROLLERS, build_controller

__all__ = [
    "ALIASES",
    "Scenario",
    "apply_overrides",
    "builtin_scenarios",
    "load_scenario",
    "parse_value",
    "run_scenario",
]

ALIASES: dict[str, str] = {
    "horizon": "controller.mpc.horizon",
    "mode": "controller.mpc.mode",
    "coupled": "controller.mpc.coupled",
    "terminal": "controller.mpc.terminal",
    "q_scale": "controller.mpc.q_scale",
    "r_scale": "controller.mpc.r_scale",
    "controller": "controller.kind",
    "duration": "duration",
    "dt": "dt",
}
"""Short names for common overrides (CLI flags and sweep parameters)."""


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
    ``[mismatch]`` tables (:meth:`quadmpc.disturbances.Perturbation.from_config`); ``None``
    when the world is nominal."""

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        """Validate a scenario table (e.g. parsed TOML) into a :class:`Scenario`."""
        raw = copy.deepcopy(data)
        top = Section(data, "")
        name = top.string("name", "custom")
        description = top.string("description", "")
        duration = top.number("duration", 20.0, positive=True, max=3600.0, unit="s")
        dt = top.number("dt", 0.05, min=1e-4, max=1.0, unit="s")
        if dt > duration:
            raise ConfigError(f"dt ({dt} s) must not exceed duration ({duration} s)")
        substeps = top.integer("substeps", 5, min=1, max=1000)
        if duration / dt * substeps > 1e7:
            raise ConfigError(
                f"duration / dt * substeps = {duration / dt * substeps:.3g} integration steps; "
                "at most 1e7 are allowed (lengthen dt, shorten duration or lower substeps)")
        params = _params(top.section("params"))
        plant = top.section("plant")
        plant_model = plant.choice("model", ("nonlinear", "linear"), "nonlinear")
        rotor_saturation = plant.boolean("rotor_saturation", True)
        tau = plant.number("motor_tau", 0.0, min=0.0, max=10.0, unit="s")
        plant.finish()
        x0 = _initial(top.section("initial"))
        reference = _reference(top.section("reference"))
        perturbation = Perturbation.from_config(top.section("disturbance"),
                                                top.section("mismatch"))
        ctrl = top.section("controller")
        kind = ctrl.choice("kind", sorted(CONTROLLERS), "mpc")
        options: dict[str, Any] = {}
        for k in CONTROLLERS:
            sub = ctrl.raw(k, {})
            if not isinstance(sub, dict):
                raise ConfigError(f"controller.{k} must be a table")
            if k == kind:
                options = dict(sub)
        ctrl.finish()
        top.finish()
        if kind == "mpc":
            _check_reference_in_box(reference, duration, dt)
        return cls(name, description, duration, dt, substeps, params, plant_model,
                   rotor_saturation, tau if tau > 0 else None, x0, reference, kind, options, raw,
                   None if perturbation.is_nominal else perturbation)

    def build_controller(self, kind: str | None = None) -> Any:
        """Construct the scenario's controller (or ``kind``, with its options from the file)."""
        k = kind or self.controller
        opts = self.controller_options if k == self.controller else dict(
            self.raw.get("controller", {}).get(k, {}))
        return build_controller(k, opts, self.params, self.dt)


def _check_reference_in_box(reference: Reference, duration: float, dt: float) -> None:
    """The MPC's targets come from the reference: it must stay inside the Table I state box
    (position ±5 m, velocity ±1 m/s, yaw ±45°) over the whole run, sampled every ``dt``."""
    from ..constraints import table_i_state_box
    from ..model import POS, PSI, VEL, wrap_angle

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


def _params(sec: Section) -> QuadrotorParams:
    defaults = QuadrotorParams()
    values: dict[str, Any] = {}
    # upper limits far beyond any multirotor, so absurd values fail here, not as overflows
    for fname, unit, top in (("m", "kg", 1e4), ("Ix", "kg m^2", 1e4), ("Iy", "kg m^2", 1e4),
                             ("Iz", "kg m^2", 1e4), ("b", "N s^2", 1.0), ("d", "N m s^2", 1.0),
                             ("L", "m", 100.0), ("g", "m/s^2", 1e3),
                             ("omega_max", "rad/s", 1e5)):
        values[fname] = sec.number(fname, getattr(defaults, fname), positive=True, max=top,
                                   unit=unit)
    sec.finish()
    w_hover = math.sqrt(values["m"] * values["g"] / (4.0 * values["b"]))
    if values["omega_max"] <= w_hover:
        raise ConfigError(f"params.omega_max ({values['omega_max']} rad/s) must exceed the hover "
                          f"rotor speed sqrt(m g / (4 b)) = {w_hover:.4g} rad/s, else the "
                          "vehicle cannot hover")
    try:
        return QuadrotorParams(**values)
    except ValueError as exc:  # pragma: no cover - numbers already checked
        raise ConfigError(f"params: {exc}") from exc


def _initial(sec: Section) -> NDArray[np.float64]:
    x0 = np.zeros(12)
    x0[9:12] = sec.vector("position", 3, [0.0, 0.0, 0.0], min=-1e3, max=1e3, unit="m")
    x0[6:9] = sec.vector("velocity", 3, [0.0, 0.0, 0.0], min=-100.0, max=100.0, unit="m/s")
    att = sec.vector("attitude_deg", 3, [0.0, 0.0, 0.0], min=-360.0, max=360.0, unit="deg")
    if abs(att[0]) >= 90 or abs(att[1]) >= 90:
        raise ConfigError("initial.attitude_deg: roll and pitch must lie in (-90, 90) deg "
                          f"(the Euler-angle model is singular at ±90), got {att}")
    x0[0:3] = np.radians(att)
    x0[3:6] = sec.vector("rates", 3, [0.0, 0.0, 0.0], min=-100.0, max=100.0, unit="rad/s")
    sec.finish()
    return x0


def _reference(sec: Section) -> Reference:
    kind = sec.choice("kind", ("hover", "step", "circle", "helix", "figure_eight"), "hover")
    yaw = math.radians(sec.number("yaw_deg", 0.0, min=-360.0, max=360.0, unit="deg"))
    ref: Reference
    if kind in ("hover", "step"):
        pos = sec.vector("position", 3, [0.0, 0.0, 0.0], min=-1e3, max=1e3, unit="m")
        if kind == "step":
            initial = sec.vector("initial", 3, [0.0, 0.0, 0.0], min=-1e3, max=1e3, unit="m")
            st = sec.number("step_time", 0.0, min=0.0, max=3600.0, unit="s")
            ref = Hover(tuple(pos), yaw, tuple(initial), st)  # type: ignore[arg-type]
        else:
            ref = Hover(tuple(pos), yaw)  # type: ignore[arg-type]
    elif kind in ("circle", "helix"):
        radius = sec.number("radius", 1.0, positive=True, max=1e3, unit="m")
        omega = sec.number("omega", 0.5, min=-100.0, max=100.0, unit="rad/s")
        centre = sec.vector("centre", 2, [0.0, 0.0], min=-1e3, max=1e3, unit="m")
        altitude = sec.number("altitude", 0.0, min=-1e3, max=1e3, unit="m")
        phase = sec.number("phase", 0.0, min=-100.0, max=100.0, unit="rad")
        climb = sec.number("climb_rate", 0.0 if kind == "circle" else -0.1, min=-100.0,
                           max=100.0, unit="m/s")
        cls = Circle if kind == "circle" else Helix
        ref = cls(radius, omega, (centre[0], centre[1]), altitude, phase, yaw, climb)
    else:
        amp = sec.number("amplitude", 1.0, positive=True, max=1e3, unit="m")
        omega = sec.number("omega", 0.5, min=-100.0, max=100.0, unit="rad/s")
        centre = sec.vector("centre", 2, [0.0, 0.0], min=-1e3, max=1e3, unit="m")
        altitude = sec.number("altitude", 0.0, min=-1e3, max=1e3, unit="m")
        ref = FigureEight(amp, omega, (centre[0], centre[1]), altitude, yaw)
    sec.finish()
    return ref


def builtin_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    files = resources.files("quadmpc").joinpath("scenarios")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def _read_toml(source: str | Path) -> dict[str, Any]:
    """Built-in scenario name, or a path to a TOML file."""
    s = str(source)
    if s in builtin_scenarios():
        text = resources.files("quadmpc").joinpath("scenarios", f"{s}.toml").read_text()
        origin = f"built-in scenario {s!r}"
    else:
        p = Path(s)
        if not p.exists():
            raise ConfigError(
                f"no scenario named {s!r} and no such file; built-in scenarios: "
                f"{builtin_scenarios()}"
            )
        if p.is_dir():
            raise ConfigError(f"{s} is a directory; expected a TOML scenario file")
        try:
            text = p.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"cannot read scenario file {s}: {exc}") from exc
        origin = f"file {s}"
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin} is not valid TOML: {exc}") from exc


def parse_value(text: str) -> Any:
    """Parse an override value as TOML (``20``, ``0.5``, ``true``, ``"paper"``, ``[1, 2]``);
    a bare word is taken as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Return a copy of ``data`` with dotted-path overrides applied.

    Parameters
    ----------
    data : dict
        Scenario table.
    overrides : dict
        ``{"controller.mpc.horizon": 10, "q_scale": 0.1, ...}``; short names from
        :data:`ALIASES` are expanded.
    """
    out = copy.deepcopy(data)
    for key, value in overrides.items():
        path = ALIASES.get(key, key).split(".")
        node = out
        for part in path[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"cannot set {key}: {part} is not a table")
            node = nxt
        node[path[-1]] = value
    return out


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
    data = source if isinstance(source, dict) else _read_toml(source)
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
        Defaults to the scenario's own controller.
    **sim_kwargs
        Passed on to :func:`~quadmpc.sim.simulate` (disturbance, measurement, seed, ...).
    """
    ctrl = controller if controller is not None else scenario.build_controller()
    from ..constraints import table_i_input_box, table_i_state_box

    pert = scenario.perturbation
    plant = pert.plant(scenario.params) if pert is not None else Quadrotor(scenario.params)
    meta = {"scenario": scenario.name, "controller": scenario.controller,
            "controller_options": scenario.controller_options,
            "params": scenario.params.to_dict(), "dt": scenario.dt,
            "duration": scenario.duration, "plant_model": scenario.plant_model}
    meta.update(sim_kwargs.pop("metadata", {}))
    ref0 = scenario.reference.sample(0.0)
    ref_end = scenario.reference.sample(scenario.duration)
    # set points (hover, and steps once switched) get settling time and overshoot
    is_setpoint = isinstance(scenario.reference, Hover) or bool(
        np.allclose(ref0.position, ref_end.position) and np.allclose(ref0.velocity, 0.0))
    kwargs: dict[str, Any] = {
        "substeps": scenario.substeps,
        "rotor_saturation": scenario.rotor_saturation,
        "motor_tau": scenario.motor_tau,
        "linear": scenario.plant_model == "linear",
        "state_box": table_i_state_box(),
        "input_box": table_i_input_box(),
        "step_targets": np.asarray(ref_end.position) if is_setpoint else None,
        "metadata": meta,
    }
    if pert is not None:
        kwargs.update(pert.sim_kwargs())
        meta["perturbation"] = pert.describe()
    kwargs.update(sim_kwargs)
    return simulate(plant, ctrl, scenario.reference, scenario.x0, scenario.duration,
                    scenario.dt, **kwargs)
