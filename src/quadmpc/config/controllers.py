"""Typed settings of the MPC, its disturbance observer and the LQR baseline.

Each settings class is a frozen dataclass whose fields are the keys of its scenario table
(``[controller.mpc]``, ``[controller.lqr]``). ``from_dict`` validates a table (unknown keys,
wrong types and out-of-range values raise :class:`~quadmpc.config.reader.FieldError` naming
the dotted field), ``to_dict`` gives the table back (``from_dict(s.to_dict()) == s``), and
:meth:`MPCSettings.constructor_kwargs` / :meth:`LQRSettings.constructor_kwargs` are the
keyword arguments of the controller classes, so building a controller is one call with no
further reading.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from quadmpc.config.reader import FieldError, Section
from quadmpc.constraints import INPUT_BOX_NAMES, parse_limits
from quadmpc.defaults import HORIZON, check_horizon
from quadmpc.vehicles.model import STATE_NAMES

__all__ = ["LQRSettings", "MPCSettings", "ObserverSettings"]

MPC_MODES = ("preview", "paper")
MPC_TERMINALS = ("none", "cost", "set")
MPC_CONSTRAINTS = ("auto", "table1", "rotor", "vehicle")
MPC_WEIGHTS = ("auto", "paper", "vehicle")
WEIGHT_MIN, WEIGHT_MAX = 1e-6, 1e6
"""Bounds on ``q_scale`` / ``r_scale`` (the DARE stays well conditioned; the paper's studies
use 0.001 … 10)."""


def _section(data: Mapping[str, Any] | Section | None, path: str) -> Section:
    return data if isinstance(data, Section) else Section(data, path)


@dataclass(frozen=True)
class ObserverSettings:
    """Settings of the offset-free MPC's disturbance observer.

    Attributes
    ----------
    kind : {"bias"}
        A world-frame force and a body-frame torque bias, tuned for the vehicle, with
        innovation gating (the only observer: ``"legacy"`` was removed and is refused,
        naming its replacement).
    measurement_std : float or None
        The position noise [m] the tuning assumes (default 0.05).
    state_std, disturbance_std : None
        Keys of the removed ``"legacy"`` observer: a value is refused.

    In a ``[controller.mpc]`` table the keys carry the prefix ``observer_``
    (``observer_kind``, ``observer_measurement_std``). Every number is in (0, 1e3].
    """

    kind: str = "bias"
    measurement_std: float | None = None
    state_std: float | None = None
    disturbance_std: float | None = None

    def __post_init__(self) -> None:
        self.read(Section(self.to_dict(), ""), "")

    @staticmethod
    def read(sec: Section, prefix: str = "observer_") -> dict[str, Any]:
        """Validated values of the observer keys of ``sec`` (keys ``prefix + field``)."""
        if sec.has(prefix + "kind") and sec.raw(prefix + "kind") == "legacy":
            n = sec.field_name(prefix + "kind")
            raise FieldError(f"{n} = 'legacy' (the per-subsystem observer) was removed: use "
                             f"'bias' (the default), tuned by {prefix}measurement_std", n)
        out: dict[str, Any] = {"kind": sec.choice(prefix + "kind", ("bias",), "bias")}
        out["measurement_std"] = sec.number(prefix + "measurement_std", None, positive=True,
                                            max=1e3, allow_none=True)
        for k in ("state_std", "disturbance_std"):
            if sec.raw(prefix + k, None) is not None:
                n = sec.field_name(prefix + k)
                raise FieldError(f"{n} tuned the removed legacy observer; the bias observer "
                                 f"takes {prefix}measurement_std (the position noise [m])", n)
            out[k] = None
        return out

    def to_dict(self, prefix: str = "") -> dict[str, Any]:
        """The settings as a table (keys prefixed with ``prefix``; unset numbers left out)."""
        d: dict[str, Any] = {prefix + "kind": self.kind}
        for k in ("measurement_std", "state_std", "disturbance_std"):
            v = getattr(self, k)
            if v is not None:
                d[prefix + k] = v
        return d

    def constructor_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~quadmpc.control.mpc.offset_free.OffsetFreeMPC`."""
        d = self.to_dict()
        d["observer"] = d.pop("kind")
        return d


@dataclass(frozen=True)
class MPCSettings:
    """Settings of the linear MPC (``[controller.mpc]``).

    Attributes
    ----------
    horizon : int
        Prediction horizon N in samples, in [1, :data:`~quadmpc.defaults.MAX_HORIZON`]
        (default :data:`~quadmpc.defaults.HORIZON`, 20).
    mode : {"preview", "paper"}
        ``"preview"``: a target per stage from the reference over the horizon; ``"paper"``:
        one steady-state target per step.
    coupled : bool
        One 12-state MPC (:class:`~quadmpc.control.mpc.CoupledMPC`) instead of the four
        subsystem MPCs (:class:`~quadmpc.control.mpc.DecoupledMPC`).
    terminal : {"none", "cost", "set"}
        Terminal ingredient: nothing, the DARE cost P, or P and the invariant terminal set.
    q_scale, r_scale : float
        Q = q_scale·I and R = r_scale·I, each in [1e-6, 1e6].
    constraints : {"auto", "table1", "rotor", "vehicle"}
        Limits: Table I boxes, Table I states with the rotor-speed input box, or both from
        the vehicle (no yaw box); ``"auto"``: Table I on the paper's vehicle, else the
        vehicle's (see :mod:`quadmpc.control.mpc.defaults`).
    weights : {"auto", "paper", "vehicle"}
        Weight design scaled by ``q_scale``/``r_scale``: ``Q = R = I`` or Bryson weights of
        the vehicle; ``"auto"``: the paper's on the paper's vehicle, else the vehicle's.
    tilt_feedforward : bool or None
        Thrust divided by ``cos φ cos θ``; None (key absent): on except on the paper's
        vehicle.
    lag_aware : bool or None
        Predict with the motor lag ``params.motor_tau`` (decoupled MPC only); None (key
        absent): when the lag exceeds 0.1 Ts, with or without the offset-free wrapper.
    state_box, input_box : dict
        Per-coordinate bounds replacing those of ``constraints`` (tables
        ``[controller.mpc.state_box]`` / ``[controller.mpc.input_box]``; keys the state or
        input names, ``_deg`` keys for angles and body rates, values ``b`` for ``±b`` or
        ``[lo, hi]``), stored as ``name → (lo, hi)`` in SI units.
    heading_frame : bool
        Rotate tilts, rates and torques by the measured yaw (the yaw-0 model then holds at
        any heading).
    offset_free : bool
        Wrap the MPC in :class:`~quadmpc.control.mpc.offset_free.OffsetFreeMPC`.
    observer : ObserverSettings or None
        The observer's noise levels; set exactly when ``offset_free`` is true (the table
        keys ``observer_*`` are accepted only then).
    """

    horizon: int = HORIZON
    mode: str = "preview"
    coupled: bool = False
    terminal: str = "cost"
    q_scale: float = 1.0
    r_scale: float = 1.0
    constraints: str = "auto"
    heading_frame: bool = True
    offset_free: bool = False
    observer: ObserverSettings | None = field(default=None)
    weights: str = "auto"
    tilt_feedforward: bool | None = None
    lag_aware: bool | None = None
    state_box: dict[str, tuple[float, float]] = field(default_factory=dict)
    input_box: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.offset_free and self.observer is None:
            object.__setattr__(self, "observer", ObserverSettings())
        if self.observer is not None and not self.offset_free:
            raise ValueError("observer settings need offset_free = True")
        self._read(Section(self.to_dict(), ""))

    @staticmethod
    def _read(sec: Section) -> dict[str, Any]:
        v: dict[str, Any] = {
            "horizon": sec.checked("horizon", check_horizon, HORIZON),
            "mode": sec.choice("mode", MPC_MODES, "preview"),
            "coupled": sec.boolean("coupled", False),
            "terminal": sec.choice("terminal", MPC_TERMINALS, "cost"),
            "q_scale": sec.number("q_scale", 1.0, min=WEIGHT_MIN, max=WEIGHT_MAX),
            "r_scale": sec.number("r_scale", 1.0, min=WEIGHT_MIN, max=WEIGHT_MAX),
            "constraints": sec.choice("constraints", MPC_CONSTRAINTS, "auto"),
            "heading_frame": sec.boolean("heading_frame", True),
            "offset_free": sec.boolean("offset_free", False),
            "weights": sec.choice("weights", MPC_WEIGHTS, "auto"),
            "tilt_feedforward": (sec.boolean("tilt_feedforward")
                                 if sec.has("tilt_feedforward") else None),
            "lag_aware": sec.boolean("lag_aware") if sec.has("lag_aware") else None,
            "state_box": _limits(sec, "state_box", STATE_NAMES),
            "input_box": _limits(sec, "input_box", INPUT_BOX_NAMES),
        }
        v["observer"] = (ObserverSettings(**ObserverSettings.read(sec))
                         if v["offset_free"] else None)
        sec.finish()
        return v

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None,
                  path: str = "controller.mpc") -> MPCSettings:
        """Validate a ``[controller.mpc]`` table (missing keys take the defaults).

        Raises
        ------
        FieldError
            An unknown key, a wrong type or an out-of-range value, naming ``path.key``.
        """
        return cls(**cls._read(_section(data, path)))

    def to_dict(self) -> dict[str, Any]:
        """The settings as a ``[controller.mpc]`` table (observer keys only if offset-free)."""
        d: dict[str, Any] = {"horizon": self.horizon, "mode": self.mode,
                             "coupled": self.coupled, "terminal": self.terminal,
                             "q_scale": self.q_scale, "r_scale": self.r_scale,
                             "constraints": self.constraints,
                             "heading_frame": self.heading_frame,
                             "offset_free": self.offset_free}
        if self.observer is not None:
            d.update(self.observer.to_dict("observer_"))
        d["weights"] = self.weights
        if self.tilt_feedforward is not None:
            d["tilt_feedforward"] = self.tilt_feedforward
        if self.lag_aware is not None:
            d["lag_aware"] = self.lag_aware
        for key in ("state_box", "input_box"):
            box = getattr(self, key)
            if box:
                d[key] = {k: [lo, hi] for k, (lo, hi) in box.items()}
        return d

    def constructor_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~quadmpc.control.mpc.DecoupledMPC` and
        :class:`~quadmpc.control.mpc.CoupledMPC` (after ``params`` and ``dt``)."""
        kw: dict[str, Any] = {
            "horizon": self.horizon, "Q": self.q_scale, "R": self.r_scale,
            "mode": self.mode, "terminal": self.terminal, "constraints": self.constraints,
            "heading_frame": self.heading_frame, "weights": self.weights,
            "tilt_feedforward": self.tilt_feedforward,
            "lag_aware": self.lag_aware}
        for key in ("state_box", "input_box"):
            box = getattr(self, key)
            if box:
                kw[key] = dict(box)
        return kw


def _limits(sec: Section, key: str, names: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    """The bounds table ``key`` of ``sec`` (empty if absent), validated."""
    name = sec.field_name(key)
    raw = sec.raw(key, {})
    if not isinstance(raw, Mapping):
        raise FieldError(f"{name} must be a table of bounds (name = b or [lo, hi]), got "
                         f"{raw!r}", name)
    try:
        return parse_limits(raw, names, name)
    except ValueError as exc:
        raise FieldError(str(exc), name) from exc


@dataclass(frozen=True)
class LQRSettings:
    """Settings of the saturated LQR baseline (``[controller.lqr]``).

    Attributes
    ----------
    structure : {"decoupled", "full"}
        Four subsystem gains, or one 12-state gain.
    q_scale : float
        Q = q_scale·I, in [0, 1e6].
    r_scale : float
        R = r_scale·I, in [1e-6, 1e6].
    input_bounds : {"table1", "none"}
        Clip the input deviation to the Table I box, or not at all.
    """

    structure: str = "decoupled"
    q_scale: float = 1.0
    r_scale: float = 1.0
    input_bounds: str = "table1"

    def __post_init__(self) -> None:
        self._read(Section(self.to_dict(), ""))

    @staticmethod
    def _read(sec: Section) -> dict[str, Any]:
        v = {"structure": sec.choice("structure", ("decoupled", "full"), "decoupled"),
             "q_scale": sec.number("q_scale", 1.0, min=0.0, max=WEIGHT_MAX),
             "r_scale": sec.number("r_scale", 1.0, min=WEIGHT_MIN, max=WEIGHT_MAX),
             "input_bounds": sec.choice("input_bounds", ("table1", "none"), "table1")}
        sec.finish()
        return v

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | Section | None,
                  path: str = "controller.lqr") -> LQRSettings:
        """Validate a ``[controller.lqr]`` table (see :meth:`MPCSettings.from_dict`)."""
        return cls(**cls._read(_section(data, path)))

    def to_dict(self) -> dict[str, Any]:
        """The settings as a ``[controller.lqr]`` table."""
        return {"structure": self.structure, "q_scale": self.q_scale,
                "r_scale": self.r_scale, "input_bounds": self.input_bounds}

    def constructor_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~quadmpc.control.lqr.LQRController` except
        ``input_box`` (``None`` when ``input_bounds = "none"``, else the Table I box)."""
        return {"Q": self.q_scale, "R": self.r_scale, "structure": self.structure}
