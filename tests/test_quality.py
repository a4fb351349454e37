"""Static quality gates: ``ruff check src tests``, ``mypy`` (configured in pyproject), and the
package's import graph: no cycles, no private names imported across modules, no
configuration reading inside ``control/``, no re-exports outside the package faces, and the
faces themselves (complete, small at the top, lazy)."""

from __future__ import annotations

import ast
import importlib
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


# The data flow, lowest layer first: a module may import from its own layer and those below,
# never from a layer above (the loose top-level modules are named by their module name).
LAYERS: tuple[frozenset[str], ...] = (
    frozenset({"argcheck", "errors", "pid_gains", "_moved"}),
    frozenset({"vehicles", "runtime", "defaults"}),
    frozenset({"constraints", "linear", "world", "references"}),
    frozenset({"sets"}),
    frozenset({"control"}),
    frozenset({"sim"}),
    frozenset({"analysis", "plots", "integrations"}),
    frozenset({"config"}),
    frozenset({"experiments", "benchmarking"}),
    frozenset({"commands", "cli", "__main__", ""}),
)
# known upward imports still to be removed: (importer's layer name, imported layer name)
UPWARD_ALLOWED: frozenset[tuple[str, str]] = frozenset({("vehicles", "linear")})


def _layer(module: str) -> tuple[str, int]:
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else ""
    for i, names in enumerate(LAYERS):
        if top in names:
            return top, i
    raise AssertionError(f"{module}: its top-level name {top!r} is in no layer of LAYERS")


def test_data_flows_one_way() -> None:
    bad = []
    for src, dst, _name, line in _imports(_modules()):
        (s_top, s_layer), (d_top, d_layer) = _layer(src), _layer(dst)
        if d_layer > s_layer and (s_top, d_top) not in UPWARD_ALLOWED:
            bad.append(f"{src}:{line} imports {dst} (layer {d_top!r} is above {s_top!r})")
    assert not bad, "imports against the data flow:\n" + "\n".join(bad)


def test_the_layer_check_sees_an_upward_import() -> None:
    assert _layer("quadmpc.control.mpc.decoupled")[1] < _layer("quadmpc.sim.loop")[1]
    assert _layer("quadmpc")[0] == "" and _layer("quadmpc.cli")[0] == "cli"


# ------------------------------------------------------------------ faces and re-exports
def _bound_by_import(tree: ast.Module) -> dict[str, int]:
    """Names a module binds with a module-level import (``if``/``try`` blocks included) →
    line."""
    out: dict[str, int] = {}
    for node in tree.body:
        for sub in ast.walk(node) if isinstance(node, (ast.If, ast.Try)) else [node]:
            if isinstance(sub, ast.Import | ast.ImportFrom):
                for a in sub.names:
                    out[(a.asname or a.name).split(".")[0]] = sub.lineno
    return out


def _all_names(tree: ast.Module) -> list[str]:
    for node in tree.body:
        targets = (node.targets if isinstance(node, ast.Assign)
                   else [node.target] if isinstance(node, ast.AnnAssign) else [])
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            assert isinstance(node.value, ast.List | ast.Tuple), "__all__ must be a literal"
            return [e.value for e in node.value.elts if isinstance(e, ast.Constant)]
    return []


def re_exports(source: str) -> list[str]:
    """Names listed in ``__all__`` that the module imports from elsewhere."""
    tree = ast.parse(source)
    bound = _bound_by_import(tree)
    return [n for n in _all_names(tree) if n in bound]


def test_re_export_finder_sees_one() -> None:
    src = ("from typing import TYPE_CHECKING\nfrom a import b, c as d\nif TYPE_CHECKING:\n"
           "    from e import f\ng = 1\n__all__ = ['b', 'd', 'f', 'g']\n")
    assert re_exports(src) == ["b", "d", "f"]
    assert re_exports("from a import b\n__all__ = ['c']\nc = b\n") == []


def test_no_module_re_exports_a_name_it_imports() -> None:
    """Only package ``__init__`` files (the faces) re-export; every other module lists in
    ``__all__`` only what it defines."""
    bad = [f"{path.relative_to(ROOT)}: {names}" for path in sorted(PKG.rglob("*.py"))
           if path.name != "__init__.py" and (names := re_exports(path.read_text()))]
    assert not bad, "modules that re-export imported names:\n" + "\n".join(bad)


def test_names_are_imported_from_the_module_that_defines_them() -> None:
    """``from quadmpc.a.b import name`` (a module, not a package face) names the module that
    defines ``name``, not one that merely imports it."""
    mods = _modules()
    imported = {m: _bound_by_import(ast.parse(p.read_text())) for m, p in mods.items()}
    bad = []
    for src, dst, name, line in _imports(mods):
        if not name or dst not in mods or mods[dst].name == "__init__.py":
            continue
        if name in imported[dst]:
            bad.append(f"{mods[src].relative_to(ROOT)}:{line} imports {name} from {dst}, "
                       "which imports it from elsewhere")
    assert not bad, "\n".join(bad)


FACES = sorted(p for p in PKG.rglob("__init__.py") if p.parent != PKG)


@pytest.mark.parametrize("path", FACES, ids=lambda p: str(p.parent.relative_to(PKG)))
def test_every_face_name_exists_and_shadows_no_submodule(path: Path) -> None:
    """Each subpackage's ``__all__`` is importable, unique, and never a submodule's name (a
    function called like its module would hide the module from ``import a.b as c``)."""
    package = _module_name(path)
    if package.startswith("quadmpc.integrations.rotorpy"):
        pytest.importorskip("rotorpy", reason="the rotorpy extra is not installed")
    module = importlib.import_module(package)
    names = list(getattr(module, "__all__", []))
    assert len(names) == len(set(names)), package
    assert [n for n in names if not hasattr(module, n)] == [], package
    submodules = {p.stem for p in path.parent.glob("*.py")} | {
        p.parent.name for p in path.parent.glob("*/__init__.py")}
    assert set(names) & submodules == set(), package


def test_top_level_face_is_small_lazy_and_written_once() -> None:
    import quadmpc as q

    assert len(q.__all__) <= 80 and q.__all__[-1] == "__version__"
    assert not {"Any", "TYPE_CHECKING", "annotations", "importlib", "typing"} & set(dir(q))
    assert set(q.__all__) <= set(dir(q))
    assert {"simulate", "SimResult", "Plant", "World", "Stop", "QuadrotorParams",
            "DecoupledMPC", "CoupledMPC", "OffsetFreeMPC", "LQRController", "CascadedPID",
            "Hover", "Circle", "Helix", "linearize", "subsystems", "terminal_set",
            "Wind"} <= set(q.__all__)
    assert q.vehicles.get("crazyflie2").m > 0  # subpackages are attributes
    for name in q._SUBMODULES:
        assert getattr(q, name).__name__ == f"quadmpc.{name}"
    for face, names in q._FACES.items():  # every name is its face's own object
        sub = importlib.import_module(f"quadmpc.{face}")
        assert all(getattr(q, n) is getattr(sub, n) for n in names), face
        assert set(names) <= set(sub.__all__), face
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        q.nope  # noqa: B018
    # the block for type checkers imports exactly the name map and the subpackages
    tree = ast.parse((PKG / "__init__.py").read_text())
    block = [n for n in tree.body if isinstance(n, ast.If)]
    assert len(block) == 1
    seen: dict[str, str] = {}
    for node in ast.walk(block[0]):
        if isinstance(node, ast.ImportFrom):
            for a in node.names:
                assert a.asname == a.name  # an explicit re-export for type checkers
                seen[a.name] = node.module or ""
    expected = {n: f"quadmpc.{face}" for face, names in q._FACES.items() for n in names}
    expected.update(dict.fromkeys(q._SUBMODULES, "quadmpc"))
    assert seen == expected


def test_import_quadmpc_loads_no_scientific_stack() -> None:
    code = ("import sys, quadmpc; heavy = [m for m in ('numpy', 'scipy', 'matplotlib') "
            "if m in sys.modules]; print(heavy)")
    env = dict(os.environ, PYTHONPATH=str(PKG.parent))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=120, check=True).stdout
    assert out.strip() == "[]"


def test_a_moved_module_path_names_its_new_home() -> None:
    import importlib

    import pytest

    from quadmpc._moved import MOVED

    for old, new in MOVED.items():
        with pytest.raises(ModuleNotFoundError, match=f"{old} moved: import its names from {new}"):
            importlib.import_module(old)
        importlib.import_module(new)  # the new home exists
