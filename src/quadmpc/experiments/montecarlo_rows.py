"""The Monte-Carlo runs table (``runs.csv``): its columns, an append-only writer, and reading
it back to resume an interrupted campaign.

One row per (controller, draw): the outcome columns :data:`RESULT_FIELDS` followed by the
draw's parameters :data:`DRAW_FIELDS` (initial state, mass and inertia factors, wind, gusts,
the weak rotor, the random seeds), so every row can be re-flown on its own.

:class:`RowLog` appends rows as they arrive (flushed after every chunk), so an interrupted
campaign loses at most the chunks in flight; :func:`read_rows` reads back the complete rows
of such a file (a line cut off mid-write is dropped), with their types restored.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from quadmpc.errors import ConfigError
from quadmpc.runtime.io import csv_value

__all__ = ["DRAW_FIELDS", "RESULT_FIELDS", "ROW_FIELDS", "RowLog", "draw_columns", "read_rows"]

RESULT_FIELDS = ("controller", "draw", "exit_reason", "t_end", "rmse_after_settle",
                 "max_error_after_settle", "tracked", "input_violations", "fallback_steps",
                 "steps", "measurement_replaced")
"""Outcome columns of a row (see :func:`quadmpc.experiments.montecarlo.run_chunk`)."""

_STATE = ("phi", "theta", "psi", "p", "q", "r", "vx", "vy", "vz", "x", "y", "z")

DRAW_FIELDS = (*(f"x0_{s}" for s in _STATE), "mass_scale", "inertia_scale_x",
               "inertia_scale_y", "inertia_scale_z", "wind_x", "wind_y", "wind_z",
               "gust_std_x", "gust_std_y", "gust_std_z", "weak_rotor", "weak_effectiveness",
               "wind_seed", "noise_seed")
"""The draw's parameters: initial state (rad, rad/s, m/s, m; NED), mass and inertia factors,
mean wind [m/s], gust standard deviations [m/s], weak rotor index (0–3) and its
effectiveness, and the wind and noise seeds."""

ROW_FIELDS = (*RESULT_FIELDS, *DRAW_FIELDS)
"""Every column of ``runs.csv``, in order."""

_INT = {"draw", "input_violations", "fallback_steps", "steps", "measurement_replaced",
        "weak_rotor", "wind_seed", "noise_seed"}
_STR = {"controller", "exit_reason"}
_OPTIONAL = {"rmse_after_settle", "max_error_after_settle"}


def draw_columns(d: Any) -> dict[str, Any]:
    """The :data:`DRAW_FIELDS` of a :class:`~quadmpc.experiments.montecarlo_config.Draw`."""
    out: dict[str, Any] = {f"x0_{s}": float(v) for s, v in zip(_STATE, d.x0, strict=True)}
    out["mass_scale"] = float(d.mass_scale)
    for axis, i, w, g in zip("xyz", d.inertia_scale, d.wind_velocity, d.gust_std, strict=True):
        out[f"inertia_scale_{axis}"] = float(i)
        out[f"wind_{axis}"] = float(w)
        out[f"gust_std_{axis}"] = float(g)
    out.update(weak_rotor=int(d.weak_rotor), weak_effectiveness=float(d.weak_effectiveness),
               wind_seed=int(d.wind_seed), noise_seed=int(d.noise_seed))
    return out


class RowLog:
    """Append rows to a CSV file as they arrive, flushed after each batch.

    Parameters
    ----------
    path : Path
        The file (already checked by the caller, e.g. through
        :meth:`quadmpc.runtime.outputs.GuardedOutputDir.file`); created or truncated, never followed
        if it is a symbolic link.
    rows : iterable of mapping
        Rows to write first (those of a resumed campaign).
    columns : sequence of str
        The header (default :data:`ROW_FIELDS`).
    """

    def __init__(self, path: Path, rows: Iterable[Mapping[str, Any]] = (),
                 columns: Sequence[str] = ROW_FIELDS) -> None:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
        self._fh: IO[str] = os.fdopen(fd, "w", newline="")
        self._w = csv.DictWriter(self._fh, fieldnames=list(columns), restval="",
                                 lineterminator="\n", extrasaction="ignore")
        self._w.writeheader()
        self.add(rows)

    def add(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Append ``rows`` and flush them to the file."""
        for r in rows:
            self._w.writerow({k: csv_value(v) for k, v in r.items()})
        self._fh.flush()

    def close(self) -> None:
        """Close the file (idempotent)."""
        if not self._fh.closed:
            self._fh.close()

    def __enter__(self) -> RowLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _convert(col: str, text: str) -> Any:
    if col in _STR:
        return text
    if col == "tracked":
        if text not in ("True", "False"):
            raise ValueError(f"tracked must be True or False, got {text!r}")
        return text == "True"
    if text == "" and col in _OPTIONAL:
        return None
    return int(text) if col in _INT else float(text)


def read_rows(path: str | os.PathLike[str], controllers: Sequence[str],
              runs: int) -> list[dict[str, Any]]:
    """The complete rows of a (possibly interrupted) ``runs.csv``, typed as when written.

    Rows of other controllers, draws outside ``0 … runs−1``, duplicates (the first is
    kept), rows with a missing or malformed value, and a last line cut off mid-write are
    dropped: those draws are simply flown again.

    Parameters
    ----------
    path : str or os.PathLike
        The table; a missing file holds no rows.
    controllers : sequence of str
        The campaign's controllers.
    runs : int
        The campaign's number of draws.

    Raises
    ------
    ConfigError
        The file is not a regular file, or lacks a column of :data:`RESULT_FIELDS`.
    """
    p = Path(path)
    if not p.exists():
        return []
    if not p.is_file():
        raise ConfigError(f"{p} is not a regular file")
    text = p.read_bytes().decode("utf-8", "replace")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # the last row was cut off mid-write
    reader = csv.DictReader(io.StringIO(text, newline=""))
    header = list(reader.fieldnames or [])
    missing = [c for c in RESULT_FIELDS if c not in header]
    if header and missing:
        raise ConfigError(f"{p} is not a runs table of this version: no column(s) {missing}")
    wanted = set(controllers)
    seen: set[tuple[str, int]] = set()
    out: list[dict[str, Any]] = []
    for raw in reader:
        if None in raw or any(v is None for v in raw.values()):
            continue
        try:
            row = {c: _convert(c, raw[c]) for c in ROW_FIELDS if c in raw}
        except ValueError:
            continue
        key = (row["controller"], row["draw"])
        if row["controller"] not in wanted or not 0 <= row["draw"] < runs or key in seen:
            continue
        seen.add(key)
        out.append(row)
    return out
