"""Sums of sinusoids ``Σ_k a_k sin(ω_k t + φ_k)`` at many times, with few sines.

:meth:`~quadmpc.world.forces.Wind.wind_velocity` at a run's stage times (thousands of times, 24
sinusoids on each of 3 axes) spends almost all of its time in ``sin``. On an evenly spaced
set of times the angle-addition formula needs the sines and cosines of two short grids only:
with ``t_i ≈ t_0 + (j K + l) Δ``,

    sin(A_j + D_l) = sin A_j cos D_l + cos A_j sin D_l,   A_j = ω (t_0 + j K Δ) + φ,
                                                           D_l = ω l Δ,

and the small residue ``ε_i = ω (t_i − t_0 − i Δ)`` of each time off the grid (a few
rounding units for times formed by repeated addition) enters to first order,
``sin(θ + ε) = sin θ + ε cos θ`` (the second-order term ``ε²/2`` is below ``10⁻¹⁸`` where
the grid is used). The result agrees with the direct evaluation to a few units in the last
place of the arguments (``≈ 10⁻¹⁴`` relative for arguments of ~100 rad), not exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = ["GRID_MIN_TIMES", "sum_of_sines"]

Array = NDArray[np.float64]

GRID_MIN_TIMES = 256
"""Fewest times for which :func:`sum_of_sines` uses the grid (below it, direct ``sin``)."""

_MAX_RESIDUE = 1e-9
"""Largest ``|ω| · |t_i − grid_i|`` [rad] for which the grid is used."""


def sum_of_sines(t: Array, freq: Array, phase: Array, amp: Array) -> Array:
    """``Σ_k amp[a, k] sin(freq[a, k] t_i + phase[a, k])`` for each time and row ``a``.

    Parameters
    ----------
    t : ndarray, shape (m,)
        Times [s].
    freq, phase, amp : ndarray, shape (r, n)
        Angular frequencies [rad/s], phases [rad] and amplitudes of ``n`` sinusoids for
        each of ``r`` rows.

    Returns
    -------
    ndarray, shape (m, r)
        The sums. Evenly spaced times (``m >= GRID_MIN_TIMES``, each within ``10⁻⁹ / max|ω|``
        seconds of its grid point) take the angle-addition path described in the module
        notes; any other times are evaluated directly.
    """
    m = t.shape[0]
    grid = _grid(t, float(np.abs(freq).max(initial=0.0))) if m >= GRID_MIN_TIMES else None
    if grid is None:
        arg = np.multiply.outer(t, freq)
        arg += phase
        np.sin(arg, out=arg)
        arg *= amp
        out: Array = arg.sum(axis=-1)
        return out
    t0, step, idx, res = grid
    g = int(idx[-1]) + 1  # grid points 0 … g − 1
    k = math.isqrt(g - 1) + 1  # block length; k * blocks >= g
    blocks = -(-g // k)
    # per row, sums over the sinusoids as products: point j k + l of the grid is
    # Σ amp (sin A_j cos D_l + cos A_j sin D_l), its first-order term
    # Σ amp ω (cos A_j cos D_l − sin A_j sin D_l)
    a = np.multiply.outer(freq, t0 + np.arange(blocks) * (k * step))  # (r, n, blocks)
    a += phase[..., None]
    d = np.multiply.outer(freq, np.arange(k) * step)  # (r, n, k)
    sa, ca = np.sin(a), np.cos(a)
    right = np.concatenate((np.cos(d), np.sin(d)), axis=1)  # (r, 2n, k)
    left = np.concatenate((np.concatenate((sa, ca), axis=1),
                           np.concatenate((ca, -sa), axis=1) * np.concatenate((freq, freq),
                                                                                axis=1
                                                                                )[..., None]),
                          axis=2)  # (r, 2n, 2 blocks)
    left *= np.concatenate((amp, amp), axis=1)[..., None]
    both = np.matmul(left.transpose(0, 2, 1), right)  # (r, 2 blocks, k)
    value = both[:, :blocks].reshape(freq.shape[0], -1).take(idx, axis=1)  # (r, m)
    slope = both[:, blocks:].reshape(freq.shape[0], -1).take(idx, axis=1)
    slope *= res
    value += slope
    return np.ascontiguousarray(value.T)


def _grid(t: Array, wmax: float) -> tuple[float, float, NDArray[np.intp], Array] | None:
    """``(t_0, Δ, i, t − (t_0 + i Δ))`` with ``i`` (m,) each time's grid index, when the
    sorted times ``t`` (m,) lie on a grid of spacing ``Δ`` (near-duplicates, such as one
    interval's end and the next one's start, share a point) to within ``_MAX_RESIDUE /
    wmax`` seconds and the grid has at most ``4 m`` points; else None."""
    m = t.shape[0]
    t0, t1 = float(t[0]), float(t[-1])
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0 and wmax > 0):
        return None
    gaps = np.diff(t)
    wide = gaps[gaps > 1e-6 * (t1 - t0) / m]
    if not wide.size or float(wide.min()) <= 0.0:
        return None
    n_pts = round((t1 - t0) / float(wide.min()))
    if not 0 < n_pts <= 4 * m:
        return None
    step = (t1 - t0) / n_pts
    idx = np.rint((t - t0) / step).astype(np.intp)
    res = t - (t0 + idx * step)
    if not (idx[0] == 0 and idx[-1] == n_pts and bool(np.all(np.diff(idx) >= 0))
            and float(np.abs(res).max()) * wmax <= _MAX_RESIDUE):  # False for NaN too
        return None
    return t0, step, idx, res
