"""Never clip silently: count the steps whose reference was clipped to the box, warn once.

When the preview targets, the paper-mode yaw or the paper-mode target selector had to move
a reference onto the controller's boxes, the controller does not track what was asked.
:class:`ClipMonitor` counts those steps (``StepInfo.clipped_steps``, and the
``clipped_steps`` entry of a run's metrics) and issues one :class:`ReferenceClippedWarning`
per run (re-armed by ``reset()``) naming the state or input, the bound and the time.
"""

from __future__ import annotations

import math
import warnings

from quadmpc.control.mpc.plan import Clip

__all__ = ["ClipMonitor", "ReferenceClippedWarning"]


class ReferenceClippedWarning(UserWarning):
    """The MPC clipped a reference to its state or input box (the run does not track the
    reference as given)."""


class ClipMonitor:
    """Counts the clipped steps of a run and warns at the first one.

    Attributes
    ----------
    count : int
        Steps since the last :meth:`reset` whose reference was clipped.
    first : Clip or None
        The first clip of the run.
    """

    def __init__(self) -> None:
        self.count = 0
        self.first: Clip | None = None

    def reset(self) -> None:
        """Start a new run: zero the count, warn again at the next clip."""
        self.count = 0
        self.first = None

    def record(self, clip: Clip | None) -> bool:
        """Count one step's clip (None: nothing clipped); returns True if it clipped."""
        if clip is None:
            return False
        self.count += 1
        if self.first is None:
            self.first = clip
            warnings.warn(message(clip), ReferenceClippedWarning, stacklevel=4)
        return True


def message(clip: Clip) -> str:
    """The warning text of a clip."""
    if math.isnan(clip.value):
        what = (f"the {clip.name} subsystem's target selector could not reach the reference "
                "inside the boxes (it tracks the closest reachable output)")
    else:
        side = "upper" if clip.value > clip.bound else "lower"
        what = (f"{clip.name} target {clip.value:.6g} clipped to its {side} bound "
                f"{clip.bound:.6g}")
    return (f"MPC reference clipped at t={clip.t:.4g} s: {what}; the run does not track the "
            "reference as given (clipped steps are counted in the step record and the "
            "metrics' clipped_steps; this warning is issued once per run). Widen the box "
            "(state_box / input_box) or slow the reference.")
