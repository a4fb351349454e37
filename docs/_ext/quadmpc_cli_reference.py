"""A Sphinx directive that prints the ``quadmpc`` command line's own help text.

``.. quadmpc-cli::`` renders ``quadmpc --help`` and then ``quadmpc COMMAND --help`` for
every subcommand, straight from :func:`quadmpc.cli.build_parser`, so the reference never
lags behind the flags.
"""

from __future__ import annotations

import argparse
from typing import Any

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

WIDTH = 92


def _fixed_width(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = lambda prog: argparse.HelpFormatter(prog, width=WIDTH)


def cli_help_texts() -> list[tuple[str, str]]:
    """``[(title, help text)]``: the main parser first, then each subcommand in help order."""
    from quadmpc.cli import build_parser

    parser = build_parser()
    _fixed_width(parser)
    out = [("quadmpc", parser.format_help())]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                _fixed_width(sub)
                out.append((f"quadmpc {name}", sub.format_help()))
    return out


class CliReference(SphinxDirective):
    """Emit a heading per command with its help text as a literal block."""

    has_content = False

    def run(self) -> list[nodes.Node]:
        result: list[nodes.Node] = []
        for title, text in cli_help_texts():
            heading = nodes.rubric(text=title, ids=[nodes.make_id(title)])
            block = nodes.literal_block(text, text)
            block["language"] = "text"
            result += [heading, block]
        return result


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("quadmpc-cli", CliReference)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
