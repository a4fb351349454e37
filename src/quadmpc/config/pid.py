"""Reading the cascaded PID's ``[controller.pid]`` table into
:class:`~quadmpc.pid_gains.PIDSettings`.

The settings dataclass itself lives with the controller (it is also what
:class:`~quadmpc.control.pid.CascadedPID` takes); this module only validates tables into it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from quadmpc.config.reader import FieldError, Section
from quadmpc.pid_gains import (
    ANGLE_FORMS,
    ANTI_WINDUP,
    MAX_GAIN,
    PRESETS,
    THRUST_MAPPINGS,
    LoopGains,
    PIDSettings,
    preset_gains,
)

__all__ = ["DEFAULT_PID_PRESET", "FEEDFORWARD_PRESETS", "pid_settings_from_dict"]

DEFAULT_PID_PRESET = "tuned"
"""The gain set a ``[controller.pid]`` table starts from when it names no ``preset``: the
stable, well damped ``"tuned"`` gains. The paper's Table III gains are ``preset = "table3"``
(their x/y cascade limit-cycles at Ts = 0.05 s)."""

FEEDFORWARD_PRESETS = ("tuned",)
"""Presets whose ``feedforward`` (the reference's acceleration added to the position loop,
its yaw rate to the yaw loop) is on unless the table says otherwise. The reference's
velocity is always fed through the position loop's derivative term, ``KD (v_ref − v)``. On
the built-in circle the tuned PID's x RMSE is 0.0067 m with it and 0.062 m without
(``quadmpc run circle --controller pid``). The paper's Table III PID has none."""


def _loop(sec: Section, key: str, default: LoopGains, axes: tuple[str, ...]) -> LoopGains:
    """Read ``[controller.pid.<key>]``: kp/ki/kd as a number or one number per axis."""
    sub = sec.section(key)
    vals = {}
    for g in ("kp", "ki", "kd"):
        d = np.asarray(getattr(default, g)).tolist()
        if sub.has(g) and isinstance(sub.data[g], (list, tuple)):
            vals[g] = sub.vector(g, len(axes), min=0.0, max=MAX_GAIN)
        else:
            vals[g] = ([sub.number(g, d[0], min=0.0, max=MAX_GAIN)] * len(axes)
                       if sub.has(g) else d)
    # per-axis override tables, e.g. [controller.pid.position.z] kp = 10
    for i, ax in enumerate(axes):
        if sub.has(ax):
            axsec = sub.section(ax)
            for g in ("kp", "ki", "kd"):
                if axsec.has(g):
                    vals[g][i] = axsec.number(g, min=0.0, max=MAX_GAIN)
            axsec.finish()
    sub.finish()
    return LoopGains(vals["kp"], vals["ki"], vals["kd"], len(axes), f"{sec.path}.{key}")


def pid_settings_from_dict(data: Mapping[str, Any] | Section | None,
                           path: str = "controller.pid") -> PIDSettings:
    """Validated :class:`~quadmpc.pid_gains.PIDSettings` from a ``[controller.pid]``
    table.

    Keys (all optional):

    * ``preset``: ``"tuned"`` (default, :data:`DEFAULT_PID_PRESET`) or ``"table3"`` (the
      paper's Table III) — the gain set the loop tables below start from.
    * ``[position]``, ``[angle]``, ``[motor]`` sub-tables with ``kp``, ``ki``, ``kd`` — a
      number (every axis) or a list (x, y, z / roll, pitch, yaw / rotors 1–4) — and optional
      per-axis tables (``[controller.pid.position.z]``, ``[controller.pid.angle.yaw]``,
      ``[controller.pid.motor.rotor1]``...).
    * ``tilt_max_deg`` [deg], ``thrust_mapping``, ``angle_form``, ``anti_windup``,
      ``derivative_filter_s`` [s], ``integrator_limit`` (3 numbers, position/angle/motor),
      ``thrust_delta_max`` [N], ``torque_max`` [N·m] (number or 3), ``feedforward``
      (default: on for the presets in :data:`FEEDFORWARD_PRESETS`, off otherwise).

    Raises
    ------
    FieldError
        Naming the dotted key (negative or non-finite gains, unknown keys, wrong types).
    """
    sec = data if isinstance(data, Section) else Section(data, path)
    d = PIDSettings()
    preset = sec.choice("preset", sorted(PRESETS), DEFAULT_PID_PRESET)
    p0, a0, m0 = preset_gains(preset)
    pos = _loop(sec, "position", p0, ("x", "y", "z"))
    ang = _loop(sec, "angle", a0, ("roll", "pitch", "yaw"))
    mot = _loop(sec, "motor", m0, ("rotor1", "rotor2", "rotor3", "rotor4"))
    tilt = sec.number("tilt_max_deg", math.degrees(d.tilt_max), positive=True, max=89.0,
                      unit="deg")
    mapping = sec.choice("thrust_mapping", THRUST_MAPPINGS, d.thrust_mapping)
    form = sec.choice("angle_form", ANGLE_FORMS, d.angle_form)
    aw = sec.choice("anti_windup", ANTI_WINDUP, d.anti_windup)
    filt = sec.number("derivative_filter_s", d.derivative_filter, min=0.0, max=10.0, unit="s")
    if sec.has("integrator_limit"):
        lim = tuple(sec.vector("integrator_limit", 3, positive=True))
    else:
        lim = d.integrator_limit
    dft = sec.number("thrust_delta_max", d.thrust_delta_max, positive=True, unit="N")
    tq = tuple(sec.scalar_or_vector("torque_max", 3, d.torque_max[0], positive=True))
    ff = sec.boolean("feedforward", preset in FEEDFORWARD_PRESETS)
    sec.finish()
    try:
        return PIDSettings(pos, ang, mot, math.radians(tilt), mapping, form, aw, filt,
                           lim, dft, tq, ff)  # type: ignore[arg-type]
    except ValueError as exc:  # pragma: no cover - every field was checked above
        raise FieldError(f"{sec.path}: {exc}", sec.path) from exc
