"""Plain-data conversion, file writing and the run record shared by every output.

* One JSON conversion (:func:`to_jsonable`) and writer (:func:`write_json`).
* One CSV writer (:func:`write_csv`): union of the rows' columns, blanks for missing or
  non-finite values, floats written with ``repr`` (exact round trip).
* Name-based conversion of dataclasses (:func:`to_dict`, :func:`from_dict`): fields are
  matched by name, never by position.
* :class:`RunRecord`: one finished or failed closed-loop run, as the run, sweep,
  Monte-Carlo and reproduction outputs keep it.
* A write that fails (a full disk, a file name too long) raises :class:`WriteError`, an
  :class:`OSError` whose message names the file (:func:`writing`).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from quadmpc.runtime.safeio import shown_path

__all__ = ["RunRecord", "WriteError", "csv_value", "from_dict", "to_dict", "to_jsonable",
           "write_csv", "write_json", "writing"]

T = TypeVar("T")
Array = NDArray[np.float64]


def to_jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON data.

    Dictionaries (keys turned into strings), lists, tuples and arrays are converted
    recursively; numpy scalars become Python numbers; non-finite floats become ``None``
    (JSON has no NaN); enums become their values. Anything else is returned unchanged.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Enum):
        return obj.value
    return obj


class WriteError(OSError):
    """Writing a file failed (``errno``, ``strerror`` and the full ``filename`` as the
    operating system gave them); the message names the file, shortened
    (:func:`~quadmpc.runtime.safeio.shown_path`): ``"cannot write /tmp/o/run.json: No
    space left on device"``."""

    def __str__(self) -> str:
        name = shown_path(self.filename) if self.filename is not None else "a file"
        return f"cannot write {name}: {self.strerror or 'error ' + str(self.errno)}"


@contextlib.contextmanager
def writing(path: str | os.PathLike[str]) -> Iterator[None]:
    """Within the block, an :class:`OSError` (the disk full, a name too long, no
    permission) becomes a :class:`WriteError` naming ``path``."""
    try:
        yield
    except WriteError:
        raise
    except OSError as exc:
        raise WriteError(exc.errno, exc.strerror or str(exc),
                         exc.filename if exc.filename is not None else os.fspath(path)
                         ) from exc


def write_json(path: str | Path, obj: Any, *, indent: int = 2) -> Path:
    """Write ``to_jsonable(obj)`` to ``path`` as strict JSON (no NaN) with a final newline.

    Raises
    ------
    WriteError
        The file could not be written (its message names it).
    """
    p = Path(path)
    text = json.dumps(to_jsonable(obj), indent=indent, allow_nan=False) + "\n"
    with writing(p):
        p.write_text(text)
    return p


def csv_value(v: Any) -> Any:
    """A value as written to CSV: floats by ``repr`` (exact), non-finite and ``None`` blank,
    numpy scalars as Python numbers, enums by value."""
    v = to_jsonable(v)
    if isinstance(v, float):
        return repr(v)
    if v is None:
        return ""
    return v


def write_csv(path: str | Path, rows: Iterable[Mapping[str, Any]],
              columns: Sequence[str] | None = None, *, last: Sequence[str] = ()) -> Path:
    """Write dict rows as CSV.

    Parameters
    ----------
    path : str or Path
    rows : iterable of mapping
    columns : sequence of str, optional
        The columns in order; default: every key of every row, in first-seen order.
    last : sequence of str
        Columns moved to the end (e.g. ``("error",)``).

    Returns
    -------
    Path
    """
    rows = list(rows)
    cols: list[str] = list(columns) if columns is not None else []
    if columns is None:
        for r in rows:
            cols.extend(k for k in r if k not in cols)
    cols = [c for c in cols if c not in last] + list(last)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, restval="", lineterminator="\n",
                       extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: csv_value(v) for k, v in r.items()})
    p = Path(path)
    with writing(p):
        p.write_text(buf.getvalue())
    return p


def to_dict(obj: Any) -> dict[str, Any]:
    """A dataclass instance as ``{field name: value}`` (nested dataclasses converted too)."""
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"obj must be a dataclass instance, got {type(obj).__name__}")
    return {f.name: (to_dict(v) if dataclasses.is_dataclass(v := getattr(obj, f.name))
                     and not isinstance(v, type) else v)
            for f in dataclasses.fields(obj)}


def from_dict(cls: type[T], data: Mapping[str, Any]) -> T:
    """Build dataclass ``cls`` from a mapping, by field name.

    Raises
    ------
    TypeError
        ``cls`` is not a dataclass, or ``data`` has keys that are not fields of it.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"cls must be a dataclass, got {cls!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise TypeError(f"{cls.__name__} has no field(s) {unknown}; fields: {sorted(names)}")
    return cls(**dict(data))


@dataclasses.dataclass
class RunRecord:
    """One closed-loop run reduced to plain data: finished or failed (picklable).

    Attributes
    ----------
    key, source, label : str
        Identifier, scenario (name or path) and display label of the run.
    overrides : dict
        The dotted-path overrides the scenario was loaded with.
    error : str or None
        Why the run could not be made (bad configuration, exception); ``None`` if it ran.
    exit_reason : str
        The simulator's exit reason (``"completed"`` unless it stopped early).
    metrics : dict
        :func:`~quadmpc.sim.metrics.compute_metrics` output plus solver statistics.
    t : ndarray, shape (n + 1,)
        Times [s] (empty when the series were not kept).
    x : ndarray, shape (n + 1, 12)
        States (NED).
    ref_position : ndarray, shape (n + 1, 3)
        Reference positions [m] (NED).
    u_applied : ndarray, shape (n, 4)
        Applied ``[ft, τx, τy, τz]``.
    rotor_speeds : ndarray, shape (n, 4)
        Rotor speeds [rad/s] from the inverse mixing of ``u_applied``.
    wall_s : float
        Wall time of the run [s].
    seed : int
        Seed of the run's random streams.
    """

    key: str
    source: str
    overrides: dict[str, Any]
    label: str = ""
    error: str | None = None
    exit_reason: str = ""
    metrics: dict[str, Any] = dataclasses.field(default_factory=dict)
    t: Array = dataclasses.field(default_factory=lambda: np.zeros(0))
    x: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 12)))
    ref_position: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    u_applied: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 4)))
    rotor_speeds: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 4)))
    wall_s: float = 0.0
    seed: int = 0

    @property
    def ok(self) -> bool:
        """The run was made and reached its final time."""
        return self.error is None and self.exit_reason == "completed"

    def rmse(self, axis: str) -> float:
        """RMSE [m] on ``axis`` (x, y, z, xyz); NaN if the run failed."""
        v = self.metrics.get("rmse", {}).get(axis) if self.error is None else None
        return float(v) if v is not None else math.nan

    def status_text(self) -> str:
        """``"ok"``, ``"stopped early: <reason> at t=…"`` or ``"failed: <error>"``."""
        if self.error is not None:
            return f"failed: {self.error}"
        if self.exit_reason != "completed":
            t_end = self.metrics.get("t_end", float("nan"))
            return f"stopped early: {self.exit_reason} at t={t_end:.2f} s"
        return "ok"

    def summary(self) -> dict[str, Any]:
        """The record without its time series (JSON-ready after :func:`to_jsonable`)."""
        return {"key": self.key, "source": self.source, "overrides": self.overrides,
                "label": self.label, "seed": self.seed, "error": self.error,
                "exit_reason": self.exit_reason, "metrics": self.metrics,
                "wall_s": self.wall_s}
