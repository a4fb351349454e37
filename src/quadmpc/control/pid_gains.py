"""The cascaded PID's gains and options, as :mod:`quadmpc.pid_gains` defines them.

They live below the controllers (the configuration layer reads ``[controller.pid]`` tables
into :class:`~quadmpc.pid_gains.PIDSettings` without loading the controllers); this module
re-exports them, so ``from quadmpc.pid_gains import PIDSettings`` keeps working.
"""

from __future__ import annotations

from quadmpc.pid_gains import (
    ANGLE_FORMS,
    ANTI_WINDUP,
    MAX_GAIN,
    PRESETS,
    THRUST_MAPPINGS,
    LoopGains,
    PIDSettings,
    preset_gains,
)

__all__ = ["ANGLE_FORMS", "ANTI_WINDUP", "MAX_GAIN", "PRESETS", "THRUST_MAPPINGS", "LoopGains",
           "PIDSettings", "preset_gains"]
