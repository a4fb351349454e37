"""Input and state boxes derived from the vehicle (the defaults of every preset but the paper's).

:func:`vehicle_input_box` sizes the torques for a weak rotor and gives the thrust the rotors'
range less a documented torque reserve (``edge_authority``); :func:`vehicle_state_box` takes
the tilt, rate and speed limits the vehicle can fly, and bounds neither yaw nor position.
"""

from __future__ import annotations

import math

import numpy as np

from quadmpc.constraints.polytopes import Box
from quadmpc.constraints.rotor import rotor_headroom, weak_rotor_trim
from quadmpc.constraints.table1 import INPUT_BOX_NAMES
from quadmpc.vehicles.model import NU, NX, STATE_NAMES
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["EDGE_AUTHORITY", "state_box_dim_check", "vehicle_input_box", "vehicle_state_box"]

EDGE_AUTHORITY = 0.25
"""Default ``edge_authority`` of :func:`vehicle_input_box`: the fraction of the torque box
that stays deliverable at the thrust bounds."""



def vehicle_input_box(
    params: QuadrotorParams,
    *,
    roll_pitch_share: float | None = None,
    yaw_share: float = 0.2,
    weak_rotor: float = 0.65,
    edge_authority: float = EDGE_AUTHORITY,
) -> Box:
    """Input box from what the rotors can deliver: torque authority, and thrust up to the range.

    With ``h`` = :func:`~quadmpc.constraints.rotor.rotor_headroom` (rad²/s²) and the moment
    arm ``a``:

    * roll and pitch torque: ``|τx|, |τy| ≤ s h c b a`` with ``s = roll_pitch_share``
      (``c = 2`` in a ``+`` frame, ``c = 4`` in an ``x`` frame, where each torque moves all
      four rotors — so there both take a share of every rotor);
    * yaw torque: ``|τz| ≤ yaw_share · h · 4 d``;
    * thrust deviation: the rotors' whole range ``4 b [ω_min², ω_max²]`` less the reserve
      ``κ ρ h`` kept at each end, minus ``m g``: asymmetric about hover. ``ρ h`` is what the
      whole torque box takes of each rotor (``ρ = s + yaw_share`` in a ``+`` frame,
      ``2 s + yaw_share`` in an ``x`` frame) and ``κ = edge_authority``.

    Two margins, one per job. The **torque box** is sized for the documented worst case, one
    rotor at ``weak_rotor`` (65 %) of its thrust and reaction torque: the commands that hold
    hover then (:func:`~quadmpc.constraints.rotor.weak_rotor_trim`) must lie inside it,
    else ``ValueError``; with the defaults they use at most 72 % of any bound on every
    preset (``docs/parameters.md``). The **thrust bounds** keep only the fraction ``κ`` of
    that torque reserve: at either thrust bound a torque command within ``κ`` times the
    torque box (on every axis at once) is deliverable, and the whole torque box is
    deliverable for any thrust within
    :func:`~quadmpc.constraints.rotor.full_authority_thrust` (the thrust bounds of
    ``edge_authority = 1``, the box whose every corner is deliverable). In between, the
    deliverable fraction of the torque box falls linearly from 1 to ``κ``
    (:func:`~quadmpc.constraints.rotor.torque_authority`). The default ``κ = 0.25`` lets a
    climb or a descent use most of the rotors' range (the tracking torques during one are a
    small part of the box) while a quarter of the attitude authority stays at full thrust.

    The default ``roll_pitch_share`` is 0.4 (``+``) or 0.2 (``x``): the same reserve of 0.4
    of the headroom per rotor for roll and pitch together; with ``yaw_share = 0.2``,
    ``ρ = 0.6``.

    Parameters
    ----------
    params : QuadrotorParams
    roll_pitch_share : float, optional
        Fraction of the headroom per torque axis, in (0, 1).
    yaw_share : float
        Fraction of the headroom for yaw, in (0, 1).
    weak_rotor : float
        Effectiveness in (0, 1] of the weak rotor of the worst case (1: no such check).
    edge_authority : float
        ``κ`` in [0, 1]: the fraction of the torque box deliverable at the thrust bounds
        (1: every corner of the box deliverable, the narrowest thrust range; 0: the rotors'
        whole thrust range, no torque at its ends).

    Returns
    -------
    Box
        On the deviation input ``[δft, τx, τy, τz]`` [N, N·m]; ``lower < 0 < upper``.

    Raises
    ------
    ValueError
        Shares outside (0, 1) or leaving no thrust range (``ρ ≥ 1``), ``edge_authority``
        outside [0, 1], or the weak-rotor trim outside the box (the message names the input
        and the share to raise).
    """
    plus = params.frame == "+"
    s = (0.4 if plus else 0.2) if roll_pitch_share is None else roll_pitch_share
    for name, v in (("roll_pitch_share", s), ("yaw_share", yaw_share)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < 1.0:
            raise ValueError(f"{name} must be a fraction in (0, 1), got {v!r}")
    kappa = edge_authority
    if isinstance(kappa, bool) or not isinstance(kappa, (int, float)) or not 0.0 <= kappa <= 1.0:
        raise ValueError(f"edge_authority must be a fraction in [0, 1], got {kappa!r}")
    rho = (s if plus else 2.0 * s) + yaw_share
    if rho >= 1.0:
        raise ValueError(
            f"roll_pitch_share ({s}) and yaw_share ({yaw_share}) reserve {rho:.3g} >= 1 of the "
            f"rotor headroom ({'s' if plus else '2 s'} + yaw_share) and leave no thrust range"
        )
    h = rotor_headroom(params)
    b, mg = params.b, params.hover_thrust
    arm = (2.0 if plus else 4.0) * b * params.moment_arm
    tau_xy = s * h * arm
    tau_z = yaw_share * h * 4.0 * params.d
    reserve = kappa * rho * h
    lo = np.array([4.0 * b * (params.omega_min**2 + reserve) - mg, -tau_xy, -tau_xy, -tau_z])
    hi = np.array([4.0 * b * (params.omega_max**2 - reserve) - mg, tau_xy, tau_xy, tau_z])
    box = Box(lo, hi, INPUT_BOX_NAMES)
    trim = weak_rotor_trim(params, weak_rotor)
    if weak_rotor < 1.0:
        worst = np.max(np.maximum(trim / hi, trim / lo), axis=0)
        j = int(np.argmax(worst))
        if worst[j] >= 1.0:
            hint = ("raise yaw_share" if j == 3 else "raise roll_pitch_share" if j
                    else "lower roll_pitch_share or yaw_share")
            raise ValueError(
                f"with one rotor at {weak_rotor:.0%} the hover trim needs {INPUT_BOX_NAMES[j]} "
                f"= {trim[:, j][np.argmax(np.abs(trim[:, j]))]:.4g}, outside the box "
                f"[{lo[j]:.4g}, {hi[j]:.4g}]; {hint}, or raise weak_rotor"
            )
    return box


def vehicle_state_box(
    params: QuadrotorParams,
    input_box: Box | None = None,
    *,
    max_tilt: float = math.radians(35.0),
    max_speed: float = 5.0,
    max_rate: float = math.radians(2000.0),
    max_yaw_rate: float = math.pi / 4,
) -> Box:
    """State box from the vehicle: tilt, rates and speeds it can fly; no yaw or position bound.

    * roll and pitch: ``|φ|, |θ| ≤ min(max_tilt, arccos(m g / ft_max))`` with ``ft_max``
      the largest thrust of ``input_box`` (the tilt at which it still holds altitude);
    * roll and pitch rates: ``√(2 α θ_max)``, the rate from which the box's torque
      (angular acceleration ``α = τ_max / I``) stops the vehicle within the tilt limit, the
      smaller of the two axes for both (controllers that work in the heading frame rotate
      ``(p, q)`` and need one bound);
      yaw rate: the same with a quarter turn (π/2) as stopping angle, and at most
      ``max_yaw_rate`` (45 °/s, an eighth of a turn per second, by default); all at most
      ``max_rate`` (2000 °/s, a common gyroscope range). The yaw-rate cap keeps the heading nearly
      constant over a prediction: the MPC's linear model holds the heading fixed, and a
      small vehicle turning at its full yaw authority (the Crazyflie reaches 10 rad/s
      within 0.2 s) rotates its tilt under the model and flips;
    * horizontal speed: the drag-limited speed at full tilt ``m g tan θ_max / k``, vertical
      speeds ``δft_max / kz`` (climb) and ``|δft_min| / kz`` (descent), all at most
      ``max_speed`` (the speed is ``max_speed`` without drag);
    * yaw ψ and positions: unbounded (``±inf``): any heading, anywhere.

    Parameters
    ----------
    params : QuadrotorParams
    input_box : Box, optional
        The input box the controller uses; default :func:`vehicle_input_box` ``(params)``.
    max_tilt : float
        Tilt cap [rad], in (0, π/2).
    max_speed : float
        Speed cap [m/s], positive.
    max_rate : float
        Body-rate cap [rad/s], positive.
    max_yaw_rate : float
        Yaw-rate cap [rad/s], positive (``math.inf``: the stopping-distance bound alone).

    Returns
    -------
    Box
        12 states in eq. 9 order, ``lower = −upper`` except the vertical speed.
    """
    for name, v, top in (("max_tilt", max_tilt, math.pi / 2), ("max_speed", max_speed, math.inf),
                         ("max_rate", max_rate, math.inf)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < top:
            raise ValueError(f"{name} must be a positive number below {top}, got {v!r}")
    if (isinstance(max_yaw_rate, bool) or not isinstance(max_yaw_rate, (int, float))
            or not max_yaw_rate > 0.0):
        raise ValueError(f"max_yaw_rate must be a positive number [rad/s] (math.inf for no "
                         f"cap), got {max_yaw_rate!r}")
    ub = vehicle_input_box(params) if input_box is None else input_box
    if ub.dim != NU or not ub.contains_origin_strictly():
        raise ValueError("input_box must be a 4-input deviation box containing hover strictly")
    mg = params.hover_thrust
    tilt = min(max_tilt, math.acos(min(1.0, mg / (mg + float(ub.upper[0])))))
    tau = np.minimum(-ub.lower[1:], ub.upper[1:])
    inertia = np.array([params.Ix, params.Iy, params.Iz])
    alpha = tau / inertia
    rates = np.minimum(np.sqrt(2.0 * alpha * np.array([tilt, tilt, math.pi / 2])), max_rate)
    rates[:2] = rates[:2].min()  # one roll/pitch rate bound: the heading frame rotates (p, q)
    rates[2] = min(rates[2], max_yaw_rate)
    kx, ky, kz = params.drag

    def limited(force: float, k: float) -> float:
        return min(max_speed, force / k) if k > 0.0 else max_speed

    side = mg * math.tan(tilt)
    v_hi = np.array([limited(side, kx), limited(side, ky), limited(-float(ub.lower[0]), kz)])
    v_lo = -np.array([v_hi[0], v_hi[1], limited(float(ub.upper[0]), kz)])  # NED: climb is -vz
    inf = math.inf
    upper = np.array([tilt, tilt, inf, *rates, *v_hi, inf, inf, inf])
    lower = np.array([-tilt, -tilt, -inf, *(-rates), *v_lo, -inf, -inf, -inf])
    return Box(lower, upper, STATE_NAMES)


def state_box_dim_check(box: Box) -> None:
    """Raise if ``box`` is not a 12-state box."""
    if box.dim != NX:
        raise ValueError(f"state box has dimension {box.dim} but should be {NX}")
