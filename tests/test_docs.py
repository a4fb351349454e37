"""The documentation: every face of the package has its API page listing each name it
exports, the pages speak to users (no issue numbers, no history, no files outside the
repository), and a built site (``bash .ci/docs``) has what the pages promise."""

from __future__ import annotations

import importlib
import os
import pkgutil
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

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


@pytest.fixture(scope="module")
def api() -> Iterator[ModuleType]:
    """``docs/_ext/quadmpc_api.py``, the extension that builds the API pages."""
    pytest.importorskip("sphinx", reason="the docs extra is not installed")
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        yield importlib.import_module("quadmpc_api")
    finally:
        sys.path.remove(str(DOCS / "_ext"))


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


def _faces_by_hand() -> set[str]:
    """Every package of quadmpc and every top-level module, ``commands`` and private names
    excepted."""
    names = {"quadmpc"}
    for info in pkgutil.walk_packages(quadmpc.__path__, prefix="quadmpc."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts) or parts[1] == "commands":
            continue
        if info.ispkg or len(parts) == 2:
            names.add(info.name)
    return names


def test_every_face_has_an_api_page(api: ModuleType) -> None:
    faces = _faces_by_hand()
    assert set(api.faces()) == faces
    assert {"quadmpc.vehicles", "quadmpc.control.mpc", "quadmpc.integrations.rotorpy",
            "quadmpc.errors", "quadmpc.cli"} <= faces
    pages = {p.stem for p in API.glob("quadmpc*.md")}
    assert faces - pages == set(), "faces without a page in docs/api/"
    assert pages - faces == set(), "pages in docs/api/ for modules that are not faces"
    for name in faces:
        text = (API / f"{name}.md").read_text(encoding="utf-8")
        assert f"# `{name}`\n" in text and f".. quadmpc-face:: {name}\n" in text, name
    toc = (API / "index.md").read_text(encoding="utf-8")
    listed = re.findall(r"^(quadmpc[\w.]*)$", toc, re.MULTILINE)
    assert sorted(listed) == sorted(faces), "docs/api/index.md must list every face once"


@pytest.mark.parametrize("face", sorted(_faces_by_hand()))
def test_every_exported_name_is_documented_on_its_face(api: ModuleType, face: str) -> None:
    """Each name of the face's ``__all__`` has a row on its page, linked to its full entry:
    on this page, or on the one face that documents the object in full."""
    module = importlib.import_module(face)
    entries = api.entries(face)
    exported = [n for n in getattr(module, "__all__", []) if n != "__version__"]
    assert [e.name for e in entries] == exported
    for entry in entries:
        home_face, _, home_name = entry.target.rpartition(".")
        obj = getattr(module, entry.name)
        assert getattr(importlib.import_module(home_face), home_name) is obj, entry
        assert home_name in importlib.import_module(home_face).__all__, entry
        assert entry.home is (entry.target == f"{face}.{entry.name}"), entry  # not an alias
        if not entry.home:  # documented in full on exactly one page: the home face's
            assert any(e.home and e.name == home_name for e in api.entries(home_face)), entry
    rst = "\n".join(api.face_rst(face))
    assert f".. automodule:: {face}\n" in rst
    for entry in entries:
        assert f"`{entry.name} <{entry.target}>`" in rst, entry
        if entry.home and entry.kind != "data":
            assert f":: {entry.target}\n" in rst, entry
        elif entry.home:
            assert f".. py:data:: {entry.name}\n   :module: {face}\n" in rst, entry


def test_an_object_exported_by_several_faces_is_at_home_where_it_is_defined(
        api: ModuleType) -> None:
    from quadmpc.control.mpc import DecoupledMPC

    assert DecoupledMPC.__module__ == "quadmpc.control.mpc.decoupled"
    homes = {face: {e.name: e.target for e in api.entries(face)}
             for face in ("quadmpc", "quadmpc.control", "quadmpc.control.mpc")}
    assert {h["DecoupledMPC"] for h in homes.values()} == {"quadmpc.control.mpc.DecoupledMPC"}
    assert api.face_path("quadmpc.control.mpc.decoupled.DecoupledMPC.step") == (
        "obj", "quadmpc.control.mpc.DecoupledMPC.step")
    assert api.face_path("quadmpc.vehicles.model") == ("mod", "quadmpc.vehicles")
    assert api.face_path("quadmpc.vehicles") is None  # a face: documented under its name


def test_api_summary_lists_the_top_level_names(api: ModuleType) -> None:
    entries = api.entries("quadmpc")
    assert sorted(e.name for e in entries) == sorted(
        n for n in quadmpc.__all__ if n != "__version__")
    for entry in entries:  # each entry links to the face that documents the object
        module, name = entry.target.rsplit(".", 1)
        assert getattr(importlib.import_module(module), name) is getattr(quadmpc, entry.name)
        assert entry.home is (entry.target == f"quadmpc.{entry.name}")
    assert sum(not e.home for e in entries) > len(entries) // 2, "most live in a subpackage"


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


SITE = os.environ.get("QUADMPC_DOCS_SITE")
"""A site built from this checkout (``bash .ci/docs`` builds one and runs the tests below on
it); the tests that read it skip without one."""
needs_site = pytest.mark.skipif(not SITE, reason="needs QUADMPC_DOCS_SITE=DIR, a built site "
                                "(bash .ci/docs builds it and runs these tests)")


@needs_site
def test_built_site_has_its_pages() -> None:
    out = Path(SITE or "")
    for page in ("index.html", "cli.html", "api/index.html", "api/quadmpc.html",
                 "tutorials/own-trajectory.html", "tutorials/own-controller.html"):
        assert (out / page).is_file(), page
    cli = (out / "cli.html").read_text(encoding="utf-8")
    assert "quadmpc montecarlo" in cli and "--out" in cli
    assert not list((out / "api").glob("quadmpc.vehicles.model*.html")), "no module pages"


@needs_site
def test_built_site_documents_every_exported_name(api: ModuleType) -> None:
    for face in sorted(_faces_by_hand()):
        text = (Path(SITE or "") / "api" / f"{face}.html").read_text(encoding="utf-8")
        assert f'id="module-{face}"' in text, face
        for entry in api.entries(face):
            home_face = entry.target.rpartition(".")[0]
            page = "" if home_face == face else f"{home_face}.html"
            assert f'href="{page}#{entry.target}"' in text, (face, entry)
            if entry.home:
                assert f'id="{entry.target}"' in text, (face, entry)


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
