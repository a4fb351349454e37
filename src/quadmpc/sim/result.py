"""The outcome of a closed-loop run: raw signals with names and units, and its files.

:class:`SimResult` holds the sampled states, commanded and applied inputs, the reference and
the controller's per-step statistics; :meth:`SimResult.columns` gives every signal by name
(one value per sample time), :meth:`SimResult.to_pandas` the same as a ``DataFrame`` (pandas
optional), and :meth:`SimResult.save` / :meth:`SimResult.load` write and read
``trajectory.csv`` (columns by header name) and ``result.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from quadmpc.runtime.io import to_jsonable, writing
from quadmpc.vehicles.model import INPUT_NAMES, STATE_NAMES

__all__ = ["COLUMN_UNITS", "INPUT_UNITS", "STATE_UNITS", "ExitReason", "SimResult"]

Array = NDArray[np.float64]

STATE_UNITS: tuple[str, ...] = ("rad", "rad", "rad", "rad/s", "rad/s", "rad/s",
                                "m/s", "m/s", "m/s", "m", "m", "m")
"""Units of the state components, in the order of :data:`quadmpc.vehicles.model.STATE_NAMES`."""
INPUT_UNITS: tuple[str, ...] = ("N", "N m", "N m", "N m")
"""Units of the input components ``[ft, τx, τy, τz]``."""

_REF_COLS = ("ref_x", "ref_y", "ref_z", "ref_yaw")
_ROTOR_COLS = tuple(f"omega_{i + 1}" for i in range(4))


def _units() -> dict[str, str]:
    u = {"t": "s"}
    u.update(zip(STATE_NAMES, STATE_UNITS, strict=True))
    for pre in ("cmd_", "applied_"):
        u.update({pre + n: un for n, un in zip(INPUT_NAMES, INPUT_UNITS, strict=True)})
    u.update({"ref_x": "m", "ref_y": "m", "ref_z": "m", "ref_yaw": "rad",
              "solve_time_s": "s", "slack": "1"})
    u.update({c: "rad/s" for c in _ROTOR_COLS})
    return u


COLUMN_UNITS: dict[str, str] = _units()
"""Unit of every column of :meth:`SimResult.columns` (and of ``trajectory.csv``)."""


class ExitReason(StrEnum):
    """Why a simulation ended (stored by its string value in results and metrics).

    ``COMPLETED``: ran the full duration. ``NONFINITE_STATE``: the integrated state became
    NaN/inf (the offending sample is dropped). ``TILT_LIMIT``: ``|φ|`` or ``|θ|`` exceeded the
    tilt limit. ``POSITION_BOUND``: a position coordinate left ``±position_bound``.
    ``SINGULARITY``: pitch reached the Euler-angle singularity ``|cos θ| < 1e-3``.
    ``SENSOR_LOST``: the controller had no usable measurement any more
    (:class:`~quadmpc.errors.SensorLostError`) and ``Stop(on_sensor_lost="stop")`` was given.
    """

    COMPLETED = "completed"
    NONFINITE_STATE = "non_finite_state"
    TILT_LIMIT = "tilt_limit"
    POSITION_BOUND = "position_bound"
    SINGULARITY = "euler_singularity"
    SENSOR_LOST = "sensor_lost"


@dataclass
class SimResult:
    """The outcome of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (n + 1,)
        Controller sample times [s] (the last one is the final state's time).
    x : ndarray, shape (n + 1, 12)
        Plant states at those times (NED, SI).
    u_cmd : ndarray, shape (n, 4)
        Commanded absolute inputs ``[ft, τx, τy, τz]``.
    u_applied : ndarray, shape (n, 4)
        Inputs the rotors delivered (after saturation) at the start of each interval
        (with motor lag, the value at the sample instant).
    ref_position : ndarray, shape (n + 1, 3)
        Reference positions [m].
    ref_yaw : ndarray, shape (n + 1,)
        Reference yaw [rad].
    status, fallback : list of str, length n
        Controller step statuses and fallbacks (see :class:`~quadmpc.control.StepInfo`).
    step_time_s : ndarray, shape (n,)
        Wall time of each controller step [s] (the record's
        :attr:`~quadmpc.control.StepInfo.step_time_s`: the whole ``step`` call). Written to
        ``trajectory.csv`` and :meth:`columns` as ``solve_time_s``.
    slack : ndarray, shape (n,)
        Per-step state-constraint slack.
    exit_reason : ExitReason
    metrics : dict
        Computed from these signals by :func:`~quadmpc.sim.metrics.result_metrics`
        (tracking errors, effort, violations, solver statistics).
    metadata : dict
        Free-form run description (controller, scenario, params, seed...).
    rotor_speeds : ndarray, shape (n + 1, 4) or None
        Rotor speeds [rad/s] when the motor-lag model is on.
    """

    t: Array
    x: Array
    u_cmd: Array
    u_applied: Array
    ref_position: Array
    ref_yaw: Array
    status: list[str]
    fallback: list[str]
    step_time_s: Array
    slack: Array
    exit_reason: ExitReason
    metrics: dict[str, Any] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    rotor_speeds: Array | None = None

    @property
    def solve_time_s(self) -> Array:
        """Removed: raises AttributeError naming :attr:`step_time_s`."""
        raise AttributeError("SimResult.solve_time_s was renamed step_time_s (the wall time "
                             "of each whole controller step [s])")

    @property
    def u(self) -> Array:
        """The inputs the plant received, ``u_applied`` (n, 4)."""
        return self.u_applied

    @property
    def ref(self) -> Array:
        """Reference positions ``ref_position`` (n + 1, 3) [m]."""
        return self.ref_position

    def rmse(self) -> dict[str, float]:
        """Per-axis position RMSE ``{"x", "y", "z", "xyz"}`` [m]."""
        return dict(self.metrics["rmse"])

    # ------------------------------------------------------------- named view
    state_names: ClassVar[tuple[str, ...]] = STATE_NAMES
    """Names of the state components (columns of :attr:`x`)."""
    input_names: ClassVar[tuple[str, ...]] = INPUT_NAMES
    """Names of the input components (columns of :attr:`u_cmd`, :attr:`u_applied`)."""
    state_units: ClassVar[tuple[str, ...]] = STATE_UNITS
    """Units of the state components."""
    input_units: ClassVar[tuple[str, ...]] = INPUT_UNITS
    """Units of the input components."""

    def columns(self) -> dict[str, Array]:
        """Every signal by name, one value per sample time (shape (n + 1,) each).

        Names: ``t``, the state names (``phi`` ... ``z``), ``cmd_<input>`` and
        ``applied_<input>`` (``ft``, ``tau_x``, ``tau_y``, ``tau_z``), ``ref_x``, ``ref_y``,
        ``ref_z``, ``ref_yaw``, ``solve_time_s`` (:attr:`step_time_s`, the whole controller
        step), ``slack`` and, with motor lag, ``omega_1`` ... ``omega_4``. Per-step signals
        (inputs, step statistics) are NaN at the final sample. Units: :data:`COLUMN_UNITS`.
        """
        m = self.t.shape[0]
        n = self.u_cmd.shape[0]

        def pad(a: Array) -> Array:
            out = np.full((m, *a.shape[1:]), np.nan)
            out[:n] = a[:n]
            return out

        cols: dict[str, Array] = {"t": self.t}
        cols.update({nm: self.x[:, i] for i, nm in enumerate(STATE_NAMES)})
        uc, ua = pad(self.u_cmd), pad(self.u_applied)
        cols.update({f"cmd_{nm}": uc[:, i] for i, nm in enumerate(INPUT_NAMES)})
        cols.update({f"applied_{nm}": ua[:, i] for i, nm in enumerate(INPUT_NAMES)})
        cols.update({nm: self.ref_position[:, i] for i, nm in enumerate(_REF_COLS[:3])})
        cols["ref_yaw"] = self.ref_yaw
        cols["solve_time_s"] = pad(self.step_time_s)
        cols["slack"] = pad(self.slack)
        if self.rotor_speeds is not None:
            cols.update({nm: self.rotor_speeds[:, i] for i, nm in enumerate(_ROTOR_COLS)})
        return cols

    def to_pandas(self) -> Any:
        """:meth:`columns` as a ``pandas.DataFrame`` (pandas is an optional dependency).

        Raises
        ------
        ImportError
            With an install hint, when pandas is not installed.
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("SimResult.to_pandas needs pandas: pip install pandas") from exc
        df = pd.DataFrame(self.columns())
        df.attrs["units"] = {c: COLUMN_UNITS[c] for c in df.columns}
        return df

    # ------------------------------------------------------------------ I/O
    def save(self, directory: str | Path) -> Path:
        """Write ``trajectory.csv`` (the series, one column per name of :meth:`columns`)
        and ``result.json`` (exit reason, metrics, metadata, step statuses).

        Returns
        -------
        Path
            The directory.
        """
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        cols = self.columns()
        table = np.column_stack(list(cols.values()))
        with writing(d / "trajectory.csv"):  # a full disk's error names the file
            np.savetxt(d / "trajectory.csv", table, delimiter=",", header=",".join(cols),
                       comments="", fmt="%.10g")
        n = self.u_cmd.shape[0]
        meta = {"exit_reason": self.exit_reason.value, "metrics": self.metrics,
                "metadata": self.metadata, "status": self.status[:n], "fallback": self.fallback,
                "units": {c: COLUMN_UNITS[c] for c in cols}}
        with writing(d / "result.json"):
            (d / "result.json").write_text(json.dumps(to_jsonable(meta), indent=2))
        return d

    @classmethod
    def load(cls, directory: str | Path) -> SimResult:
        """Read a result written by :meth:`save` (columns found by their header names).

        Raises
        ------
        ValueError
            Naming the file and the missing columns when the header lacks one.
        """
        d = Path(directory)
        meta = json.loads((d / "result.json").read_text())
        path = d / "trajectory.csv"
        with path.open() as fh:
            header = fh.readline().strip().split(",")
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        idx = {name: i for i, name in enumerate(header)}
        need = ["t", *STATE_NAMES, *(f"cmd_{n}" for n in INPUT_NAMES),
                *(f"applied_{n}" for n in INPUT_NAMES), *_REF_COLS, "solve_time_s", "slack"]
        missing = [c for c in need if c not in idx]
        if missing:
            raise ValueError(f"{path} lacks the columns {missing}")

        def get(names: Any) -> Array:
            return table[:, [idx[c] for c in names]]

        n = table.shape[0] - 1
        rot = get(_ROTOR_COLS) if all(c in idx for c in _ROTOR_COLS) else None
        return cls(get(["t"])[:, 0], get(STATE_NAMES),
                   get([f"cmd_{c}" for c in INPUT_NAMES])[:n],
                   get([f"applied_{c}" for c in INPUT_NAMES])[:n], get(_REF_COLS[:3]),
                   get(["ref_yaw"])[:, 0], list(meta["status"]), list(meta["fallback"]),
                   get(["solve_time_s"])[:n, 0], get(["slack"])[:n, 0],
                   ExitReason(meta["exit_reason"]), meta["metrics"], meta["metadata"], rot)
