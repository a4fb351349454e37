"""Fixed explanatory text of the reproduction report: the paper's errata and why numbers
differ. These are statements about the paper and the set-up, not findings; every finding is
computed in :mod:`.findings`."""

from __future__ import annotations

__all__ = ["ERRATA", "WHY_DIFFERENT"]

ERRATA: tuple[str, ...] = (
    "**System-X and System-Y are swapped in the paper.** The linearization gives "
    "v̇x = −g·θ and v̇y = +g·φ, so X is (θ, q, vx, x) driven by τy and Y is (φ, p, vy, y) "
    "driven by τx. We use the corrected pairing; a roll disturbance therefore moves *y*.",
    "**Frame.** Eq. 5 (v̇z = g − ft/m·cφcθ) is z-down (NED). Every figure says so; an altitude "
    "of 4 m is z = −4 m.",
    "**ft ∈ [−10, 10] N is a deviation from hover thrust** (δft = ft − mg), else hover would "
    "be infeasible; the plant also saturates rotor speeds (0 ≤ ω ≤ ω_max) through the mixing.",
    "**Table I has typos** (repeated rows, 'τz max' twice); the box used lists every state and "
    "input once.",
    "**No physical parameters are given.** We use Bresciani (2008), the source of the PID "
    "gains: m = 1 kg, Ix = Iy = 8.1e-3, Iz = 14.2e-3 kg·m², b = 54.2e-6 N·s², "
    "d = 1.1e-6 N·m·s², L = 0.24 m, and ω_max = 400 rad/s.",
    "**No sample time, horizon time, trajectory or duration is given.** Ts = 0.05 s, 20 s runs, "
    "a 1 m circle at 0.5 rad/s, the helix = that circle climbing 0.1 m/s, hover = 40° initial "
    "roll and z_ref = 4 m up.",
    "**The constant-target selector (eqs 28–33) lags moving references**: each subsystem is a "
    "chain of integrators, so its steady states have zero velocity. We reproduce it as "
    "`mode = \"paper\"` and add `mode = \"preview\"` (a time-varying target per stage).",
    "**The paper replays saved MPC inputs on the nonlinear model** (§V). We run true closed "
    "loop on the nonlinear plant (a linear-plant mode exists for comparison).",
)
"""The paper's errors and omissions and what we do (docs/errata.md), one line each."""

WHY_DIFFERENT: tuple[str, ...] = (
    "**Parameters the paper omits** (mass, inertia, rotor constants, rotor speed limit): ours "
    "are Bresciani's (erratum 5). Any other choice changes every number.",
    "**Our Ts, durations and trajectories** (erratum 6): RMSE scales with the radius and "
    "angular speed of the circle and with the run length over which the start-up transient "
    "is averaged; the paper states none of them. Ours: Ts = 0.05 s, circle r = 1 m at "
    "0.5 rad/s starting at rest on it, helix climbing 0.1 m/s, runs of {duration}.",
    "**Corrected subsystem pairing** (erratum 1): the paper's X/Y are swapped. In the hover "
    "test the 40° roll accelerates the vehicle sideways along *y* (v̇y = g·φ), so our y error "
    "is not small. The paper's tiny hover X/Y errors cannot come from a closed-loop "
    "nonlinear run with a 40° roll (the roll tilts the thrust sideways); the paper does not "
    "say how they were obtained.",
    "**Closed loop rather than replay** (erratum 8): the paper applies inputs computed on the "
    "linear model to the nonlinear model; we close the loop on the nonlinear plant every Ts, "
    "with rotor saturation.",
    "**Paper mode lags by construction**: a constant target per solve has zero velocity, so "
    "the vehicle trails the moving reference (Table IV's findings give the measured steady "
    "error of each mode).",
)
