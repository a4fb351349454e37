"""Sphinx configuration: the API reference (autodoc + numpydoc) and the prose pages (MyST).

Build with ``sphinx-build -W -b html docs build/docs`` (needs only the ``docs`` extra: the
optional dependencies of the other extras are mocked where they are not installed).
Nothing here reaches the network.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(HERE.parent / "src"))  # document the checkout, installed or not

project = "quadmpc"
author = "quadmpc developers"
copyright = "quadmpc developers, MIT licence"

import quadmpc  # noqa: E402

release = quadmpc.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "quadmpc_cli_reference",
    "quadmpc_api",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "robustness/*.json"]
templates_path: list[str] = []

# MyST: GitHub-style Markdown as the prose pages are written (tables, $math$, anchors)
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# autodoc / numpydoc: one page per face (docs/_ext/quadmpc_api.py), each object in full once,
# members in source order, types from the numpydoc docstrings (not the annotations);
# numpydoc's style validation is a job for linters
autodoc_default_options = {"member-order": "bysource"}
autodoc_typehints = "none"
autodoc_preserve_defaults = True
autosummary_generate = False
# the optional dependencies of the other extras (rotorpy, dask, plotly, bench): the docs extra
# alone builds the site; a package that is installed is imported as it is
_OPTIONAL = ("rotorpy", "dask", "distributed", "plotly", "cvxpy", "clarabel", "osqp", "casadi",
             "proxsuite", "do_mpc")
autodoc_mock_imports = [name for name in _OPTIONAL if importlib.util.find_spec(name) is None]
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path: list[str] = []
html_title = f"quadmpc {release}"
html_show_sourcelink = False


# Two docstrings whose plain-text notation docutils reads as markup: a literal block opened
# in the one-line summary (numpydoc keeps the summary apart from the block) and ``|x|`` read
# as a substitution. Rewritten here for rendering only; the source text is unchanged.
_DOCSTRING_FIXES: dict[str, tuple[tuple[str, str], ...]] = {
    "quadmpc.benchmarking.problems.QPSpec": (
        ("as a user of a modelling tool would write it::",
         "as a user of a modelling tool would write it.\n\n::"),
    ),
    "quadmpc.pid_gains.PIDSettings": (("(|KI ∫e| ≤ limit)", "(``|KI ∫e| ≤ limit``)"),),
}


def _fix_docstring(app: object, what: str, name: str, obj: object, options: object,
                   lines: list[str]) -> None:
    fixes = _DOCSTRING_FIXES.get(
        f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}")
    if not fixes:
        return
    text = "\n".join(lines)
    for old, new in fixes:
        text = text.replace(old, new)
    lines[:] = text.split("\n")


def _skip_type_aliases(app: object, what: str, name: str, obj: object, skip: bool,
                       options: object) -> bool | None:
    """Module-level type aliases such as ``Part = tuple[...]`` are annotations, not API."""
    import types

    if isinstance(obj, (types.GenericAlias, types.UnionType)):
        return True
    return None


def setup(app: object) -> None:
    app.connect("autodoc-skip-member", _skip_type_aliases)  # type: ignore[attr-defined]
    app.connect("autodoc-process-docstring", _fix_docstring, priority=400)  # type: ignore[attr-defined]
