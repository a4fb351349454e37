"""Reference trajectories: the protocol, the paper's shapes (hover, step, circle, helix) and more,
and plain Python functions as references."""

from quadmpc.references.function import FunctionReference
from quadmpc.references.linear_map import linear_horizon
from quadmpc.references.sample import Reference, ReferenceSample
from quadmpc.references.shapes import (
    Circle,
    FigureEight,
    Helix,
    Hover,
    Step,
    horizon_sampler,
)

__all__ = [
    "Circle",
    "FigureEight",
    "FunctionReference",
    "Helix",
    "Hover",
    "Reference",
    "ReferenceSample",
    "Step",
    "horizon_sampler",
    "linear_horizon",
]
