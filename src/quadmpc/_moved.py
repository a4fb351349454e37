"""Module paths that moved: importing one raises an ImportError naming its new home.

The modules of the package's first layout were reorganised into sub-packages; a user's
``import quadmpc.model`` would otherwise fail with a bare "No module named" message.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Sequence
from types import ModuleType

MOVED: dict[str, str] = {
    "quadmpc.model": "quadmpc.vehicles.model",
    "quadmpc.params": "quadmpc.vehicles.params",
    "quadmpc.plant": "quadmpc.vehicles.plant",
    "quadmpc.rk4": "quadmpc.vehicles",
    "quadmpc.rk4_wind": "quadmpc.vehicles",
    "quadmpc.disturbances": "quadmpc.world.disturbances",
    "quadmpc.forces": "quadmpc.world.forces",
    "quadmpc.sines": "quadmpc.world.sines",
    "quadmpc.reference_sample": "quadmpc.references.sample",
    "quadmpc.reference_linear": "quadmpc.references.linear_map",
    "quadmpc.function_reference": "quadmpc.references.function",
    "quadmpc.lti": "quadmpc.linear.lti",
    "quadmpc.polytopes": "quadmpc.constraints.polytopes",
    "quadmpc.simresult": "quadmpc.sim.result",
    "quadmpc.summary": "quadmpc.control",
    "quadmpc.analysis.metrics": "quadmpc.sim.metrics",
    "quadmpc.interrupts": "quadmpc.runtime.interrupts",
    "quadmpc.io": "quadmpc.runtime.io",
    "quadmpc.safeio": "quadmpc.runtime.safeio",
    "quadmpc.outputs": "quadmpc.runtime.outputs",
    "quadmpc.resume": "quadmpc.runtime.resume",
    "quadmpc.plots_paper": "quadmpc.plots.paper",
    "quadmpc.configio": "quadmpc.config.reader",
    "quadmpc.control.offset_free": "quadmpc.control.mpc",
    "quadmpc.control.pid_gains": "quadmpc.pid_gains",
}
"""Old module path → where its public names live now."""


class MovedModuleFinder(importlib.abc.MetaPathFinder):
    """A meta-path finder that turns an import of a moved module into an ImportError
    whose message names the module's new home."""

    def find_spec(self, fullname: str, path: Sequence[str] | None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        new = MOVED.get(fullname)
        if new is None:
            return None
        raise ModuleNotFoundError(f"{fullname} moved: import its names from {new} "
                                  f"(see CHANGELOG.md)", name=fullname)


def install() -> None:
    """Put :class:`MovedModuleFinder` on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedModuleFinder())
