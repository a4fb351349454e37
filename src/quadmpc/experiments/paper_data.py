"""The paper's published numbers (§V), typed in from the text, for side-by-side comparison.

Axis names are the paper's. Note (erratum 1, docs/errata.md) that the paper swaps System-X and
System-Y, so its "X" row is driven by the roll channel, our y axis; the numbers are kept
exactly as printed.
"""

from __future__ import annotations

__all__ = ["OUR_AXIS_OF_PAPER_ROW", "PAPER_HORIZONS", "PAPER_TABLE_II", "PAPER_TABLE_III",
           "PAPER_TABLE_IV", "PAPER_WEIGHTS"]

PAPER_HORIZONS: tuple[int, ...] = (3, 5, 10, 20)
"""Prediction horizons of Table II."""

PAPER_WEIGHTS: tuple[float, ...] = (0.001, 0.01, 0.1, 1.0, 10.0)
"""Scales of Q (with R = I) and R (with Q = I) in Figs 3–5."""

PAPER_TABLE_II: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "hover": {"x": (5.89e-02, 6.25e-04, 1.65e-07, 1.64e-07),
              "y": (4.90e-05, 6.88e-07, 2.00e-09, 2.04e-09),
              "z": (1.2873, 0.9831, 0.7857, 0.7936)},
    "circle": {"x": (0.7693, 0.4197, 0.2492, 0.2583),
               "y": (0.6983, 0.3823, 0.1757, 0.1692),
               "z": (6.87e-02, 2.47e-03, 6.70e-04, 6.92e-04)},
    "helix": {"x": (0.7453, 0.4962, 0.3397, 0.3571),
              "y": (0.8742, 0.5639, 0.3854, 0.3702),
              "z": (0.8236, 0.5365, 0.3716, 0.3635)},
}
"""Table II: RMS position error [m] per scenario and axis for N = 3, 5, 10, 20 (the paper's
row labels)."""

OUR_AXIS_OF_PAPER_ROW: dict[str, str] = {"x": "y", "y": "x", "z": "z"}
"""The paper's Table II row label → our axis. Its System-X is driven by roll (v̇ = g·φ), which
moves our y; its System-Y by pitch, which moves our x (erratum 1)."""

PAPER_TABLE_III: dict[str, tuple[float, float, float]] = {
    "position": (15.0, 3.0, 3.0),
    "angle": (5.0, 0.0, 10.0),
    "motor": (1.0, 10.0, 0.0),
}
"""Table III: PID gains (K_P, K_I, K_D) per loop."""

PAPER_TABLE_IV: dict[str, dict[str, float]] = {
    "PID": {"x": 0.7089, "y": 0.7053, "z": 0.0357},
    "MPC": {"x": 0.2465, "y": 0.1757, "z": 0.0022},
}
"""Table IV: RMSE [m] per axis on the circle, PID vs MPC."""
