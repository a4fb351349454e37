"""Static quality gates: ``ruff check src tests``, ``mypy`` (configured in pyproject), and the
package's import graph: no cycles, no private names imported across modules, no
configuration reading inside ``control/``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from patience import patience

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    # use the current interpreter's environment (the tools come with the test extra)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True,
                          text=True, env=env, timeout=patience(600))


@pytest.mark.skipif(not (ROOT / "pyproject.toml").exists(), reason="needs the source tree")
def test_ruff_is_clean() -> None:
    proc = _run("ruff", "check", "src", "tests")
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.skipif(not (ROOT / "pyproject.toml").exists(), reason="needs the source tree")
def test_mypy_is_clean() -> None:
    proc = _run("mypy")
    assert proc.returncode == 0, proc.stdout + proc.stderr


# ------------------------------------------------------------------ import graph of the package
PKG = ROOT / "src" / "quadmpc"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _resolve(mod: str, is_pkg: bool, level: int, target: str | None) -> str:
    """Absolute name of ``from <level dots><target> import ...`` inside ``mod``."""
    if level == 0:
        return target or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join([*base, target] if target else base)


def _imports(mods: dict[str, Path]) -> list[tuple[str, str, str, int]]:
    """Every import inside the package (module level and inside functions):
    ``(importer, imported module, imported name or "", line)``."""
    import ast

    out = []
    for mod, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                out.extend((mod, a.name, "", node.lineno) for a in node.names
                           if a.name.split(".")[0] == "quadmpc")
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(mod, is_pkg, node.level, node.module)
                if target.split(".")[0] != "quadmpc":
                    continue
                for a in node.names:
                    sub = f"{target}.{a.name}"
                    if sub in mods:  # "from . import module"
                        out.append((mod, sub, "", node.lineno))
                    else:
                        out.append((mod, target, a.name, node.lineno))
    return out


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return comps


def import_graph() -> dict[str, set[str]]:
    """Module → the package modules it imports explicitly (function-level imports
    included; the implicit import of a submodule's parent packages is not an edge)."""
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for src, dst, _name, _line in _imports(mods):
        if dst in mods and dst != src:
            edges[src].add(dst)
    return edges


def test_import_graph_finder_sees_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    assert _resolve("quadmpc.control.mpc", False, 2, "config") == "quadmpc.config"
    assert _resolve("quadmpc.config", True, 1, "reader") == "quadmpc.config.reader"


def test_no_import_cycle_inside_the_package() -> None:
    cycles = _cycles(import_graph())
    assert not cycles, "import cycles (function-level imports included): " + "; ".join(
        " <-> ".join(c) for c in cycles)


def test_no_private_name_is_imported_across_modules() -> None:
    mods = _modules()
    bad = []
    for src, dst, name, line in _imports(mods):
        private = name.startswith("_") and not (name.startswith("__")
                                                and name.endswith("__"))
        if private and dst != src:
            bad.append(f"{mods[src].relative_to(ROOT)}:{line} imports {name} from {dst}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_control_does_not_read_configuration() -> None:
    bad = [f"{src} imports {dst}" for src, dst, _n, _l in _imports(_modules())
           if src.startswith("quadmpc.control") and (dst.startswith("quadmpc.config")
)]
    assert not bad, bad
