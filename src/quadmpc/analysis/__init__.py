"""Analysis: the stability certificate of paper §IV (a run's metrics are in :mod:`quadmpc.sim`).

* the certificate: :func:`certify` checks the paper's assumptions for every subsystem
  (:func:`certify_subsystem`, one :class:`SubsystemCertificate` each) — the LQR terminal
  ingredients (:func:`lqr_ingredients`), Assumptions 2.2, 2.3, 2.2.3a/b, the invariant
  terminal set, the region of attraction (:func:`region_of_attraction`) and a closed-loop
  check of the MPC (:func:`closed_loop_check`).
"""

from quadmpc.analysis.assumptions import (
    LQRIngredients,
    check_assumption_22,
    check_assumption_23,
    check_assumption_223a,
    check_assumption_223b,
    controllability,
    lqr_ingredients,
)
from quadmpc.analysis.attraction import RegionOfAttraction, region_of_attraction
from quadmpc.analysis.closed_loop import closed_loop_check
from quadmpc.analysis.region import feasible_states
from quadmpc.analysis.stability import SubsystemCertificate, certify, certify_subsystem

__all__ = [
    "LQRIngredients",
    "RegionOfAttraction",
    "SubsystemCertificate",
    "certify",
    "certify_subsystem",
    "check_assumption_22",
    "check_assumption_23",
    "check_assumption_223a",
    "check_assumption_223b",
    "closed_loop_check",
    "controllability",
    "feasible_states",
    "lqr_ingredients",
    "region_of_attraction",
]
