"""Constraint sets: boxes and polyhedra ``F x ≤ f``, Table I, and rotor-derived bounds.

Input boxes here are on the **deviation** input ``[δft, τx, τy, τz]`` with ``δft = ft − m g``
(design erratum 3): the paper's ``ft ∈ [−10, 10]`` N is read as a deviation from hover,
otherwise hover itself would be infeasible. Table I's typos (repeated rows, "τz max" twice)
are resolved as every state and input listed once (design erratum 4).

Units are SI (rad, rad/s, m/s, m for states; N, N·m for inputs); positions are NED (z down).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import INPUT_NAMES, NU, NX, STATE_NAMES, mixing_matrix
from .params import QuadrotorParams

__all__ = [
    "TABLE_I_INPUT",
    "TABLE_I_STATE",
    "Box",
    "Polyhedron",
    "rotor_input_box",
    "rotor_input_polyhedron",
    "table_i_input_box",
    "table_i_state_box",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Polyhedron:
    """A polyhedron ``{x : F x ≤ f}``.

    Parameters
    ----------
    F : ndarray, shape (k, n)
    f : ndarray, shape (k,)
    """

    F: Array
    f: Array

    def __post_init__(self) -> None:
        F = np.atleast_2d(np.asarray(self.F, float))
        f = np.asarray(self.f, float).reshape(-1)
        if F.shape[0] != f.shape[0]:
            raise ValueError(f"F has {F.shape[0]} rows but f has {f.shape[0]} entries")
        if np.any(np.isnan(F)) or np.any(np.isnan(f)) or not np.all(np.isfinite(F)):
            raise ValueError("polyhedron data must not contain NaN (F must be finite)")
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "f", f)

    @property
    def dim(self) -> int:
        """Dimension ``n`` of the space."""
        return int(self.F.shape[1])

    def contains(self, x: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Membership of point(s) ``x`` (..., n) with tolerance ``tol``."""
        x = np.asarray(x, float)
        return np.all(x @ self.F.T <= self.f + tol, axis=-1)


@dataclass(frozen=True)
class Box:
    """An axis-aligned box ``lower ≤ x ≤ upper`` with named coordinates.

    Parameters
    ----------
    lower, upper : ndarray, shape (n,)
        Bounds (``±inf`` allowed for unbounded coordinates).
    names : tuple of str
        Coordinate names, used in error messages and reports.
    """

    lower: Array
    upper: Array
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, float).reshape(-1)
        hi = np.asarray(self.upper, float).reshape(-1)
        if lo.shape != hi.shape:
            raise ValueError(f"lower has shape {lo.shape} but upper has shape {hi.shape}")
        names = tuple(self.names) or tuple(f"x{i}" for i in range(lo.size))
        if len(names) != lo.size:
            raise ValueError(f"{len(names)} names given for a box of dimension {lo.size}")
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ValueError("box bounds must not be NaN")
        bad = [names[i] for i in np.flatnonzero(lo > hi)]
        if bad:
            raise ValueError(f"empty box: lower > upper for {bad}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "names", names)

    @property
    def dim(self) -> int:
        """Dimension of the box."""
        return int(self.lower.size)

    def contains(self, x: ArrayLike, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Membership of point(s) ``x`` (..., n)."""
        x = np.asarray(x, float)
        return np.all((x >= self.lower - tol) & (x <= self.upper + tol), axis=-1)

    def contains_origin_strictly(self) -> bool:
        """True if the origin lies in the interior."""
        return bool(np.all(self.lower < 0) and np.all(self.upper > 0))

    def select(self, indices: Sequence[int]) -> Box:
        """Sub-box of the given coordinates (in that order)."""
        idx = list(indices)
        return Box(self.lower[idx], self.upper[idx], tuple(self.names[i] for i in idx))

    def to_polyhedron(self) -> Polyhedron:
        """``[I; −I] x ≤ [upper; −lower]``, dropping infinite bounds (eqs 24–27 form)."""
        n = self.dim
        F = np.vstack([np.eye(n), -np.eye(n)])
        f = np.concatenate([self.upper, -self.lower])
        keep = np.isfinite(f)
        return Polyhedron(F[keep], f[keep])


TABLE_I_STATE = Box(
    lower=np.array([-np.pi / 4] * 3 + [-0.4] * 3 + [-1.0] * 3 + [-5.0] * 3),
    upper=np.array([np.pi / 4] * 3 + [0.4] * 3 + [1.0] * 3 + [5.0] * 3),
    names=STATE_NAMES,
)
"""Table I state box (12 states, eq. 9 order)."""

TABLE_I_INPUT = Box(
    lower=np.array([-10.0, -1.625, -1.625, -1.625]),
    upper=np.array([10.0, 1.625, 1.625, 1.625]),
    names=("delta_ft", *INPUT_NAMES[1:]),
)
"""Table I input box on the deviation input ``[δft, τx, τy, τz]``."""


def table_i_state_box() -> Box:
    """The paper's Table I state box (12,)."""
    return TABLE_I_STATE


def table_i_input_box() -> Box:
    """The paper's Table I input box (4,) on ``[δft, τx, τy, τz]``."""
    return TABLE_I_INPUT


def rotor_input_polyhedron(params: QuadrotorParams | None = None) -> Polyhedron:
    """Exact set of deviation inputs the rotors can deliver: ``0 ≤ M⁻¹(ū + δu) ≤ ω_max²``.

    Returns
    -------
    Polyhedron
        In the 4-D deviation input space, 8 half-spaces.
    """
    prm = params or QuadrotorParams()
    Minv = np.linalg.inv(mixing_matrix(prm))
    ubar = np.array([prm.hover_thrust, 0.0, 0.0, 0.0])
    w_bar = Minv @ ubar
    F = np.vstack([Minv, -Minv])
    f = np.concatenate([prm.omega_max**2 - w_bar, w_bar])
    return Polyhedron(F, f)


def rotor_input_box(
    params: QuadrotorParams | None = None,
    share: tuple[float, float, float, float] = (0.4, 0.25, 0.25, 0.1),
) -> Box:
    """A box of deviation inputs that the rotors can always deliver, in any combination.

    Every rotor's squared speed is ``ω_i² = ft/(4b) ± τ_{x|y}/(2bL) ± τz/(4d)``. The rotor
    budget around hover, ``min(ω̄², ω_max² − ω̄²)``, is split between the four inputs by
    ``share`` (fractions summing to at most 1), so that the whole box maps inside
    ``0 ≤ ω² ≤ ω_max²``.

    Parameters
    ----------
    params : QuadrotorParams, optional
    share : 4 floats
        Fractions of the rotor budget given to ``δft``, ``τx``, ``τy``, ``τz``. For a
        rotor, ``τx`` and ``τy`` never act together (each rotor sees only one of them), so
        their shares are ``max`` rather than summed.

    Returns
    -------
    Box
        Symmetric box on ``[δft, τx, τy, τz]``.
    """
    prm = params or QuadrotorParams()
    s = np.asarray(share, float)
    if s.shape != (NU,) or np.any(s < 0) or s[0] + max(s[1], s[2]) + s[3] > 1.0 + 1e-12:
        raise ValueError(
            "share must be 4 non-negative fractions with share[0] + max(share[1], share[2]) "
            f"+ share[3] <= 1, got {share!r}"
        )
    w_bar = prm.hover_thrust / (4 * prm.b)
    budget = min(w_bar, prm.omega_max**2 - w_bar)
    if budget <= 0:
        raise ValueError("omega_max is below the hover rotor speed: hover is infeasible")
    half = np.array([
        s[0] * budget * 4 * prm.b,
        s[1] * budget * 2 * prm.b * prm.L,
        s[2] * budget * 2 * prm.b * prm.L,
        s[3] * budget * 4 * prm.d,
    ])
    return Box(-half, half, ("delta_ft", *INPUT_NAMES[1:]))


def state_box_dim_check(box: Box) -> None:
    """Raise if ``box`` is not a 12-state box."""
    if box.dim != NX:
        raise ValueError(f"state box has dimension {box.dim} but should be {NX}")
