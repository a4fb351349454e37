"""The Monte-Carlo runs table (``runs.csv``): its columns, an append-only writer, and reading
it back to resume an interrupted campaign.

One row per (controller, draw): the outcome columns :data:`RESULT_FIELDS` followed by the
draw's parameters :data:`DRAW_FIELDS` (initial state, mass and inertia factors, wind, gusts,
the weak rotor, the random seeds), so every row can be re-flown on its own.

:class:`RowLog` appends rows as they arrive (flushed after every chunk), so an interrupted
campaign loses at most the chunks in flight; :func:`read_rows` reads back the complete rows
of such a file (a line cut off mid-write is dropped), with their types restored, and refuses
a row that cannot be one of the campaign's (:func:`row_problem`), naming its file and line.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any, TypeGuard

from quadmpc.errors import ConfigError
from quadmpc.experiments.montecarlo_config import MonteCarloConfig, draw
from quadmpc.runtime.io import csv_value, writing
from quadmpc.sim.result import ExitReason

__all__ = ["DRAW_FIELDS", "RESULT_FIELDS", "ROW_FIELDS", "RowLog", "draw_columns", "read_rows",
           "row_problem"]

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
        self.path = Path(path)
        with writing(path):
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
        self._fh: IO[str] = os.fdopen(fd, "w", newline="")
        self._w = csv.DictWriter(self._fh, fieldnames=list(columns), restval="",
                                 lineterminator="\n", extrasaction="ignore")
        with writing(path):
            self._w.writeheader()
        self.add(rows)

    def add(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Append ``rows`` and flush them to the file.

        Raises
        ------
        quadmpc.runtime.io.WriteError
            The file could not be written (the disk is full, say): its message names it.
        """
        with writing(self.path):
            for r in rows:
                self._w.writerow({k: csv_value(v) for k, v in r.items()})
            self._fh.flush()

    def close(self) -> None:
        """Close the file (idempotent; a failing final write is reported, once)."""
        if not self._fh.closed:
            try:
                with writing(self.path):
                    self._fh.close()
            finally:
                with contextlib.suppress(OSError):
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


def _number(v: Any) -> TypeGuard[float]:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def row_problem(row: Mapping[str, Any], cfg: MonteCarloConfig,
                expected: Mapping[str, Any] | None = None) -> str | None:
    """What makes ``row`` (typed, as :func:`read_rows` gives it) impossible as a row of
    ``cfg``'s campaign, or ``None`` if nothing does.

    ``expected`` are the draw's columns (``draw_columns(draw(cfg, row["draw"]))``, computed
    when not given).

    A row must name one of the campaign's controllers and a draw in ``0 … runs−1``, have a
    known exit reason, an end time in ``[0, duration]``, non-negative counts (violations and
    fallbacks at most ``steps``), a finite RMSE and maximum error (RMS ≤ max) exactly when the
    run completed, ``tracked`` equal to "completed and RMSE < threshold", and the draw's
    parameters of draw ``draw`` of this campaign.
    """
    name, i = row.get("controller"), row.get("draw")
    if name not in cfg.controllers:
        return f"controller {name!r} is not one of this campaign's ({', '.join(cfg.controllers)})"
    if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < cfg.runs:
        return f"draw {i!r} is outside 0 ... {cfg.runs - 1}"
    reason = row.get("exit_reason")
    if reason not in {e.value for e in ExitReason}:
        return f"exit_reason {reason!r} is not an exit reason"
    t_end = row.get("t_end")
    if not (_number(t_end) and 0.0 <= t_end <= cfg.duration * (1 + 1e-9)):
        return f"t_end {t_end!r} is not a time in [0, {cfg.duration}] s"
    steps = row.get("steps")
    for c in ("steps", "input_violations", "fallback_steps", "measurement_replaced"):
        v = row.get(c)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            return f"{c} {v!r} is not a count"
    if row["input_violations"] > steps or row["fallback_steps"] > steps:
        return (f"input_violations ({row['input_violations']}) and fallback_steps "
                f"({row['fallback_steps']}) cannot exceed steps ({steps})")
    rmse, peak = row.get("rmse_after_settle"), row.get("max_error_after_settle")
    completed = reason == ExitReason.COMPLETED.value
    if completed:
        if not (_number(rmse) and math.isfinite(rmse) and rmse >= 0.0):
            return f"the run completed but its rmse_after_settle is {rmse!r}, not a finite RMSE"
        if not (_number(peak) and math.isfinite(peak) and peak >= rmse * (1 - 1e-12)):
            return (f"max_error_after_settle {peak!r} is not a finite error at least the RMSE "
                    f"({rmse!r})")
    elif rmse is not None or peak is not None:
        return f"the run ended early ({reason}) but has an RMSE or maximum error"
    tracked = bool(completed and rmse is not None and rmse < cfg.threshold)
    if row.get("tracked") is not tracked:
        return (f"tracked is {row.get('tracked')!r}, but the run "
                + (f"has RMSE {rmse!r} m against the threshold {cfg.threshold} m"
                   if completed else f"ended early ({reason})"))
    if expected is None:
        expected = draw_columns(draw(cfg, i))
    wrong = [c for c, v in expected.items() if c in row and row[c] != v]
    if wrong:
        c = wrong[0]
        return (f"its draw parameters are not those of draw {i} of this campaign "
                f"({', '.join(wrong[:4])}; e.g. {c} is {row[c]!r}, draw {i} has {expected[c]!r})")
    return None


def read_rows(path: str | os.PathLike[str], controllers: Sequence[str],
              runs: int, *, campaign: MonteCarloConfig | None = None) -> list[dict[str, Any]]:
    """The complete rows of a (possibly interrupted) ``runs.csv``, typed as when written.

    A last line cut off mid-write is dropped (that draw is simply flown again), and so is a
    second copy of a row. Any other line must be a whole, well-formed row of one of
    ``controllers`` and a draw in ``0 … runs−1`` (with ``campaign``: every check of
    :func:`row_problem`); anything else is refused, naming the file and line, because a
    summary built from it would be wrong.

    Parameters
    ----------
    path : str or os.PathLike
        The table; a missing file holds no rows.
    controllers : sequence of str
        The campaign's controllers.
    runs : int
        The campaign's number of draws.
    campaign : MonteCarloConfig, optional
        The campaign's settings: check every row with :func:`row_problem`.

    Raises
    ------
    ConfigError
        The file is not a regular file, lacks a column of :data:`RESULT_FIELDS`, or holds a row
        that cannot be the campaign's (``"FILE:LINE: ..."``), or two different rows of one
        (controller, draw).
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
    seen: dict[tuple[str, int], dict[str, Any]] = {}
    draws: dict[int, dict[str, Any]] = {}  # draw i's columns, the same for every controller
    for raw in reader:
        where = f"{p}:{reader.line_num}"
        if None in raw or any(v is None for v in raw.values()):
            raise _refused(where, f"the row has {len(raw) - (None in raw)} of "
                                  f"{len(header)} fields")
        try:
            row = {c: _convert(c, raw[c]) for c in ROW_FIELDS if c in raw}
        except ValueError as exc:
            raise _refused(where, f"a malformed value ({exc})") from None
        if row["controller"] not in wanted:
            problem: str | None = (f"controller {row['controller']!r} is not one of this "
                                   f"campaign's ({', '.join(controllers)})")
        elif not 0 <= row["draw"] < runs:
            problem = f"draw {row['draw']} is outside 0 ... {runs - 1}"
        elif campaign is None:
            problem = None
        else:
            if row["draw"] not in draws:
                draws[row["draw"]] = draw_columns(draw(campaign, row["draw"]))
            problem = row_problem(row, campaign, draws[row["draw"]])
        if problem is not None:
            raise _refused(where, problem)
        key = (row["controller"], row["draw"])
        if key in seen and seen[key] != row:
            raise _refused(where, f"a second, different row of {key[0]} draw {key[1]}")
        seen.setdefault(key, row)
    return list(seen.values())


def _refused(where: str, problem: str) -> ConfigError:
    return ConfigError(f"{where}: {problem}: not a row of this campaign")
