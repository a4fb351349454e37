"""Linear MPC (paper §III): the condensed QP engine, the decoupled four-subsystem controller,
the coupled 12-state controller and the offset-free wrapper.

Modules, in the order data flows through a step:

* :mod:`.heading` — :class:`HeadingFrame`, the yaw rotation of states, inputs and boxes;
* :mod:`.plan` — reference sampling, yaw handling and targets: :class:`StepPlan`, the public
  result of ``controller.plan(t, x, reference)``;
* :mod:`.condense`, :mod:`.condensed` — :class:`LinearMPC` for any ``(A, B)`` and boxes,
  built once, per step only affine maps of the data (unconstrained optimum first);
* :mod:`.subsystem` — :class:`SubsystemMPC` and terminal sets; :mod:`.stacked` — the
  decoupled controller's four hard QPs as one; :mod:`.solve_decoupled` — the strategy that
  chooses between them;
* :mod:`.decoupled`, :mod:`.coupled` — the controllers (``step`` = plan → solve → assemble);
* :mod:`.offset_free` — disturbance estimation in front of either (:mod:`.observer`).

Controllers are built from configuration tables by :mod:`quadmpc.experiments.factory`
(settings of :mod:`quadmpc.config`); this package reads no configuration.
"""

from __future__ import annotations

from quadmpc.control.mpc.clipping import ReferenceClippedWarning
from quadmpc.control.mpc.condensed import LinearMPC, Terminal
from quadmpc.control.mpc.coupled import CoupledMPC
from quadmpc.control.mpc.decoupled import DecoupledMPC
from quadmpc.control.mpc.heading import HeadingFrame
from quadmpc.control.mpc.observer import BiasObserver
from quadmpc.control.mpc.offset_free import OffsetFreeMPC
from quadmpc.control.mpc.plan import StepPlan
from quadmpc.control.mpc.solve_decoupled import PerSubsystem, Stacked
from quadmpc.control.mpc.stacked import StackedQP
from quadmpc.control.mpc.subsystem import SubsystemMPC, compute_terminal_set
from quadmpc.control.removed_names import removed_record

__all__ = ["BiasObserver", "CoupledMPC", "DecoupledMPC", "HeadingFrame", "LinearMPC",
           "OffsetFreeMPC", "PerSubsystem", "ReferenceClippedWarning", "Stacked", "StackedQP",
           "StepPlan", "SubsystemMPC", "Terminal", "compute_terminal_set"]


def __getattr__(name: str) -> object:
    if name == "DisturbanceObserver":  # removed: name its replacement on import
        raise ImportError("DisturbanceObserver (the legacy per-subsystem observer) was removed; "
                          "OffsetFreeMPC estimates disturbances with "
                          "quadmpc.control.mpc.observer.BiasObserver")
    # the record types of older versions fail loudly, naming their replacement
    raise removed_record("quadmpc.control.mpc", name)
