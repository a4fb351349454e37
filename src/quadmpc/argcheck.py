"""Argument checks and safe echoing: bounds that name the argument, short printable values.

* :func:`truncate` shortens any value for an error message; :func:`sanitize_name` makes a
  user-supplied name safe to print (no ANSI escapes, control or bidirectional characters).
* :func:`check_reference` refuses a reference without ``sample``.
* :func:`bounded_int`, :func:`bounded_float` and :func:`real_array` check API and CLI
  arguments: :class:`ValueError` naming the argument for a value out of range, NaN or
  infinite, :class:`TypeError` for a value of the wrong kind (a boolean, a string, a complex
  number, ``None``).

:mod:`quadmpc.runtime.safeio` re-exports all of these.
"""

from __future__ import annotations

import math
import numbers
import re
import reprlib
import unicodedata

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MAX_ECHO_CHARS",
    "MAX_NAME_CHARS",
    "all_finite",
    "bounded_float",
    "bounded_int",
    "check_reference",
    "real_array",
    "sanitize_name",
    "truncate",
]

MAX_ECHO_CHARS = 120
"""Default length of a value echoed in an error message."""

MAX_NAME_CHARS = 200
"""Default length of a sanitized name."""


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


def check_reference(reference: object, name: str = "reference") -> None:
    """Refuse a ``reference`` without a callable ``sample`` method.

    A controller's ``step`` and :func:`~quadmpc.sim.simulate` take the reference object (a
    :class:`~quadmpc.references.shapes.Reference`), not one of its samples.

    Raises
    ------
    TypeError
        Naming ``name`` and the type given (``None``, a dict of values, a sample).
    """
    if not callable(getattr(reference, "sample", None)):
        raise TypeError(f"{name} must be a Reference (an object with sample(t) over times), "
                        f"got {type(reference).__name__}; pass the reference, not its values")


def all_finite(x: NDArray[np.float64]) -> bool:
    """Whether every entry of the float array ``x`` (any shape) is finite.

    The usual answer costs one product, the sum of the entries (finite unless an entry is not
    or the sum overflows, near 1e308; then the entries are tested one by one). On small
    arrays ``ndarray.all`` and ``np.add.reduce`` cost about three times as much.
    """
    v = x if x.ndim == 1 else x.reshape(-1)
    n = v.size
    ones = _ONES.get(n)
    if ones is None:
        ones = np.ones(n)
        if n <= 4096:
            _ONES[n] = ones
    return math.isfinite(v.dot(ones)) or bool(np.isfinite(v).all())


_ONES: dict[int, NDArray[np.float64]] = {}
"""Vectors of ones by length, for :func:`all_finite`'s sums (read-only)."""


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
