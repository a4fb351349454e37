"""Which BLAS kernels the pinned numbers were made with, and how this process compares.

The pinned runs and sets (``tests/data``) were computed with OpenBLAS's ``SkylakeX`` kernels
(an AVX-512 CPU). A matrix product is an exact function of the kernel that computes it, so
with the same kernels the pinned tests compare bit for bit; OpenBLAS picks its kernels by
CPU model, and another CPU (or one OpenBLAS does not know, which gets the ``Haswell``
kernels) rounds differently. ``conftest.py`` therefore asks OpenBLAS for the pinned kernels
(``OPENBLAS_CORETYPE``) where the CPU can run them. Where it cannot, :data:`EXACT` is False
and the pinned tests compare to the tolerances each of them states: rounding differences,
amplified along a closed-loop flight, measured on a machine with the ``Haswell`` kernels.
"""

from __future__ import annotations

import ctypes
import glob
import math
import os
from typing import Any

import numpy as np

PINNED_BLAS_CORE = "SkylakeX"
"""The OpenBLAS kernels of the pins (``OPENBLAS_CORETYPE`` value)."""


def blas_core() -> str:
    """The OpenBLAS kernel set numpy uses in this process (``"unknown"`` if it cannot be
    read: another BLAS, or a numpy without its bundled OpenBLAS)."""
    libdir = os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs")
    for path in glob.glob(os.path.join(libdir, "*openblas*")):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                     "openblas_get_corename64_", "openblas_get_corename"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return str(fn().decode())
    return "unknown"


EXACT = blas_core() == PINNED_BLAS_CORE
"""True when this process computes with the pins' kernels (compare bit for bit)."""


def close(got: Any, want: Any, rtol: float, atol: float) -> bool:
    """``got`` equals ``want`` (nested dicts and lists) with floats within
    ``atol + rtol |want|`` and everything else (ints, strings, flags) exactly."""
    if isinstance(want, dict):
        return (isinstance(got, dict) and set(got) == set(want)
                and all(close(got[k], want[k], rtol, atol) for k in want))
    if isinstance(want, list):
        return (isinstance(got, list) and len(got) == len(want)
                and all(close(g, w, rtol, atol) for g, w in zip(got, want, strict=True)))
    if isinstance(want, float) and isinstance(got, float):
        return math.isfinite(got) and abs(got - want) <= atol + rtol * abs(want)
    return bool(got == want)
