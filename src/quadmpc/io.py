"""Plain-data conversion and file writing shared by every output of the package.

One JSON conversion (:func:`to_jsonable`), one JSON writer (:func:`write_json`).
"""

from __future__ import annotations

import json
import math
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "write_json"]


def to_jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON data.

    Dictionaries (keys turned into strings), lists, tuples and arrays are converted
    recursively; numpy scalars become Python numbers; non-finite floats become ``None``
    (JSON has no NaN); enums become their values. Anything else is returned unchanged.
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, Enum):
        return obj.value
    return obj


def write_json(path: str | Path, obj: Any, *, indent: int = 2) -> Path:
    """Write ``to_jsonable(obj)`` to ``path`` as strict JSON (no NaN) with a final newline."""
    p = Path(path)
    p.write_text(json.dumps(to_jsonable(obj), indent=indent, allow_nan=False) + "\n")
    return p
