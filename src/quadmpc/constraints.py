"""Constraint sets: the paper's Table I, and input and state bounds derived from the vehicle.

The set types :class:`Box` and :class:`Polyhedron` live in :mod:`quadmpc.polytopes` and are
re-exported here.

Input boxes here are on the **deviation** input ``[δft, τx, τy, τz]`` with ``δft = ft − m g``
(design erratum 3): the paper's ``ft ∈ [−10, 10]`` N is read as a deviation from hover,
otherwise hover itself would be infeasible. Table I's typos (repeated rows, "τz max" twice)
are resolved as every state and input listed once (design erratum 4).

Units are SI (rad, rad/s, m/s, m for states; N, N·m for inputs); positions are NED (z down).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .model import INPUT_NAMES, NU, NX, STATE_NAMES, mixing_matrix
from .params import QuadrotorParams
from .polytopes import Box, Polyhedron

__all__ = [
    "INPUT_BOX_NAMES",
    "TABLE_I_INPUT",
    "TABLE_I_STATE",
    "Box",
    "Polyhedron",
    "limited_box",
    "parse_limits",
    "rotor_headroom",
    "rotor_input_box",
    "rotor_input_polyhedron",
    "table_i_input_box",
    "table_i_state_box",
    "vehicle_input_box",
    "vehicle_state_box",
    "weak_rotor_trim",
]

Array = NDArray[np.float64]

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
    :func:`vehicle_input_box` is the asymmetric box that uses the rotors' whole range.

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


def vehicle_input_box(
    params: QuadrotorParams,
    *,
    roll_pitch_share: float | None = None,
    yaw_share: float = 0.2,
    weak_rotor: float = 0.65,
) -> Box:
    """Input box from what the rotors can deliver, asymmetric in thrust, with torque authority.

    With ``h`` = :func:`rotor_headroom` (rad²/s²) and the moment arm ``a``:

    * roll and pitch torque: ``|τx|, |τy| ≤ s h c b a`` with ``s = roll_pitch_share``
      (``c = 2`` in a ``+`` frame, ``c = 4`` in an ``x`` frame, where each torque moves all
      four rotors — so there both take a share of every rotor);
    * yaw torque: ``|τz| ≤ yaw_share · h · 4 d``;
    * thrust deviation: the rotors' whole range ``4 b [ω_min², ω_max²]`` less the reserve
      ``ρ h`` kept at each end for the torques (``ρ = s + yaw_share`` in a ``+`` frame,
      ``2 s + yaw_share`` in an ``x`` frame), minus ``m g``: asymmetric about hover.

    Every corner of the box is deliverable by the rotors (``ω_min ≤ ω_i ≤ ω_max``). The
    default ``roll_pitch_share`` is 0.4 (``+``) or 0.2 (``x``): the same reserve of 0.4 of the
    headroom per rotor for roll and pitch together; with ``yaw_share = 0.2`` the thrust keeps
    the rotors' range less 0.6 h at each end. The documented worst case is one rotor at
    ``weak_rotor`` (65 %) of its thrust and reaction torque: the commands that hold hover
    then (:func:`weak_rotor_trim`) must lie inside the box, else ``ValueError``; with the
    defaults they use at most 72 % of any bound on every preset (``docs/parameters.md``).

    Parameters
    ----------
    params : QuadrotorParams
    roll_pitch_share : float, optional
        Fraction of the headroom per torque axis, in (0, 1).
    yaw_share : float
        Fraction of the headroom for yaw, in (0, 1).
    weak_rotor : float
        Effectiveness in (0, 1] of the weak rotor of the worst case (1: no such check).

    Returns
    -------
    Box
        On the deviation input ``[δft, τx, τy, τz]`` [N, N·m]; ``lower < 0 < upper``.

    Raises
    ------
    ValueError
        Shares outside (0, 1) or leaving no thrust range (``ρ ≥ 1``), or the weak-rotor
        trim outside the box (the message names the input and the share to raise).
    """
    plus = params.frame == "+"
    s = (0.4 if plus else 0.2) if roll_pitch_share is None else roll_pitch_share
    for name, v in (("roll_pitch_share", s), ("yaw_share", yaw_share)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < 1.0:
            raise ValueError(f"{name} must be a fraction in (0, 1), got {v!r}")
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
    lo = np.array([4.0 * b * (params.omega_min**2 + rho * h) - mg, -tau_xy, -tau_xy, -tau_z])
    hi = np.array([4.0 * b * (params.omega_max**2 - rho * h) - mg, tau_xy, tau_xy, tau_z])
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
) -> Box:
    """State box from the vehicle: tilt, rates and speeds it can fly; no yaw or position bound.

    * roll and pitch: ``|φ|, |θ| ≤ min(max_tilt, arccos(m g / ft_max))`` with ``ft_max``
      the largest thrust of ``input_box`` (the tilt at which it still holds altitude);
    * roll and pitch rates: ``√(2 α θ_max)``, the rate from which the box's torque
      (angular acceleration ``α = τ_max / I``) stops the vehicle within the tilt limit, the
      smaller of the two axes for both (controllers that work in the heading frame rotate
      ``(p, q)`` and need one bound);
      yaw rate: the same with a quarter turn (π/2) as stopping angle; all at most
      ``max_rate`` (2000 °/s, a common gyroscope range);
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

    Returns
    -------
    Box
        12 states in eq. 9 order, ``lower = −upper`` except the vertical speed.
    """
    for name, v, top in (("max_tilt", max_tilt, math.pi / 2), ("max_speed", max_speed, math.inf),
                         ("max_rate", max_rate, math.inf)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < top:
            raise ValueError(f"{name} must be a positive number below {top}, got {v!r}")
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


ANGLE_NAMES = frozenset({"phi", "theta", "psi", "p", "q", "r"})
"""States that also take a ``<name>_deg`` key in limits (degrees, degrees per second)."""


def parse_limits(limits: Mapping[str, Any], names: tuple[str, ...], what: str
                 ) -> dict[str, tuple[float, float]]:
    """Per-coordinate bounds in SI units from ``{name: b or [lo, hi]}``.

    Parameters
    ----------
    limits : mapping
        Keys: names from ``names`` (SI units: rad, rad/s, m/s, m, N, N·m; deviation inputs)
        or, for the angles and body rates, ``<name>_deg`` (degrees, degrees per second).
        Values: a number ``b > 0`` (bounds ``±b``; ``inf`` for none) or ``[lo, hi]`` with
        ``lo ≤ 0 ≤ hi`` (the box must contain hover).
    names : tuple of str
        The box's coordinate names.
    what : str
        Name of the argument in messages (``"state_box"``).

    Returns
    -------
    dict
        ``name → (lo, hi)`` in SI units.

    Raises
    ------
    ValueError
        An unknown name, a name given twice (with and without ``_deg``), or a bad value.
    """
    if not isinstance(limits, Mapping):
        raise ValueError(f"{what} must be a Box or a mapping name -> bound, got "
                         f"{type(limits).__name__}")
    out: dict[str, tuple[float, float]] = {}
    for key, value in limits.items():
        deg = isinstance(key, str) and key.endswith("_deg") and key[:-4] in ANGLE_NAMES
        name = key[:-4] if deg else key
        if name not in names or (not deg and isinstance(key, str) and key.endswith("_deg")):
            allowed = [*names, *(f"{n}_deg" for n in names if n in ANGLE_NAMES)]
            raise ValueError(f"{what}: unknown key {key!r}; expected one of {allowed}")
        if name in out:
            raise ValueError(f"{what}: {name} given twice (as {name} and {name}_deg)")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            pair = (-float(value), float(value))
            if not value > 0:
                raise ValueError(f"{what}.{key} must be a bound > 0 (or [lo, hi]), got "
                                 f"{value!r}")
        elif (isinstance(value, (list, tuple)) and len(value) == 2
              and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
            pair = (float(value[0]), float(value[1]))
        else:
            raise ValueError(f"{what}.{key} must be a number b > 0 or [lo, hi], got {value!r}")
        if math.isnan(pair[0] + pair[1]) or not pair[0] <= 0.0 <= pair[1]:
            raise ValueError(f"{what}.{key} must satisfy lo <= 0 <= hi (the box contains "
                             f"hover), got {list(pair)}")
        scale = math.pi / 180.0 if deg else 1.0
        out[name] = (pair[0] * scale, pair[1] * scale)
    return out


def limited_box(box: Box, limits: Mapping[str, Any], what: str = "box") -> Box:
    """``box`` with the bounds of :func:`parse_limits` ``(limits)`` replacing its own."""
    parsed = parse_limits(limits, box.names, what)
    lo, hi = box.lower.copy(), box.upper.copy()
    for name, (a, b) in parsed.items():
        i = box.names.index(name)
        lo[i], hi[i] = a, b
    return Box(lo, hi, box.names)
