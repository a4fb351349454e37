"""Bounded inputs: size-limited config reading, depth-limited TOML, safe echoing, bound checks.

Everything a user (or an attacker) hands to quadmpc passes through these checks before any
memory- or recursion-heavy code sees it:

* :func:`read_text_bounded` reads a regular file of at most :data:`MAX_CONFIG_BYTES`,
  refusing devices (``/dev/zero``, ``/dev/urandom``), FIFOs, sockets and folders *without
  reading from them* (the type is checked before opening, and the file is opened
  non-blocking and checked again, so a FIFO swapped in meanwhile cannot hang the read).
* :func:`parse_toml_bounded` refuses brackets nested deeper than :data:`MAX_TOML_DEPTH`, and
  dotted keys or headers with more parts, before :mod:`tomllib` runs (it recurses on the
  former and needs memory quadratic in the latter), and tables nested deeper in the result
  before the caller's code walks them.
* :func:`shown_path` shows a file name in a message: printable and cut to a bounded length
  (with :func:`quadmpc.argcheck.sanitize_name`; :mod:`quadmpc.argcheck` also holds the
  argument checks of the API and the CLI).

Errors about files and configs are :class:`~quadmpc.errors.ConfigError` (a
:class:`ValueError`); argument checks raise :class:`ValueError`, or :class:`TypeError` for a
value of the wrong kind.
"""

from __future__ import annotations

import os
import re
import stat
import tomllib
from typing import Any

from quadmpc.argcheck import MAX_ECHO_CHARS, sanitize_name
from quadmpc.errors import ConfigError

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_TOML_DEPTH",
    "parse_toml_bounded",
    "read_text_bounded",
    "shown_path",
    "table_depth",
    "toml_nesting_depth",
]

MAX_CONFIG_BYTES = 1 << 20
"""Largest config file read, 1 MiB (the built-in scenarios are about 4 KiB)."""

MAX_TOML_DEPTH = 16
"""Deepest nesting of tables and arrays accepted in a TOML document (a scenario needs 3)."""


def shown_path(path: str | os.PathLike[str], max_len: int = MAX_ECHO_CHARS) -> str:
    """A file name as an error message shows it: printable (:func:`sanitize_name`) and at
    most ``max_len`` characters, a longer one cut in its middle (``"/tmp/aaa…aaa/run.json"``)
    so that both where it starts and the file it names stay visible.

    Parameters
    ----------
    path : str or os.PathLike
    max_len : int
        Longest result (≥ 8; default :data:`~quadmpc.argcheck.MAX_ECHO_CHARS`, 120).
    """
    if max_len < 8:
        raise ValueError(f"max_len must be >= 8, got {max_len!r}")
    text = os.fspath(path)
    text = text if isinstance(text, str) else os.fsdecode(text)
    if len(text) > 4 * max_len:  # only the ends can be shown: clean those alone
        text = text[: 2 * max_len] + "\n" + text[-2 * max_len:]
    clean = sanitize_name(text, 1 << 30)
    if len(clean) <= max_len:
        return clean
    tail = (max_len - 1) // 2
    return clean[: max_len - 1 - tail] + "…" + clean[len(clean) - tail:]


# ------------------------------------------------------------------------------ reading
def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def read_text_bounded(path: str | os.PathLike[str], *, limit: int = MAX_CONFIG_BYTES,
                      what: str = "config file") -> str:
    """Read a UTF-8 regular file of at most ``limit`` bytes.

    Parameters
    ----------
    path : str or os.PathLike
        The file (symbolic links are followed; their target is what is checked).
    limit : int
        Largest size accepted [bytes].
    what : str
        What the file is, for messages (``"scenario file"``).

    Returns
    -------
    str
        The text.

    Raises
    ------
    ConfigError
        The file is missing, is not a regular file (folder, FIFO, device, socket), is larger
        than ``limit``, cannot be read, or is not UTF-8.
    """
    shown = shown_path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {shown}: {exc.strerror}") from exc
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{what} {shown} is {_kind(st.st_mode)}; expected a regular file")
    if st.st_size > limit:
        raise ConfigError(f"{what} {shown} is {st.st_size} bytes; the limit is {limit} bytes")
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {shown}: {exc.strerror}") from exc
    with os.fdopen(fd, "rb") as fh:
        st2 = os.fstat(fd)
        if not stat.S_ISREG(st2.st_mode) or (st2.st_ino, st2.st_dev) != (st.st_ino, st.st_dev):
            raise ConfigError(f"{what} {shown} changed while being opened; expected a "
                              "regular file")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ConfigError(f"{what} {shown} is larger than the limit of {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {shown} is not UTF-8 text (byte {exc.start})") from exc


# ---------------------------------------------------------------------------------- TOML
_STRING_START = re.compile(r"\"\"\"|'''|\"|'")


def toml_nesting_depth(text: str) -> int:
    """Upper bound of the nesting a TOML document asks for, from a linear scan of its text.

    The larger of the deepest ``[``/``{`` nesting (a table header ``[[a]]`` counts 2) and the
    most parts of one dotted key or table header (``a.b.c`` counts 3); strings and comments
    are skipped. It never recurses and never builds the tables, so it is safe on any input:
    :mod:`tomllib` recurses on bracket nesting and needs memory quadratic in the parts of a
    dotted key (a 100 000-part key exhausts gigabytes), so both are checked before it runs.
    """
    stack: list[str] = []
    best = 1 if text.strip() else 0
    in_key, parts = True, 1
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if c in "\"'":
            i = _skip_string(text, i)
            continue
        if c == "\n":
            if not stack or stack[-1] == "H":
                stack.clear()
                in_key, parts = True, 1
        elif c == "[":
            stack.append("H" if in_key and (not stack or stack[-1] == "H") else "[")
            if stack[-1] == "[":
                in_key = False
            best = max(best, len(stack))
        elif c == "{":
            stack.append("{")
            in_key, parts = True, 1
            best = max(best, len(stack))
        elif c in "]}":
            if stack:
                stack.pop()
            in_key = False
        elif c == "=":
            in_key = False
        elif c == "," and stack and stack[-1] == "{":
            in_key, parts = True, 1
        elif c == "." and in_key:
            parts += 1
            best = max(best, parts)
        i += 1
    return best


def _skip_string(text: str, i: int) -> int:
    """Index just past the string starting at ``text[i]`` (or at an unterminated line end)."""
    n = len(text)
    m = _STRING_START.match(text, i)
    delim = m.group(0) if m else text[i]
    i += len(delim)
    if delim in ('"""', '"'):  # basic strings: backslash escapes
        while i < n and not text.startswith(delim, i):
            if text[i] == "\n" and delim == '"':
                return i  # unterminated: tomllib will say so
            i += 2 if text[i] == "\\" else 1
        return i + len(delim)
    j = text.find(delim, i)
    if delim == "'":
        k = text.find("\n", i)
        if 0 <= k and (j < 0 or k < j):
            return k
    return n if j < 0 else j + len(delim)


def table_depth(data: Any) -> int:
    """Nesting depth of dicts and lists (a scalar is 0, ``{"a": 1}`` is 1), without recursion."""
    best = 0
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, dict):
            children: Any = node.values()
        elif isinstance(node, list):
            children = node
        else:
            best = max(best, d)
            continue
        best = max(best, d + 1)
        stack.extend((c, d + 1) for c in children)
    return best


def parse_toml_bounded(text: str, *, max_depth: int = MAX_TOML_DEPTH,
                       origin: str = "TOML input") -> dict[str, Any]:
    """Parse TOML, refusing documents nested deeper than ``max_depth``.

    Parameters
    ----------
    text : str
        The document.
    max_depth : int
        Deepest nesting of tables and arrays accepted.
    origin : str
        What the text is, for messages (``"file scenario.toml"``).

    Returns
    -------
    dict
        The parsed document, nested at most ``max_depth`` deep.

    Raises
    ------
    ConfigError
        Invalid TOML, or nesting deeper than ``max_depth``.
    """
    if toml_nesting_depth(text) > max_depth:
        raise ConfigError(f"{origin} nests arrays, tables or dotted keys more than "
                          f"{max_depth} levels deep")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{origin} is not valid TOML: {exc}") from exc
    except RecursionError as exc:  # not reachable past bracket_depth; kept as a backstop
        raise ConfigError(f"{origin} is nested too deeply") from exc
    if table_depth(data) > max_depth:
        raise ConfigError(f"{origin} nests tables more than {max_depth} levels deep "
                          "(through dotted keys or table headers)")
    return data
