"""Helpers shared by the subcommands: output folders, JSON writing, the progress switch and
the scenario argument.

The command modules import only the standard library and this module at import time (the
heavy modules load inside each command's ``run``), so ``quadmpc --help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from quadmpc.errors import ConfigError
from quadmpc.runtime.outputs import GuardedOutputDir

__all__ = ["MAX_WORKERS", "add_progress_argument", "add_scenario_arguments", "check_workers",
           "open_output", "progress_enabled", "scenario_source", "scenario_table", "write_json"]


MAX_WORKERS = 1024
"""Largest ``--workers`` accepted (local process pools)."""


def check_workers(workers: int | None) -> None:
    """``--workers``: absent, or an integer in [1, :data:`MAX_WORKERS`].

    Raises
    ------
    ConfigError
        Out of range.
    """
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"--workers must be in [1, {MAX_WORKERS}], got {workers}")


def open_output(args: argparse.Namespace, command: str) -> GuardedOutputDir:
    """The command's ``--out`` folder, guarded (:class:`~quadmpc.runtime.outputs.GuardedOutputDir`).

    Use it as ``with open_output(args, "run") as out:``: inside the block the folder is
    locked against a second writer (which gets a one-line error and exit status 2), holds the
    partial marker ``PARTIAL.json`` until the block ends without an exception, and every file
    goes through :meth:`~quadmpc.runtime.outputs.GuardedOutputDir.file` (no escape through ``..`` or
    symbolic links, no overwrite without ``--force``).

    Parameters
    ----------
    args : argparse.Namespace
        Needs ``out``; ``force`` is used when present.
    command : str
        The subcommand's name (recorded in the marker and lock file).

    Raises
    ------
    ConfigError
        ``--out`` is empty, names a file, or cannot be created.
    """
    return GuardedOutputDir(args.out, bool(getattr(args, "force", False)),
                            command=f"quadmpc {command}")


def write_json(path: Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON (non-finite floats become null)."""
    from quadmpc.runtime.io import write_json as _write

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


VEHICLE_NAMES = ("bresciani", "crazyflie2", "hummingbird")
"""The presets named in ``--vehicle``'s help (equal to :func:`quadmpc.vehicles.names`, tested;
written out so that ``--help`` imports no numerical module)."""


def add_vehicle_argument(p: argparse.ArgumentParser, what: str | None = None) -> None:
    """Register ``--vehicle NAME`` (a preset of :mod:`quadmpc.vehicles`); ``what`` replaces
    the description of its effect in the help."""
    effect = what or ("its parameters and motor lag, and for any but the paper's vehicle its "
                      "own limits, weights and dt = 0.02 s (--set still overrides)")
    p.add_argument("--vehicle", metavar="NAME",
                   help=f"vehicle preset ({', '.join(VEHICLE_NAMES)}): {effect}")


def vehicle_overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The overrides of ``--vehicle`` (empty without it)."""
    name = getattr(args, "vehicle", None)
    if name is None:
        return {}
    from quadmpc.config import vehicle_overrides

    return vehicle_overrides(name)


def scenario_table(args: argparse.Namespace) -> tuple[str, dict[str, Any]]:
    """``(label, table)`` of the scenario named positionally (built-in names only) or by
    ``--config FILE`` (files only).

    Raises
    ------
    ConfigError
        Neither or both given, an unknown name, a missing or invalid file.
    """
    from quadmpc.experiments.scenario import read_scenario_table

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

