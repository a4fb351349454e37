"""Which ids a (possibly interrupted) runs table already holds: the bookkeeping of a resumable
campaign. :mod:`quadmpc.runtime.outputs` re-exports both functions."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from pathlib import Path

from quadmpc.errors import ConfigError

__all__ = ["completed_ids", "missing_ids"]


def completed_ids(csv_path: str | os.PathLike[str], *, id_column: str = "draw",
                  group_column: str | None = "controller",
                  required: Iterable[str] = ()) -> dict[str, set[int]]:
    """Which ids a runs table already holds, per group (for resuming a campaign).

    A table cut short by an interrupt is read up to its last complete line; rows with a
    missing or non-integer id, a missing group, or an empty ``required`` field are skipped.

    Parameters
    ----------
    csv_path : str or os.PathLike
        The CSV file (header row first). A missing file holds nothing.
    id_column : str
        Column of the integer id (a Monte-Carlo draw index).
    group_column : str or None
        Column that groups ids (the controller); ``None`` puts every row in group ``""``.
    required : iterable of str
        Columns that must be non-empty for a row to count (e.g. ``"exit_reason"``).

    Returns
    -------
    dict of str to set of int
        ``{group: {id, ...}}``.

    Raises
    ------
    ConfigError
        The file has no ``id_column`` / ``group_column`` header, or is not a regular file.
    """
    p = Path(csv_path)
    if not p.exists():
        return {}
    if not p.is_file():
        raise ConfigError(f"{p} is not a regular file")
    need = list(required)
    out: dict[str, set[int]] = {}
    text = p.read_bytes().decode("utf-8", "replace")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # the last row was cut off mid-write
    reader = csv.DictReader(io.StringIO(text, newline=""))
    header = reader.fieldnames or []
    if header:
        for col in [id_column, *([group_column] if group_column else []), *need]:
            if col not in header:
                raise ConfigError(f"{p} has no column {col!r} (columns: {header[:20]})")
    for row in reader:
        if None in row or any(v is None for v in row.values()):
            continue  # a short or over-long row: cut off mid-write
        try:
            i = int(row[id_column])
        except ValueError:
            continue
        group = row[group_column] if group_column else ""
        if not group and group_column:
            continue
        if any(not row[c] for c in need):
            continue
        out.setdefault(group, set()).add(i)
    return out


def missing_ids(total: int, done: Iterable[int]) -> list[int]:
    """Ids ``0 … total−1`` not in ``done``, ascending.

    Raises
    ------
    ValueError
        ``total`` is not a non-negative integer.
    """
    if isinstance(total, bool) or not isinstance(total, int) or total < 0:
        raise ValueError(f"total must be a non-negative integer, got {total!r}")
    have = set(done)
    return [i for i in range(total) if i not in have]
