"""The tutorials run: every ```python block of a tutorial page, in order, in one namespace.

A page's blocks build on each other (like cells of a notebook), so they run top to bottom
in a fresh namespace per page, in a temporary working directory, with a non-interactive
Matplotlib backend. A failing block is reported with its page, its position on the page and
its first line number there.
"""

from __future__ import annotations

import re
import sys
import types
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.md"))
# pages outside docs/tutorials/ whose python blocks run too: the README's example,
# "your own vehicle" (it lives next to the parameter pages) and the robustness examples
OTHER_TUTORIAL_PAGES = [DOCS.parent / "README.md", DOCS / "vehicles.md", DOCS / "robustness.md"]

FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def python_blocks(text: str) -> list[tuple[int, str]]:
    """``[(first line number, code)]`` of every fenced ```python block in a Markdown text."""
    return [(text.count("\n", 0, m.start(1)) + 1, m.group(1)) for m in FENCE.finditer(text)]


def test_block_extraction_finds_fenced_python_only() -> None:
    text = "intro\n```python\na = 1\n```\n```text\nnot python\n```\n\n```python\nb = a + 1\n```\n"
    blocks = python_blocks(text)
    assert blocks == [(3, "a = 1\n"), (10, "b = a + 1\n")]


def test_the_tutorials_exist() -> None:
    names = {p.name for p in TUTORIALS}
    assert {"own-trajectory.md", "own-controller.md"} <= names


def _run_page(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    import matplotlib

    matplotlib.use("Agg")
    blocks = python_blocks(page.read_text(encoding="utf-8"))
    monkeypatch.chdir(tmp_path)
    # a real module, as for a script: dataclasses and pickling look classes up by module
    module = types.ModuleType(f"tutorial_{page.stem.replace('-', '_')}")
    monkeypatch.setitem(sys.modules, module.__name__, module)
    for i, (line, code) in enumerate(blocks, start=1):
        # dont_inherit: the page's code must not see this file's ``from __future__`` imports
        compiled = compile(code, f"{page.relative_to(DOCS.parent)} (block {i}, line {line})",
                           "exec", dont_inherit=True)
        exec(compiled, module.__dict__)  # running the documentation is the point
    return len(blocks)


@pytest.mark.parametrize("page", TUTORIALS, ids=lambda p: p.name)
def test_tutorial_runs(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before = sorted(p.name for p in DOCS.iterdir())
    n = _run_page(page, tmp_path, monkeypatch)
    assert n >= 3, f"{page.name} should teach by running code, found {n} python blocks"
    assert sorted(p.name for p in DOCS.iterdir()) == before, "a tutorial wrote into docs/"


@pytest.mark.parametrize("page", OTHER_TUTORIAL_PAGES, ids=lambda p: p.name)
def test_other_tutorial_pages_run(page: Path, tmp_path: Path,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    if not page.exists() or not python_blocks(page.read_text(encoding="utf-8")):
        pytest.skip(f"{page.name} has no python blocks")
    _run_page(page, tmp_path, monkeypatch)
