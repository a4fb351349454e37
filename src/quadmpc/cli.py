"""The ``quadmpc`` command line (also ``python -m quadmpc``).

Every subcommand writes machine-readable results (JSON/CSV) next to its figures. Errors in
the input (bad flags, missing files, invalid values, an output folder another command is
writing) print one line and exit with status 2; nothing prints a traceback unless ``--debug``
is given (anywhere on the command line). SIGINT (Ctrl-C) and SIGTERM stop the command and its
workers, print one line and exit with status 130 and 143.

Only the standard library and the command modules load before a command runs, so
``quadmpc --help`` answers quickly.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import sys
from collections.abc import Callable, Sequence

from quadmpc import __version__
from quadmpc.errors import ConfigError, QuadmpcError
from quadmpc.runtime.interrupts import exit_after_interrupt, report_interrupt, signals_as_interrupts

SUBCOMMANDS = ("run", "stability", "reproduce", "sweep", "bench", "montecarlo", "rotorpy_study")
"""Subcommand modules in :mod:`quadmpc.commands`, in help order."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def closest_flag(parser: argparse.ArgumentParser, word: str) -> str | None:
    """The flag of ``parser`` closest to the unknown ``word`` (``--contoller`` →
    ``--controller``; the part after ``=`` ignored), or ``None`` when none is close or
    ``word`` is not a flag."""
    if not word.startswith("-"):
        return None
    flags = [o for a in parser._actions for o in a.option_strings if o.startswith("--")]
    match = difflib.get_close_matches(word.split("=", 1)[0], flags, n=1, cutoff=0.6)
    return match[0] if match else None


def unrecognized_message(parser: argparse.ArgumentParser, extras: Sequence[str]) -> str:
    """The error for the unrecognized arguments ``extras`` of ``parser``, with the closest
    flag of each unknown one (:func:`closest_flag`)."""
    hints = []
    for word in extras:
        near = closest_flag(parser, word)
        if near is not None:
            hints.append((word.split("=", 1)[0], near))
    text = f"unrecognized arguments: {' '.join(extras)}"
    if len(hints) == 1:
        return f"{text}; did you mean {hints[0][1]}?"
    if hints:
        return f"{text}; did you mean " + ", ".join(f"{n} (for {w})" for w, n in hints) + "?"
    return text


def parse_command_line(parser: argparse.ArgumentParser,
                       argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse ``argv`` like :meth:`~argparse.ArgumentParser.parse_args`, but report
    unrecognized arguments as an error of the subcommand they were given to
    (``quadmpc run: error: ...``), with the closest flag suggested; exits with status 2."""
    args, extras = parser.parse_known_args(argv)
    if extras:
        owner = getattr(parser, "subcommands", {}).get(getattr(args, "command", None), parser)
        owner.error(unrecognized_message(owner, extras))
    return args


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = _Parser(prog="quadmpc", description="Quadrotor trajectory tracking with MPC.")
    parser.add_argument("--version", action="version", version=f"quadmpc {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subcommands: dict[str, argparse.ArgumentParser] = {}
    parser.subcommands = subcommands  # type: ignore[attr-defined]
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"quadmpc.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"quadmpc.commands.{name}":
                continue  # not built (yet)
            if exc.name is None or exc.name.split(".")[0] == "quadmpc":
                raise
            # an optional dependency is missing: keep every other subcommand working
            p = sub.add_parser(name, help=f"(unavailable: needs {exc.name})", add_help=False,
                               prefix_chars="\x01")  # accept any arguments
            p.add_argument("rest", nargs=argparse.REMAINDER)
            p.set_defaults(_handler=_missing_dependency(name, exc.name))
            continue
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        subcommands[mod.NAME] = p
        mod.add_arguments(p)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show tracebacks on errors")
        p.set_defaults(_handler=mod.run, _flags=dict(getattr(mod, "FLAGS", {})),
                       _flag_map=getattr(mod, "flag_map", None))
    return parser


def _missing_dependency(command: str, package: str) -> Callable[[argparse.Namespace], int]:
    def handler(args: argparse.Namespace) -> int:
        raise ConfigError(f"'quadmpc {command}' needs the optional package {package!r}, which "
                          "is not installed (install quadmpc with the matching extra, e.g. "
                          "pip install 'quadmpc[test]')")

    return handler


def error_message(exc: BaseException, flags: dict[str, str]) -> str:
    """The message of ``exc``, with the settings field it names replaced by the command-line
    flag that sets it (``flags``: field → flag, e.g. ``{"settle_time": "--settle-time"}``)."""
    text = str(exc)
    field = getattr(exc, "field", None)  # a quadmpc.config.FieldError (duck-typed: no import)
    if isinstance(exc, ConfigError) and isinstance(field, str) and field in flags:
        flag = flags[field]
        if text.startswith(field):
            return flag + text[len(field):]
        return f"{flag}: {text}"
    return text


def one_line(text: str, limit: int = 2000) -> str:
    """``text`` made safe to print as one line: escapes and control characters removed
    (:func:`~quadmpc.argcheck.sanitize_name`), at most ``limit`` characters."""
    from quadmpc.argcheck import sanitize_name

    return sanitize_name(text, max_len=limit)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``quadmpc``; returns the exit status."""
    parser = build_parser()
    args = parse_command_line(parser, argv)
    if not hasattr(args, "debug"):
        args.debug = False
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        with signals_as_interrupts():
            return int(args._handler(args) or 0)
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM as interrupts.Terminated
        return exit_after_interrupt(report_interrupt(exc, f"quadmpc {args.command}"))
    except (ConfigError, ValueError, FileNotFoundError, PermissionError, OSError) as exc:
        if args.debug:
            raise
        flags = getattr(args, "_flags", {})
        if callable(getattr(args, "_flag_map", None)):
            flags = args._flag_map(args)
        msg = one_line(error_message(exc, flags))
        print(f"quadmpc {args.command}: error: {msg}", file=sys.stderr)
        return 2
    except QuadmpcError as exc:  # a run that could not go on (e.g. the sensor was lost)
        if args.debug:
            raise
        print(f"quadmpc {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one clear line, details with --debug
        if args.debug:
            raise
        print(f"quadmpc {args.command}: internal error ({type(exc).__name__}: "
              f"{one_line(str(exc))}); "
              "rerun with --debug for the traceback and please report it", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
