"""Which part of a disturbance estimate the offset-free MPC can use: the target selectors'
steady states for it, all subsystems at once (:class:`TargetCheck`), and the largest
admissible fraction when they fail (:func:`admissible`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.target import TargetSelector
from quadmpc.vehicles.model import NU, NX

__all__ = ["SCALES", "TargetCheck", "admissible"]

Array = NDArray[np.float64]

SCALES = (1.0, 0.5, 0.25, 0.1)
"""Fractions of ``d̂`` tried, largest first, by :func:`admissible`."""


class TargetCheck:
    """Do the target selectors' closed-form steady states for ``r = 0`` under a disturbance
    lie inside their boxes? All subsystems in one matrix product.

    This is the first test :meth:`TargetSelector.select
    <quadmpc.control.target.TargetSelector.select>` makes: where it passes, ``select``
    returns that closed-form target without solving anything, so the whole ``d`` is
    admissible (:func:`admissible` with ``s = 1``).

    Parameters
    ----------
    selectors : list of TargetSelector
        One per subsystem.
    index : list of list of int
        The 12-state indices of each subsystem (a lag-aware selector's extra applied-input
        state gets no disturbance).
    inputs : list of list of int
        The input indices of each subsystem.
    """

    def __init__(self, selectors: list[TargetSelector], index: list[list[int]],
                 inputs: list[list[int]]) -> None:
        rows, lo, hi, src, dst = [], [], [], [], []
        self.exact = all(sel.exact for sel in selectors)
        row = 0
        for sel, idx, inp in zip(selectors, index, inputs, strict=True):
            M = np.zeros((sel.n + sel.m, NX))
            M[:, idx] = -sel.selection_map[:, :len(idx)]  # [−d; r = 0] -> [x; u]
            rows.append(M)
            lo.append(np.concatenate([sel.x_lo, sel.u_lo]) - sel.tol)
            hi.append(np.concatenate([sel.x_hi, sel.u_hi]) + sel.tol)
            src += [row + i for i in range(len(idx))] + [row + sel.n + i for i in range(len(inp))]
            dst += list(idx) + [NX + j for j in inp]
            row += sel.n + sel.m
        self.M = np.vstack(rows)
        self.lo = np.concatenate(lo)
        self.hi = np.concatenate(hi)
        self._src = np.array(src, dtype=int)
        self._dst = np.array(dst, dtype=int)
        self._rows = row
        # every state and input is some selector's (the decoupled and coupled MPCs): the
        # offsets are a permutation of the product's rows
        full = sorted(dst) == list(range(NX + NU))
        self._perm = self._src[np.argsort(self._dst)] if full else None

    def inside(self, d: Array) -> bool:
        """True if every selector's closed-form target for the disturbance ``d`` (12,)
        (heading-frame state units per sample) is inside its boxes."""
        return self.offsets(d) is not None

    def offsets(self, d: Array) -> tuple[Array, Array] | None:
        """``(x_off (12,), u_off (4,))``: the selectors' targets for ``r = 0`` and ``d``
        (12,), the states and inputs of every subsystem in one vector each, or None when one
        of them is outside its boxes (or the selectors are not all exact)."""
        if not self.exact:
            return None
        z = self.M.dot(d)
        n = z.size
        if np.count_nonzero(z >= self.lo) != n or np.count_nonzero(z <= self.hi) != n:
            return None
        if self._perm is not None:
            off = z[self._perm]
        else:
            off = np.zeros(NX + NU)
            off[self._dst] = z[self._src]
        return off[:NX], off[NX:]


def admissible(selector: TargetSelector, d: Array, pad: int = 0) -> tuple[Array, float]:
    """``(s d, s)`` for the largest ``s`` in :data:`SCALES` for which the target selector
    finds a steady state inside its boxes (``(0, 0.0)`` if none).

    ``d`` (n − pad,) is the disturbance on the subsystem's states; ``pad`` zeros are appended
    for the states it cannot act on (the lag-aware MPC's applied input)."""
    dp = np.concatenate([d, np.zeros(pad)]) if pad else d
    r0 = np.zeros(selector.p)
    for s in SCALES:
        try:
            selector.select(r0, s * dp)
        except ValueError:
            continue
        return s * d, s
    return np.zeros_like(d), 0.0
