"""Helpers shared by the subcommands: output folders, JSON writing, the progress switch and
the scenario argument."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from ..experiments.scenario import read_scenario_table

__all__ = ["OutputDir", "add_progress_argument", "add_scenario_arguments", "progress_enabled",
           "scenario_source", "scenario_table", "write_json"]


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
    from ..io import write_json as _write

    return _write(path, obj)


def add_progress_argument(p: argparse.ArgumentParser) -> None:
    """Register ``--progress auto|on|off`` (the one progress switch of every subcommand)."""
    p.add_argument("--progress", choices=["auto", "on", "off"], default="auto",
                   help="progress bar on stderr (auto: only when stderr is a terminal)")
    p.add_argument("--no-progress", dest="progress", action="store_const", const="off",
                   help=argparse.SUPPRESS)  # older spelling of --progress off


def progress_enabled(args: argparse.Namespace) -> bool:
    """Whether to draw a progress bar, from ``--progress``."""
    mode = getattr(args, "progress", "auto")
    return mode == "on" or (mode == "auto" and sys.stderr.isatty())


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    """Register the positional built-in scenario name, ``--config FILE`` and ``--vehicle``."""
    p.add_argument("scenario", nargs="?", help="built-in scenario: hover, circle or helix")
    p.add_argument("--config", metavar="FILE",
                   help="TOML scenario file (instead of a built-in name)")
    add_vehicle_argument(p)


def add_vehicle_argument(p: argparse.ArgumentParser, what: str | None = None) -> None:
    """Register ``--vehicle NAME`` (a preset of :mod:`quadmpc.vehicles`); ``what`` replaces
    the description of its effect in the help."""
    from .. import vehicles

    effect = what or ("its parameters and motor lag, and for any but the paper's vehicle its "
                      "own limits, weights and dt = 0.02 s (--set still overrides)")
    p.add_argument("--vehicle", metavar="NAME",
                   help=f"vehicle preset ({', '.join(vehicles.names())}): {effect}")


def vehicle_overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The overrides of ``--vehicle`` (empty without it)."""
    name = getattr(args, "vehicle", None)
    if name is None:
        return {}
    from ..config import vehicle_overrides

    return vehicle_overrides(name)


def scenario_table(args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """``(label, table)`` of the scenario named positionally (built-in names only) or by
    ``--config FILE`` (files only).

    Raises
    ------
    ConfigError
        Neither or both given, an unknown name, a missing or invalid file.
    """
    source = scenario_source(args.scenario, args.config)
    if args.config:
        return str(Path(args.config).expanduser().resolve()), read_scenario_table(
            args.config, "file")
    if source.endswith(".toml") or "/" in source:
        raise ConfigError(f"{source!r} looks like a file: use --config {source}")
    return source, read_scenario_table(source, "name")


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

