"""The documentation: the Sphinx site builds without a warning, every public module has its
API page, and the pages speak to users (no issue numbers, no history, no files outside the
repository)."""

from __future__ import annotations

import importlib
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

import quadmpc

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
API = DOCS / "api"

# words that belong in a development log, not in user documentation; and paths outside
# the repository
FORBIDDEN = re.compile(
    r"issue [0-9]|engineer's|engineers'|design\.md|update history|/work/|shared/paper",
    re.IGNORECASE,
)
# pages whose text still has such words; each is expected to fail the check (strict), so a
# page leaves this set as soon as its text is fixed
NOT_YET_CLEAN: frozenset[str] = frozenset()


def _user_pages() -> list[Path]:
    pages = [ROOT / "README.md", *sorted(DOCS.rglob("*.md")), DOCS / "conf.py",
             *sorted((DOCS / "_ext").glob("*.py"))]
    return [p for p in pages if "_build" not in p.parts]


def _public_modules() -> list[str]:
    """Every importable module of the package without a private part, the CLI's per-command
    modules excepted (they are documented by the command line reference)."""
    names = []
    for info in pkgutil.walk_packages(quadmpc.__path__, prefix="quadmpc."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts) or parts[1] == "commands":
            continue
        names.append(info.name)
    return sorted(names)


@pytest.mark.parametrize(
    "page",
    [pytest.param(p, marks=pytest.mark.xfail(strict=True, reason="text not yet clean"))
     if p.name in NOT_YET_CLEAN and p.parent == DOCS else p for p in _user_pages()],
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_pages_are_written_for_users(page: Path) -> None:
    hits = [f"{page.name}:{i}: {line.strip()}"
            for i, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1)
            if FORBIDDEN.search(line)]
    assert not hits, "\n".join(hits)


def test_the_package_source_is_written_for_users() -> None:
    """Docstrings and comments become the API reference: the same rule as for the pages."""
    hits = []
    for path in sorted((ROOT / "src" / "quadmpc").rglob("*.py")):
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if FORBIDDEN.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_every_public_module_has_an_api_page() -> None:
    pages = {p.stem for p in API.glob("quadmpc*.md")}
    modules = set(_public_modules())
    assert modules - pages == set(), "modules without a page in docs/api/"
    assert pages - modules == set(), "pages in docs/api/ for modules that do not exist"
    for name in modules:
        text = (API / f"{name}.md").read_text(encoding="utf-8")
        assert f".. automodule:: {name}\n" in text, name
    toc = (API / "index.md").read_text(encoding="utf-8")
    listed = set(re.findall(r"^(quadmpc[\w.]*)$", toc, re.MULTILINE))
    assert listed == modules, "docs/api/index.md toctrees must list every module page once"


def test_api_summary_lists_the_top_level_names() -> None:
    text = (API / "index.md").read_text(encoding="utf-8")
    summarised = re.findall(r"^   ~([\w.]+)$", text, re.MULTILINE)
    names = [s.rsplit(".", 1)[1] for s in summarised]
    assert sorted(names) == sorted(n for n in quadmpc.__all__ if n != "__version__")
    for dotted in summarised:  # each entry names the object's real home
        module, name = dotted.rsplit(".", 1)
        assert getattr(importlib.import_module(module), name) is getattr(quadmpc, name)


def test_readme_links_point_at_files_in_the_repository() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [t for t in targets if "://" not in t]
    assert local, "the README links to the docs"
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing


def test_cli_reference_covers_every_subcommand() -> None:
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from quadmpc_cli_reference import cli_help_texts
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    from quadmpc.cli import SUBCOMMANDS

    texts = dict(cli_help_texts())
    assert set(texts) == {"quadmpc", *(f"quadmpc {name.replace('_', '-')}" for name in SUBCOMMANDS)}
    assert "--out" in texts["quadmpc run"]
    assert all(max(map(len, t.splitlines())) <= 92 for t in texts.values())


def test_sphinx_build_has_no_warnings(tmp_path: Path) -> None:
    for module in ("sphinx", "numpydoc", "myst_parser"):
        pytest.importorskip(module, reason="the docs extra is not installed")
    out = tmp_path / "html"
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-j", "1", "-b", "html",
         "-d", str(tmp_path / "doctrees"), str(DOCS), str(out)],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-4000:] + proc.stdout[-2000:]
    for page in ("index.html", "cli.html", "api/index.html", "api/quadmpc.references.html",
                 "tutorials/own-trajectory.html", "tutorials/own-controller.html"):
        assert (out / page).is_file(), page
    reference = "".join((out / f"api/{page}.html").read_text(encoding="utf-8") for page in (
        "quadmpc.references", "quadmpc.references.shapes", "quadmpc.references.function"))
    for name in ("ReferenceSample", "FunctionReference", "FigureEight"):
        assert re.search(rf'id="quadmpc\.references\.(\w+\.)?{name}"', reference), name
    cli = (out / "cli.html").read_text(encoding="utf-8")
    assert "quadmpc montecarlo" in cli and "--out" in cli


def test_docstring_rendering_fixes_still_apply() -> None:
    """docs/conf.py rewrites a few docstrings for rendering; an entry whose text is gone
    from its docstring is dead and should be deleted."""
    import runpy

    saved = list(sys.path)
    try:
        conf = runpy.run_path(str(DOCS / "conf.py"))
    finally:
        sys.path[:] = saved
    for dotted, fixes in conf["_DOCSTRING_FIXES"].items():
        module, name = dotted.rsplit(".", 1)
        doc = getattr(importlib.import_module(module), name).__doc__ or ""
        for old, _new in fixes:
            assert old in doc, f"{dotted}: {old!r} no longer in the docstring; drop the fix"
