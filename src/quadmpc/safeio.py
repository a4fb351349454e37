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
* :func:`truncate` shortens any value for an error message; :func:`sanitize_name` makes a
  user-supplied name safe to print (no ANSI escapes, control or bidirectional characters).
* :func:`bounded_int`, :func:`bounded_float` and :func:`real_array` check API and CLI
  arguments and raise errors that name the argument.

Errors about files and configs are :class:`~quadmpc.errors.ConfigError` (a
:class:`ValueError`); argument checks raise :class:`ValueError`, or :class:`TypeError` for a
value of the wrong kind.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import reprlib
import stat
import tomllib
import unicodedata
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_ECHO_CHARS",
    "MAX_NAME_CHARS",
    "MAX_TOML_DEPTH",
    "bounded_float",
    "bounded_int",
    "parse_toml_bounded",
    "read_text_bounded",
    "real_array",
    "sanitize_name",
    "table_depth",
    "toml_nesting_depth",
    "truncate",
]

MAX_CONFIG_BYTES = 1 << 20
"""Largest config file read, 1 MiB (the built-in scenarios are about 4 KiB)."""

MAX_TOML_DEPTH = 16
"""Deepest nesting of tables and arrays accepted in a TOML document (a scenario needs 3)."""

MAX_ECHO_CHARS = 120
"""Default length of a value echoed in an error message."""

MAX_NAME_CHARS = 200
"""Default length of a sanitized name."""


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
    shown = sanitize_name(os.fspath(path))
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


# --------------------------------------------------------------------------- echoing names
_ANSI = re.compile(r"""
    \x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?     # OSC ... BEL or ST
  | \x1b[P^_X][^\x1b]*(?:\x1b\\)?          # DCS, PM, APC, SOS ... ST
  | \x1b\[[0-?]*[ -/]*[@-~]?               # CSI
  | \x9b[0-?]*[ -/]*[@-~]?                 # 8-bit CSI
  | \x1b[ -/]*[0-~]?                       # other escapes (two or three characters)
""", re.VERBOSE)


def sanitize_name(s: object, max_len: int = MAX_NAME_CHARS) -> str:
    """A printable, single-line form of a user-supplied name.

    ANSI escape sequences are removed; newlines and tabs become spaces; other control,
    format (bidirectional overrides, zero-width) and surrogate characters become ``?``;
    the result is cut to ``max_len`` characters (ending in ``…`` when cut).

    Parameters
    ----------
    s : object
        The name (``str()`` is applied to non-strings).
    max_len : int
        Longest result (≥ 1).
    """
    if max_len < 1:
        raise ValueError(f"max_len must be >= 1, got {max_len!r}")
    text = s if isinstance(s, str) else str(s)
    text = _ANSI.sub("", text[: 4 * max_len + 64])
    out = []
    for ch in text:
        if ch in "\n\r\t\v\f":
            out.append(" ")
        elif unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"):
            out.append("?")
        else:
            out.append(ch)
    clean = "".join(out)
    return clean if len(clean) <= max_len else clean[: max_len - 1] + "…"


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = MAX_ECHO_CHARS
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8
_REPR.maxlevel = 3


def truncate(value: object, n: int = MAX_ECHO_CHARS) -> str:
    """A printable ``repr`` of ``value`` of at most ``n`` characters, for error messages.

    Long strings and containers are shortened before their ``repr`` is built, so echoing a
    multi-megabyte input costs little; the result is sanitized (:func:`sanitize_name`).

    Parameters
    ----------
    value : object
    n : int
        Longest result (≥ 8).
    """
    if n < 8:
        raise ValueError(f"n must be >= 8, got {n!r}")
    try:
        if isinstance(value, str):
            text = repr(value[: n + 1])
            if len(value) > n + 1:
                text = text[:-1] + "…" + text[-1]
        elif isinstance(value, (bytes, bytearray)):
            text = repr(bytes(value[: n + 1]))
        elif isinstance(value, np.ndarray):
            text = np.array2string(value.ravel()[:8], threshold=8, precision=6) + \
                (f" (shape {value.shape})" if value.size > 8 or value.ndim != 1 else "")
        else:
            text = _REPR.repr(value)
    except Exception:  # a hostile __repr__
        text = f"<{type(value).__name__} object>"
    text = sanitize_name(text, max_len=len(text) + 1)
    return text if len(text) <= n else text[: n - 1] + "…"


# ------------------------------------------------------------------------------ bounds
def _range(lo: float | None, hi: float | None, lo_open: bool = False,
           hi_open: bool = False) -> str:
    left = "(" if lo_open else "["
    right = ")" if hi_open else "]"
    return f"in {left}{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}{right}"


def bounded_int(name: str, value: object, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an ``int`` in ``[lo, hi]``.

    Integers (numpy's too) and integral finite floats (``20.0``) are accepted; booleans,
    strings, non-integral and non-finite numbers are not.

    Raises
    ------
    TypeError
        ``value`` is not a real number (or is a boolean).
    ValueError
        It is not integral or lies outside ``[lo, hi]``; the message names ``name``.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be an integer {_range(lo, hi)}, got {truncate(value)}")
    if isinstance(value, numbers.Integral):
        i = int(value)
    else:
        f = float(value)
        if not (math.isfinite(f) and f.is_integer()):
            raise ValueError(f"{name} must be an integer {_range(lo, hi)}, got "
                             f"{truncate(value)}")
        i = int(f)
    if (lo is not None and i < lo) or (hi is not None and i > hi):
        raise ValueError(f"{name} must be an integer {_range(lo, hi)}, got {truncate(value)}")
    return i


def bounded_float(name: str, value: object, lo: float | None = None, hi: float | None = None,
                  *, lo_open: bool = False, hi_open: bool = False) -> float:
    """``value`` as a finite ``float`` in the interval from ``lo`` to ``hi``.

    Parameters
    ----------
    name : str
        The argument's name, used in messages (``"--duration"``, ``"mass_scale"``).
    value : object
        Any real number (not a boolean, string or complex).
    lo, hi : float, optional
        Bounds (``None``: unbounded on that side; the value must be finite regardless).
    lo_open, hi_open : bool
        Exclude the bound itself.

    Raises
    ------
    TypeError
        ``value`` is not a real number.
    ValueError
        It is NaN, infinite or outside the interval; the message names ``name``.
    """
    rng = _range(lo, hi, lo_open, hi_open)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number {rng}, got {truncate(value)}")
    f = float(value)
    bad = (not math.isfinite(f)
           or (lo is not None and (f <= lo if lo_open else f < lo))
           or (hi is not None and (f >= hi if hi_open else f > hi)))
    if bad:
        raise ValueError(f"{name} must be a finite number {rng}, got {truncate(value)}")
    return f


def real_array(name: str, value: object, shape: tuple[int, ...] | None = None, *,
               max_abs: float | None = None) -> NDArray[np.float64]:
    """``value`` as a finite float array, refusing complex input instead of truncating it.

    Parameters
    ----------
    name : str
        The argument's name, for messages (``"x"``, ``"reference position"``).
    value : array_like
        Real numbers (a complex array is refused even with zero imaginary parts).
    shape : tuple of int, optional
        Required shape.
    max_abs : float, optional
        Largest magnitude accepted (e.g. ``1e6`` m for a position): catches values such as
        ``1e308`` that are finite but overflow downstream arithmetic.

    Returns
    -------
    ndarray
        A new float64 array.

    Raises
    ------
    TypeError
        ``value`` is None, complex, or not numeric.
    ValueError
        Wrong shape, non-finite entries, or an entry beyond ``max_abs``.
    """
    if value is None:
        raise TypeError(f"{name} must be an array of real numbers, got None")
    arr = np.asarray(value)
    if np.iscomplexobj(arr):
        raise TypeError(f"{name} must be real, got complex values {truncate(arr)}")
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be an array of real numbers, got {truncate(value)}")
    out = np.array(arr, dtype=np.float64)
    if shape is not None and out.shape != tuple(shape):
        raise ValueError(f"{name} has shape {out.shape} but should be {tuple(shape)}")
    if not np.all(np.isfinite(out)):
        bad = np.flatnonzero(~np.isfinite(out.ravel()))[:10].tolist()
        raise ValueError(f"{name} has non-finite entries at flat indices {bad}")
    if max_abs is not None and out.size and float(np.max(np.abs(out))) > max_abs:
        raise ValueError(f"{name} has an entry of magnitude {float(np.max(np.abs(out))):.3g}; "
                         f"at most {max_abs:g} is accepted")
    return out
