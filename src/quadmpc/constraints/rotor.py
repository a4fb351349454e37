"""What the rotors can deliver around hover: the exact set, symmetric boxes, the headroom,
the weak-rotor trim, and how much of a box's torque is deliverable at a given thrust.

Every rotor's squared speed is ``ω² = M⁻¹ u`` (:func:`quadmpc.vehicles.model.mixing_matrix`); a
command is deliverable when every rotor stays within ``[ω_min, ω_max]``. Inputs are the
deviation ``[δft, τx, τy, τz]`` from hover [N, N·m].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints.polytopes import Box, Polyhedron
from quadmpc.constraints.table1 import INPUT_BOX_NAMES
from quadmpc.vehicles.model import NU, mixing_matrix
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["full_authority_thrust", "rotor_headroom", "rotor_input_box",
           "rotor_input_polyhedron", "torque_authority", "weak_rotor_trim"]

Array = NDArray[np.float64]


def rotor_input_polyhedron(params: QuadrotorParams | None = None) -> Polyhedron:
    """Exact set of deviation inputs the rotors can deliver: ``ω_min² ≤ M⁻¹(ū + δu) ≤ ω_max²``.

    Returns
    -------
    Polyhedron
        In the 4-D deviation input space, 8 half-spaces.
    """
    prm = params or QuadrotorParams()
    Minv = np.linalg.inv(mixing_matrix(prm))
    ubar = np.array([prm.hover_thrust, 0.0, 0.0, 0.0])
    w_bar = Minv @ ubar
    F = np.vstack([Minv, -Minv])
    f = np.concatenate([prm.omega_max**2 - w_bar, w_bar - prm.omega_min**2])
    return Polyhedron(F, f)


def rotor_input_box(
    params: QuadrotorParams | None = None,
    share: tuple[float, float, float, float] = (0.4, 0.25, 0.25, 0.1),
) -> Box:
    """A symmetric box of deviation inputs that the rotors can always deliver, in any combination.

    Every rotor's squared speed is ``ω_i² = ft/(4b) ± τx/(c b a) ± τy/(c b a) ± τz/(4d)``
    with ``a`` the moment arm (``L`` in a ``+`` frame, where only two rotors carry each
    torque, ``c = 2``; ``L/√2`` in an ``x`` frame, where all four do, ``c = 4``). The rotor
    budget around hover, ``min(ω̄² − ω_min², ω_max² − ω̄²)``, is split between the four
    inputs by ``share``, so that the whole box maps inside ``ω_min² ≤ ω² ≤ ω_max²``.
    :func:`~quadmpc.constraints.vehicle.vehicle_input_box` is the asymmetric box that uses
    the rotors' whole range.

    Parameters
    ----------
    params : QuadrotorParams, optional
    share : 4 floats
        Fractions of the rotor budget given to ``δft``, ``τx``, ``τy``, ``τz``. In a ``+``
        frame each rotor sees only one of ``τx``, ``τy``, so their shares count as ``max``;
        in an ``x`` frame every rotor sees both, so they are summed.

    Returns
    -------
    Box
        Symmetric box on ``[δft, τx, τy, τz]`` [N, N·m].
    """
    prm = params or QuadrotorParams()
    s = np.asarray(share, float)
    plus = prm.frame == "+"
    used = s[0] + (max(s[1], s[2]) if plus else s[1] + s[2]) + s[3] if s.shape == (NU,) else 2.0
    if s.shape != (NU,) or np.any(s < 0) or used > 1.0 + 1e-12:
        rule = "max(share[1], share[2])" if plus else "share[1] + share[2]"
        raise ValueError(
            f"share must be 4 non-negative fractions with share[0] + {rule} + share[3] <= 1 "
            f"for a '{prm.frame}' frame, got {share!r}"
        )
    w_bar = prm.hover_thrust / (4 * prm.b)
    budget = min(w_bar - prm.omega_min**2, prm.omega_max**2 - w_bar)
    c, arm = (2, prm.L) if plus else (4, prm.moment_arm)
    half = np.array([
        s[0] * budget * 4 * prm.b,
        s[1] * budget * c * prm.b * arm,
        s[2] * budget * c * prm.b * arm,
        s[3] * budget * 4 * prm.d,
    ])
    return Box(-half, half, INPUT_BOX_NAMES)


def rotor_headroom(params: QuadrotorParams) -> float:
    """Squared-speed headroom of each rotor around hover, ``min(ω̄² − ω_min², ω_max² − ω̄²)``.

    Returns
    -------
    float
        [rad²/s²]; positive for any valid :class:`QuadrotorParams`.
    """
    w_bar = params.hover_thrust / (4.0 * params.b)
    return min(w_bar - params.omega_min**2, params.omega_max**2 - w_bar)


def weak_rotor_trim(params: QuadrotorParams, effectiveness: float = 0.65) -> Array:
    """Commands that hold hover when one rotor gives only a fraction of its thrust and torque.

    With rotor ``k`` at ``effectiveness`` the rotors deliver ``M E ω²``,
    ``E = diag(1, .., effectiveness, .., 1)``, while the vehicle's allocation turns a command
    ``u`` into ``ω² = M⁻¹ u``. Hover then needs the command ``u = M (M E)⁻¹ ū``; this returns
    its deviation from ``ū`` for each choice of the weak rotor.

    Parameters
    ----------
    params : QuadrotorParams
    effectiveness : float
        Fraction in (0, 1] of the weak rotor's thrust (and reaction torque).

    Returns
    -------
    ndarray, shape (4, 4)
        Row ``k``: the deviation command ``[δft, τx, τy, τz]`` [N, N·m] when rotor ``k``
        is the weak one.

    Raises
    ------
    ValueError
        ``effectiveness`` outside (0, 1], or the weak vehicle cannot hover within its
        rotor limits.
    """
    if isinstance(effectiveness, bool) or not (
            isinstance(effectiveness, (int, float)) and 0.0 < effectiveness <= 1.0):
        raise ValueError(f"effectiveness must be a fraction in (0, 1], got {effectiveness!r}")
    M = mixing_matrix(params)
    ubar = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    out = np.empty((NU, NU))
    for k in range(NU):
        eff = np.ones(NU)
        eff[k] = effectiveness
        w = np.linalg.solve(M * eff[None, :], ubar)
        if np.any(w < params.omega_min**2) or np.any(w > params.omega_max**2):
            raise ValueError(
                f"the vehicle cannot hover with rotor {k + 1} at {effectiveness:.0%}: it would "
                f"need rotor speeds {np.sqrt(np.maximum(w, 0.0)).round(1).tolist()} rad/s, "
                f"outside [{params.omega_min}, {params.omega_max}]"
            )
        out[k] = M @ w - ubar
    return out


def _torque_load(params: QuadrotorParams, box: Box) -> float:
    """Largest squared-speed change of any rotor that the torques of ``box`` ask for [rad²/s²]."""
    tau = np.maximum(-box.lower[1:], box.upper[1:])
    if params.frame == "+":  # each rotor sees one of τx, τy
        roll_pitch = max(tau[0], tau[1]) / (2.0 * params.b * params.L)
    else:  # x frame: every rotor sees both
        roll_pitch = (tau[0] + tau[1]) / (4.0 * params.b * params.moment_arm)
    return float(roll_pitch + tau[2] / (4.0 * params.d))


def _check_input_box(box: Box) -> None:
    if not isinstance(box, Box) or box.dim != NU:
        raise ValueError(f"box must be a 4-input deviation Box, got {box!r}")


def torque_authority(params: QuadrotorParams, box: Box, delta_ft: ArrayLike) -> Array:
    """Fraction of a box's torques that the rotors can deliver at a given thrust.

    The largest ``λ ≤ 1`` such that every command ``[δft, λ τx, λ τy, λ τz]`` with the
    torques at the box's corners keeps all rotors within ``[ω_min, ω_max]``. With the
    squared rotor speed ``w = ω̄² + δft / (4 b)`` at that thrust and the largest change
    ``T`` the torques ask of any rotor, ``λ = min(1, (ω_max² − w) / T, (w − ω_min²) / T)``.

    Parameters
    ----------
    params : QuadrotorParams
    box : Box
        Deviation input box ``[δft, τx, τy, τz]`` [N, N·m] (only its torques are used).
    delta_ft : float or array_like
        Thrust deviations from hover [N].

    Returns
    -------
    ndarray
        ``λ``, the shape of ``delta_ft``; 1 inside :func:`full_authority_thrust`, negative
        where the thrust alone is beyond the rotors.
    """
    _check_input_box(box)
    load = _torque_load(params, box)
    w = params.hover_rotor_speed**2 + np.asarray(delta_ft, float) / (4.0 * params.b)
    room = np.minimum(params.omega_max**2 - w, w - params.omega_min**2)
    if load <= 0.0:
        return np.where(room >= 0.0, 1.0, -np.inf)
    return np.minimum(1.0, room / load)


def full_authority_thrust(params: QuadrotorParams, box: Box) -> tuple[float, float]:
    """Thrust deviations ``(lo, hi)`` [N] within which the rotors deliver the whole torque box.

    ``4 b (ω_min² + T) − m g`` and ``4 b (ω_max² − T) − m g``, ``T`` the largest change of a
    rotor's squared speed that the box's torques ask for (see :func:`torque_authority`).
    For :func:`~quadmpc.constraints.vehicle.vehicle_input_box` these are its thrust bounds
    with ``edge_authority = 1``.

    Raises
    ------
    ValueError
        The box's torques alone exceed the rotors at hover (``lo > hi``).
    """
    _check_input_box(box)
    load = _torque_load(params, box)
    lo = 4.0 * params.b * (params.omega_min**2 + load) - params.hover_thrust
    hi = 4.0 * params.b * (params.omega_max**2 - load) - params.hover_thrust
    if lo > hi:
        raise ValueError("the box's torques ask more of a rotor than its whole speed range")
    return lo, hi
