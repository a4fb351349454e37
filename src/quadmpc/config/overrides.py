"""Dotted-path overrides of a scenario table: one parser for every front end.

``parse_overrides(["reference.radius=2", "horizon=5"])`` gives
``{"reference.radius": 2, "horizon": 5}``; :func:`apply_overrides` writes such a mapping into
a copy of a table, expanding the short names of :data:`ALIASES`; :func:`parse_grid_item` reads
one swept parameter ``"name=v1,v2,..."``. Values are TOML (``20``, ``0.5``, ``true``,
``"paper"``, ``[1, 2]``); a bare word is a string.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from quadmpc.argcheck import truncate
from quadmpc.config.reader import FieldError
from quadmpc.runtime.safeio import MAX_TOML_DEPTH, toml_nesting_depth

__all__ = ["ALIASES", "apply_overrides", "parse_grid_item", "parse_overrides", "parse_value"]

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


def parse_value(text: str) -> Any:
    """Parse an override value as TOML (``20``, ``0.5``, ``true``, ``"paper"``, ``[1, 2]``);
    a bare word is taken as a string.

    Raises
    ------
    ConfigError
        The value nests arrays or tables more than
        :data:`~quadmpc.runtime.safeio.MAX_TOML_DEPTH` deep.
    """
    if toml_nesting_depth(text) >= MAX_TOML_DEPTH:  # the "v =" key adds one level
        raise FieldError(f"override value {truncate(text)} nests more than "
                         f"{MAX_TOML_DEPTH - 1} levels deep")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items: Iterable[str], field: str = "overrides") -> dict[str, Any]:
    """Parse ``KEY=VALUE`` items into a dotted-path override mapping (later items win).

    Parameters
    ----------
    items : iterable of str
        ``"reference.radius=2"``, ``"controller.mpc.mode=paper"``, ``"horizon=5"``.
    field : str
        Name of the whole list in error messages (a front end maps it to its own flag).

    Raises
    ------
    FieldError
        An item without ``=`` or with an empty key (``field`` names the list).
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = str(item).partition("=")
        if not sep or not key.strip():
            raise FieldError(f"{field} expects KEY=VALUE, got {truncate(item)}", field)
        out[key.strip()] = parse_value(value.strip())
    return out


def parse_grid_item(text: str, field: str = "grid") -> tuple[str, list[Any]]:
    """Parse ``"name=v1,v2,..."`` into ``(name, [values])`` (one swept parameter).

    Raises
    ------
    FieldError
        No ``=``, an empty name, or no values (``field`` names the grid in the message).
    """
    name, sep, vals = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise FieldError(f"{field} expects NAME=V1,V2,..., got {truncate(text)}", field)
    values = [parse_value(v.strip()) for v in vals.split(",") if v.strip()]
    if not values:
        raise FieldError(f"{field} parameter {name} has no values", field)
    return name, values


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Return a copy of ``data`` with dotted-path overrides applied.

    Parameters
    ----------
    data : mapping
        Scenario table.
    overrides : mapping
        ``{"controller.mpc.horizon": 10, "q_scale": 0.1, ...}``; short names from
        :data:`ALIASES` are expanded.

    Raises
    ------
    FieldError
        A path runs through a value that is not a table.
    """
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        path = ALIASES.get(key, key).split(".")
        if len(path) > MAX_TOML_DEPTH:
            raise FieldError(f"override key {truncate(key)} has {len(path)} parts; at most "
                             f"{MAX_TOML_DEPTH} are accepted", "overrides")
        node = out
        for part in path[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise FieldError(f"cannot set {key}: {part} is not a table", key)
            node = nxt
        node[path[-1]] = value
    return out
