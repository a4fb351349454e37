"""The API reference: one page per package face, built from the face's ``__all__``.

A *face* is a package of ``quadmpc`` (the ``commands`` package excepted: the command line
reference documents it) or one of its top-level modules. ``.. quadmpc-face:: MODULE`` renders
the face's docstring, a table of every name in its ``__all__`` with a one-line summary, and
then the full entry of each name whose *home* is this face. An object exported by several
faces has one home: the face whose path is the longest prefix of the module that defines it
(``quadmpc.control.mpc`` for ``DecoupledMPC``, which ``quadmpc.control`` and ``quadmpc``
re-export); the other faces' tables link there. Data (constants, type aliases) is documented
on every face that exports it, with the ``#:`` comment or docstring of its definition.

Cross-references that name a module or an object by its implementation path
(``:class:`~quadmpc.vehicles.model.Quadrotor```, ``:mod:`quadmpc.plots.paper.states```) are
resolved to the face that documents it, so docstrings may name either path.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import sys
from dataclasses import dataclass
from functools import cache
from types import ModuleType
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective
from sphinx.util.parsing import nested_parse_to_nodes

PACKAGE = "quadmpc"
EXCLUDED = ("quadmpc.commands",)
VALUE_CHARS = 70
MOCKED: list[str] = []
"""Optional dependencies to mock while importing (``autodoc_mock_imports``, set by Sphinx)."""


def _import(name: str) -> ModuleType:
    if name in sys.modules:
        return sys.modules[name]
    from sphinx.ext.autodoc.mock import mock

    with mock(MOCKED):
        return importlib.import_module(name)


@dataclass(frozen=True)
class Entry:
    """One exported name of a face.

    Attributes
    ----------
    name : str
        The name in the face's ``__all__``.
    kind : str
        ``"class"``, ``"exception"``, ``"function"`` or ``"data"``.
    target : str
        The dotted path of the object's full entry (``face.name`` where it is at home).
    home : bool
        Whether the full entry is on this face's page.
    """

    name: str
    kind: str
    target: str
    home: bool


def _excluded(name: str) -> bool:
    return any(name == e or name.startswith(e + ".") for e in EXCLUDED) or any(
        part.startswith("_") for part in name.split("."))


@cache
def faces() -> tuple[str, ...]:
    """Every face: the top-level package, its packages and its top-level modules, sorted."""
    from sphinx.ext.autodoc.mock import mock

    package = _import(PACKAGE)
    out = [PACKAGE]
    with mock(MOCKED):
        found = list(pkgutil.walk_packages(package.__path__, prefix=PACKAGE + "."))
    for info in found:
        if _excluded(info.name):
            continue
        if info.ispkg or info.name.count(".") == 1:
            out.append(info.name)
    return tuple(sorted(out))


def exported(face: str) -> list[str] | None:
    """The face's ``__all__`` without dunder names, or ``None`` where it has none."""
    names = getattr(_import(face), "__all__", None)
    if names is None:
        return None
    return [n for n in names if not (n.startswith("__") and n.endswith("__"))]


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isroutine(obj):
        return "function"
    return "data"


def _defining_module(obj: Any) -> str:
    return getattr(obj, "__module__", None) or ""


@cache
def _homes() -> dict[int, str]:
    """``id(object) -> face.name`` for every class and function a face exports (the
    top-level package is the home only of what no other face exports)."""
    candidates: dict[int, list[tuple[str, str]]] = {}
    keep: list[Any] = []  # the objects stay alive while their ids are keys
    for face in faces():
        module = _import(face)
        for name in exported(face) or []:
            obj = getattr(module, name)
            if _kind(obj) == "data":
                continue
            keep.append(obj)
            candidates.setdefault(id(obj), []).append((face, name))
    homes = {}
    for key, options in candidates.items():
        obj = next(o for o in keep if id(o) == key)
        defined = _defining_module(obj)

        def rank(option: tuple[str, str], defined: str = defined, obj: Any = obj) -> tuple:
            face, name = option
            prefix = defined == face or defined.startswith(face + ".")
            return (face == PACKAGE, not prefix, -len(face) if prefix else 0,
                    name != getattr(obj, "__name__", name), face, name)

        face, name = min(options, key=rank)
        homes[key] = f"{face}.{name}"
    return homes


def entries(face: str) -> list[Entry]:
    """The entries of a face's page, in ``__all__`` order (empty without ``__all__``)."""
    module = _import(face)
    out = []
    for name in exported(face) or []:
        obj = getattr(module, name)
        kind = _kind(obj)
        target = f"{face}.{name}" if kind == "data" else _homes().get(id(obj), "")
        if not target:
            raise LookupError(f"{face}.{name} is exported by no face below {PACKAGE}")
        out.append(Entry(name, kind, target, target == f"{face}.{name}"))
    return out


def _data_doc(face: str, name: str, obj: Any) -> list[str]:
    """The ``#:`` comment or docstring of the assignment that defines ``face.name``."""
    from sphinx.pycode import ModuleAnalyzer

    below = sorted(m for m in list(sys.modules) if m.startswith(PACKAGE + ".") and m != face)
    modules = [face, *below]
    for modname in modules:
        module = sys.modules.get(modname)
        if module is None or getattr(module, name, _MISSING) is not obj:
            continue
        try:
            docs = ModuleAnalyzer.for_module(modname).find_attr_docs()
        except Exception:  # no source to read: try the next module
            continue
        if ("", name) in docs:
            return [line for line in docs[("", name)] if line is not None]
    return []


_MISSING = object()


def _summary(lines: list[str]) -> str:
    """The first sentence of a docstring's first paragraph, on one line."""
    first: list[str] = []
    for line in lines:
        if not line.strip():
            if first:
                break
            continue
        first.append(line.strip())
    text = " ".join(first)
    for match in _SENTENCE_END.finditer(text):
        word = text[:match.start()].rsplit(" ", 1)[-1]
        if word.rstrip(".").lower() not in _ABBREVIATIONS:
            return text[:match.start() + 1]
    return text


_SENTENCE_END = re.compile(r"\.(?= [A-Z(])")
_ABBREVIATIONS = frozenset({"eq", "eqs", "fig", "figs", "e.g", "i.e", "cf", "vs", "no", "ref"})


def _obj_summary(entry: Entry, face: str, obj: Any) -> str:
    if entry.kind == "data":
        return _summary(_data_doc(face, entry.name, obj))
    return _summary((inspect.getdoc(obj) or "").splitlines())


ROLES = {"class": "py:class", "exception": "py:exc", "function": "py:func", "data": "py:data"}
AUTO = {"class": "autoclass", "exception": "autoexception", "function": "autofunction"}


def face_rst(face: str) -> list[str]:
    """The reStructuredText of a face's page."""
    module = _import(face)
    names = exported(face)
    if names is None:  # a module without __all__: what it defines
        return [f".. automodule:: {face}", "   :members:", ""]
    lines = [f".. automodule:: {face}", ""]
    items = entries(face)
    if not items:
        return lines
    lines += [".. list-table::", "   :widths: 30 70", ""]
    for entry in items:
        obj = getattr(module, entry.name)
        summary = _obj_summary(entry, face, obj).replace("\n", " ")
        if not entry.home:
            summary = summary or f"See {entry.target}."
        lines += [f"   * - :{ROLES[entry.kind]}:`{entry.name} <{entry.target}>`",
                  f"     - {summary}"]
    lines.append("")
    for entry in items:
        if not entry.home:
            continue
        obj = getattr(module, entry.name)
        if entry.kind == "data":
            lines += [f".. py:data:: {entry.name}", f"   :module: {face}"]
            value = repr(obj)
            if len(value) <= VALUE_CHARS and "\n" not in value:
                lines.append(f"   :value: {value}")
            lines.append("")
            lines += ["   " + line if line else "" for line in _data_doc(face, entry.name, obj)]
        else:
            lines += [f".. {AUTO[entry.kind]}:: {entry.target}"]
            if entry.kind != "function":
                lines.append("   :members:")
        lines.append("")
    return lines


class Face(SphinxDirective):
    """``.. quadmpc-face:: MODULE``: a face's docstring, its names and their entries."""

    required_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        face = self.arguments[0]
        text = StringList(face_rst(face), source=f"<quadmpc-face {face}>")
        return list(nested_parse_to_nodes(self.state, text, allow_section_headings=False))


def _module_face(dotted: str) -> str | None:
    """The face documenting module ``dotted``: itself, or the nearest enclosing face."""
    if dotted not in sys.modules:
        try:
            _import(dotted)
        except Exception:  # not a module
            return None
    parts = dotted.split(".")
    while parts:
        name = ".".join(parts)
        if name in faces():
            return name
        parts.pop()
    return None


def _data_home(modname: str, name: str, obj: Any) -> str | None:
    """``face.name`` of a face exporting the very object ``modname.name`` (the face nearest
    to ``modname`` first), or ``None``."""
    found = [face for face in faces()
             if name in (exported(face) or []) and getattr(_import(face), name) is obj]
    if not found:
        return None
    best = max(found, key=lambda f: (modname == f or modname.startswith(f + "."), len(f)))
    return f"{best}.{name}"


def face_path(dotted: str) -> tuple[str, str] | None:
    """``(role, path)`` of the face entry for a module or object named by any dotted path
    below the package (``quadmpc.vehicles.model.Quadrotor.hover_state`` ->
    ``("obj", "quadmpc.vehicles.Quadrotor.hover_state")``, ``quadmpc.vehicles.model`` ->
    ``("mod", "quadmpc.vehicles")``), or ``None`` (a face's own path, or nothing a face
    exports)."""
    if not dotted.startswith(PACKAGE + ".") and dotted != PACKAGE:
        return None
    face = _module_face(dotted)
    if face is not None:
        return None if face == dotted else ("mod", face)
    parts = dotted.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        modname = ".".join(parts[:cut])
        try:
            obj: ModuleType | Any = _import(modname)
        except Exception:  # not a module: try a shorter prefix
            continue
        rest = parts[cut:]
        try:
            top = getattr(obj, rest[0])
        except AttributeError:
            return None
        home = _homes().get(id(top)) or _data_home(modname, rest[0], top)
        if home is None:
            return None
        return "obj", ".".join([home, *rest[1:]])
    return None


def _resolve_by_face(app: Sphinx, env: Any, node: nodes.Element,
                     contnode: nodes.Element) -> nodes.Element | None:
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    candidates = [target]
    if node.get("refspecific") or not target.startswith(PACKAGE):
        for context in (node.get("py:class"), node.get("py:module")):
            if context:
                candidates.append(f"{context}.{target.lstrip('.')}")
    domain = env.domains["py"] if hasattr(env, "domains") else env.get_domain("py")
    for dotted in candidates:
        found = face_path(dotted.lstrip("."))
        if found is None:
            continue
        role, path = found
        reftype = "mod" if role == "mod" else node["reftype"]
        resolved = domain.resolve_xref(env, node["refdoc"], app.builder, reftype, path,
                                       node, contnode)
        if resolved is not None:
            return resolved
    return None


def _config_inited(app: Sphinx, config: Any) -> None:
    MOCKED[:] = list(config.autodoc_mock_imports)


def setup(app: Sphinx) -> dict[str, Any]:
    app.connect("config-inited", _config_inited)
    app.add_directive("quadmpc-face", Face)
    app.connect("missing-reference", _resolve_by_face)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
