"""The paper's Table I boxes, on the state and on the deviation input ``[δft, τx, τy, τz]``.

``δft = ft − m g`` (design erratum 3): the paper's ``ft ∈ [−10, 10]`` N is read as a
deviation from hover, otherwise hover itself would be infeasible. Table I's typos (repeated
rows, "τz max" twice) are resolved as every state and input listed once (design erratum 4).
"""

from __future__ import annotations

import numpy as np

from quadmpc.constraints.polytopes import Box
from quadmpc.vehicles.model import INPUT_NAMES, STATE_NAMES

__all__ = ["INPUT_BOX_NAMES", "TABLE_I_INPUT", "TABLE_I_STATE", "table_i_input_box",
           "table_i_state_box"]

INPUT_BOX_NAMES: tuple[str, ...] = ("delta_ft", *INPUT_NAMES[1:])
"""Names of the deviation inputs ``[δft, τx, τy, τz]`` used by every input box."""


TABLE_I_STATE = Box(
    lower=np.array([-np.pi / 4] * 3 + [-0.4] * 3 + [-1.0] * 3 + [-5.0] * 3),
    upper=np.array([np.pi / 4] * 3 + [0.4] * 3 + [1.0] * 3 + [5.0] * 3),
    names=STATE_NAMES,
)
"""Table I state box (12 states, eq. 9 order)."""

TABLE_I_INPUT = Box(
    lower=np.array([-10.0, -1.625, -1.625, -1.625]),
    upper=np.array([10.0, 1.625, 1.625, 1.625]),
    names=INPUT_BOX_NAMES,
)
"""Table I input box on the deviation input ``[δft, τx, τy, τz]``."""


def table_i_state_box() -> Box:
    """The paper's Table I state box (12,)."""
    return TABLE_I_STATE


def table_i_input_box() -> Box:
    """The paper's Table I input box (4,) on ``[δft, τx, τy, τz]``."""
    return TABLE_I_INPUT
