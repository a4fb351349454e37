"""Argument checks shared by the MPC classes (errors name the argument and what was expected)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box, Polyhedron

__all__ = ["check_box", "check_options", "check_p", "check_terminal_set", "check_xr_ur"]

Array = NDArray[np.float64]


def check_options(terminal: object, soft_penalty: float, soft_quadratic: float) -> None:
    """``terminal`` one of "none", "cost", "set"; the slack weights positive and finite."""
    if terminal not in ("none", "cost", "set"):
        raise ValueError(f"terminal must be 'none', 'cost' or 'set', got {terminal!r}")
    for name, v in (("soft_penalty", soft_penalty), ("soft_quadratic", soft_quadratic)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")


def check_box(box: object, n: int, name: str) -> Box:
    """A :class:`Box` of dimension ``n`` that contains 0 (the hover point)."""
    if not isinstance(box, Box):
        raise ValueError(f"{name} must be a Box, got {type(box).__name__}")
    if box.dim != n:
        raise ValueError(f"{name} has dimension {box.dim} but should be {n}")
    if not bool(box.contains(np.zeros(n), tol=0.0)):
        bad = [box.names[i] for i in range(n) if not (box.lower[i] <= 0.0 <= box.upper[i])]
        raise ValueError(f"{name} does not contain the hover point (0 in deviation "
                         f"coordinates) for {bad}")
    return box


def check_p(P: ArrayLike, n: int) -> Array:
    """A finite symmetric positive definite (n, n) terminal weight."""
    Pm = np.asarray(P, float)
    if Pm.shape != (n, n):
        raise ValueError(f"P has shape {Pm.shape} but should be ({n}, {n})")
    if not np.all(np.isfinite(Pm)):
        raise ValueError("P must be finite")
    if not np.allclose(Pm, Pm.T, atol=1e-12 * max(1.0, np.abs(Pm).max())):
        raise ValueError("P must be symmetric")
    if float(np.linalg.eigvalsh(Pm).min()) <= 0:
        raise ValueError("P must be positive definite")
    return Pm


def check_terminal_set(terminal: str, terminal_set: object, n: int) -> None:
    """``terminal_set`` is a Polyhedron of dimension ``n`` containing 0 iff ``terminal='set'``."""
    if terminal == "set":
        if terminal_set is None:
            raise ValueError("terminal='set' needs a terminal_set (a Polyhedron)")
        if not isinstance(terminal_set, Polyhedron):
            raise ValueError(f"terminal_set must be a Polyhedron, got "
                             f"{type(terminal_set).__name__}")
        if terminal_set.dim != n:
            raise ValueError(f"terminal_set has dimension {terminal_set.dim} but should "
                             f"be {n}")
        if terminal_set.F.shape[0] == 0:
            raise ValueError("terminal_set has no rows")
        if not np.all(terminal_set.f >= 0):
            raise ValueError("terminal_set does not contain the origin (some b_f < 0), "
                             "so it cannot contain the hover point")
    elif terminal_set is not None:
        raise ValueError(f"terminal_set given but terminal={terminal!r}; use 'set'")


def check_xr_ur(mpc: Any, x0: ArrayLike, x_ref: ArrayLike, u_ref: ArrayLike,
                disturbance: ArrayLike | None) -> tuple[Array, Array, Array, Array | None]:
    """Validated ``(x0 (n,), x_ref (n,)|(N+1, n), u_ref (m,)|(N, m), d (n,) or None)``."""
    n, m, N = mpc.n, mpc.m, mpc.N
    x0a = np.asarray(x0, float)
    if x0a.shape != (n,):
        raise ValueError(f"x0 has shape {x0a.shape} but should be ({n},)")
    xr = np.asarray(x_ref, float)
    if xr.shape != (n,) and xr.shape != (N + 1, n):
        raise ValueError(f"x_ref has shape {xr.shape} but should be ({n},) or ({N + 1}, {n})")
    ur = np.asarray(u_ref, float)
    if ur.shape != (m,) and ur.shape != (N, m):
        raise ValueError(f"u_ref has shape {ur.shape} but should be ({m},) or ({N}, {m})")
    if not np.isfinite(x0a).all():
        raise ValueError(f"x0 has non-finite entries: {x0a}")
    if not (np.isfinite(xr).all() and np.isfinite(ur).all()):
        raise ValueError("x_ref and u_ref must be finite (found NaN or inf)")
    d = None
    if disturbance is not None:
        d = np.asarray(disturbance, float)
        if d.shape != (n,) or not np.isfinite(d).all():
            raise ValueError(f"disturbance must be {n} finite numbers, got {disturbance!r}")
    return x0a, xr, ur, d
