"""Helpers shared by the subcommands: output folders and JSON writing."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import ConfigError

__all__ = ["OutputDir", "scenario_source", "write_json"]


class OutputDir:
    """An output folder that files are confined to.

    Parameters
    ----------
    path : str or Path
        The folder (created if missing).
    force : bool
        Allow overwriting files that already exist in it.
    """

    def __init__(self, path: str | Path, force: bool = False) -> None:
        self.root = Path(path).expanduser().resolve()
        if self.root.exists() and not self.root.is_dir():
            raise ConfigError(f"--out {path} exists and is not a directory")
        self.root.mkdir(parents=True, exist_ok=True)
        self.force = force

    def file(self, name: str) -> Path:
        """Path of ``name`` inside the folder; refuses escapes and (without force) overwrites."""
        p = (self.root / name).resolve()
        if p != self.root and self.root not in p.parents:
            raise ConfigError(f"output path {name!r} escapes the output folder {self.root}")
        if p.exists() and not self.force:
            raise ConfigError(f"{p} already exists; pass --force to overwrite")
        p.parent.mkdir(parents=True, exist_ok=True)
        return p


def write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON (non-finite floats become null)."""
    from ..io import to_jsonable as _jsonable

    path.write_text(json.dumps(_jsonable(obj), indent=2, allow_nan=False) + "\n")
    return path


def scenario_source(scenario: str | None, config: str | None) -> str:
    """The scenario to load from a positional built-in name or ``--config FILE`` (exactly one).

    Raises
    ------
    ConfigError
        Neither or both were given.
    """
    if scenario and config:
        raise ConfigError("give either a scenario name or --config FILE, not both")
    source = config or scenario
    if not source:
        raise ConfigError("name a scenario (hover, circle, helix) or pass --config FILE")
    return source

