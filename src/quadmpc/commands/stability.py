"""``quadmpc stability``: the stability certificate of paper §IV as files.

Writes ``DIR/stability.json`` (machine-readable, every number), ``DIR/stability.md`` (a
human-readable report) and PNG figures of the terminal sets X_f and the regions of attraction
X_N: ``stability_z.png`` and ``stability_yaw.png`` (the 2-D sets), ``stability_x.png`` and
``stability_y.png`` (2-D slices of the 4-D sets, the other states fixed at 0).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.stability import CONSTRAINT_CHOICES, SubsystemCertificate, certify
from ..constraints import Box, Polyhedron
from ..errors import ConfigError
from ..params import QuadrotorParams
from ..sets import polygon_vertices
from ._common import OutputDir, write_json

NAME = "stability"
HELP = ("stability certificate: controllability, LQR terminal sets X_f, regions of "
        "attraction X_N and the Rawlings-Mayne assumptions, computed and checked")

FIGURES = ("stability_x.png", "stability_y.png", "stability_z.png", "stability_yaw.png")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``stability``."""
    p.add_argument("--config", help="scenario TOML: its params, dt and [controller.mpc] "
                                    "horizon / q_scale / r_scale / constraints are used")
    p.add_argument("--horizon", type=int, help="MPC horizon N (overrides the config)")
    p.add_argument("--quick", action="store_true", help="fewer samples (a few seconds)")
    p.add_argument("--seed", type=int, default=0, help="seed of all sampling (default 0)")
    p.add_argument("--exact-4d", action="store_true",
                   help="also compute the exact 4-D X_N of the x and y subsystems by vertex "
                        "enumeration (slow: about 30 s each)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figures")


def settings_from_config(path: str | None) -> dict[str, Any]:
    """``params``, ``dt``, ``horizon``, ``q_scale``, ``r_scale``, ``constraints`` of a scenario.

    Defaults (no file): design defaults (Ts = 0.05 s, N = 20, Q = I, R = I, Table I).
    Missing ``[controller.mpc]`` keys keep their defaults; present ones are validated.
    """
    out: dict[str, Any] = {"params": QuadrotorParams(), "dt": 0.05, "horizon": 20,
                           "q_scale": 1.0, "r_scale": 1.0, "constraints": "table1"}
    if path is None:
        return out
    from ..experiments.scenario import load_scenario

    sc = load_scenario(Path(path))
    out["params"], out["dt"] = sc.params, sc.dt
    ctrl = sc.raw.get("controller", {})
    mpc = ctrl.get("mpc", {}) if isinstance(ctrl, dict) else {}
    if not isinstance(mpc, dict):
        raise ConfigError("controller.mpc must be a table")
    if "horizon" in mpc:
        h = mpc["horizon"]
        if isinstance(h, bool) or not isinstance(h, int) or h < 1:
            raise ConfigError(f"controller.mpc.horizon must be an integer >= 1, got {h!r}")
        out["horizon"] = h
    for key in ("q_scale", "r_scale"):
        if key in mpc:
            v = mpc[key]
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise ConfigError(f"controller.mpc.{key} must be a positive number, got {v!r}")
            out[key] = float(v)
    if "constraints" in mpc:
        c = mpc["constraints"]
        if c not in CONSTRAINT_CHOICES:
            raise ConfigError(f"controller.mpc.constraints must be one of "
                              f"{list(CONSTRAINT_CHOICES)}, got {c!r}")
        out["constraints"] = c
    return out


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc stability``."""
    st = settings_from_config(args.config)
    if args.horizon is not None:
        if args.horizon < 1:
            raise ConfigError(f"--horizon must be >= 1, got {args.horizon}")
        st["horizon"] = args.horizon
    out = OutputDir(args.out, args.force)
    names = ["stability.json", "stability.md"] + ([] if args.no_plot else list(FIGURES))
    targets = {n: out.file(n) for n in names}
    t0 = time.perf_counter()
    print(f"stability: N={st['horizon']}, dt={st['dt']} s, Q={st['q_scale']}·I, "
          f"R={st['r_scale']}·I, constraints={st['constraints']}"
          f"{' (quick)' if args.quick else ''}", flush=True)
    res = certify(st["params"], st["dt"], st["horizon"], st["q_scale"], st["r_scale"],
                  st["constraints"], quick=args.quick, seed=args.seed, keep_sets=True,
                  progress=lambda m: print("  " + m, flush=True), exact_4d=args.exact_4d)
    certs: dict[str, SubsystemCertificate] = res.pop("_certificates")
    res["settings"]["config"] = args.config
    write_json(targets["stability.json"], res)
    targets["stability.md"].write_text(markdown_report(res))
    if not args.no_plot:
        for name, cert in certs.items():
            plot_certificate(cert, targets[f"stability_{name}.png"])
    verdict = "every check passed" if res["all_passed"] else "SOME CHECKS FAILED"
    print(f"stability: {verdict} in {time.perf_counter() - t0:.1f} s -> {out.root}")
    return 0 if res["all_passed"] else 1


# --------------------------------------------------------------------------- report


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def markdown_report(res: dict[str, Any]) -> str:
    """Human-readable report of a :func:`certify` result."""
    st = res["settings"]
    L: list[str] = ["# Stability certificate (paper §IV)", ""]
    L.append(f"Settings: Ts = {st['dt']} s, N = {st['horizon']}, Q = {st['q_scale']}·I, "
             f"R = {st['r_scale']}·I, input constraints `{st['constraints']}`, state "
             f"constraints Table I, seed {st['seed']}{', quick mode' if st['quick'] else ''}.")
    L.append(f"Cost: {st['cost']}.")
    L.append("")
    L.append(f"**Overall: {'every check passed' if res['all_passed'] else 'SOME CHECKS FAILED'}"
             f"** ({res['timings_s']['total']:.1f} s).")
    L.append("")
    fm = res["full_model"]
    L.append("## Controllability of the full 12-state model")
    L.append("")
    for k in ("continuous", "discrete"):
        c = fm[k]
        L.append(f"- {k}: rank [B, AB, …, A¹¹B] = {c['rank']} of {c['n']}; PBH min σ = "
                 f"{c['pbh_min_sigma']:.3g} ({'controllable' if c['pbh_controllable'] else 'NOT'})")
    L.append("")
    L.append("## Summary per subsystem")
    L.append("")
    L.append("| subsystem | rank | ρ(A+BK) | Lyapunov residual | X_f facets | iterations | "
             "Chebyshev radius | X_N | 2.2 | 2.3 | 2.23a | 2.23b | closed loop |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, s in res["subsystems"].items():
        ts, ra, a, cl = s["terminal_set"], s["region_of_attraction"], s["assumptions"], \
            s["closed_loop"]
        if "area" in ra:
            xn = f"exact, {ra['X_N']['facets']} facets, area {ra['area']:.4g}"
        else:
            lo, hi = ra["volume_ci95"]
            xn = f"vol ≈ {ra['volume_estimate']:.3g} [{lo:.3g}, {hi:.3g}] (95%)"
        clt = ("not run" if not cl.get("ran") else
               f"{'pass' if cl['passed'] else 'FAIL'} ({cl['steps_checked']} steps)")
        L.append(f"| {name} | {s['controllability']['rank']}/{s['controllability']['n']} | "
                 f"{s['lqr']['closed_loop_spectral_radius']:.4f} | "
                 f"{s['lqr']['lyapunov_identity_residual']:.1e} | {ts['facets']} | "
                 f"{ts['iterations']} | {ts['chebyshev_radius']:.4g} | {xn} | "
                 + " | ".join("pass" if a[k]["passed"] else "FAIL"
                              for k in ("2.2", "2.3", "2.23a", "2.23b"))
                 + f" | {clt} |")
    L.append("")
    for name, s in res["subsystems"].items():
        L.append(f"## Subsystem {name}: states {', '.join(s['states'])}; input {s['input']}")
        L.append("")
        c = s["controllability"]
        L.append(f"- Controllability: rank {c['rank']} of {c['n']}, PBH min σ "
                 f"{c['pbh_min_sigma']:.3g}, stabilizable: {_fmt(c['stabilizable'])}.")
        lq = s["lqr"]
        L.append(f"- LQR: K = {np.round(np.asarray(lq['K']), 4).tolist()}, spectral radius of "
                 f"A+BK {lq['closed_loop_spectral_radius']:.5f}; Lyapunov identity "
                 f"P = A_KᵀPA_K + Q + KᵀRK holds to {lq['lyapunov_identity_residual']:.2e} "
                 "(relative).")
        ts = s["terminal_set"]
        L.append(f"- Terminal set X_f = {{x : A_f x ≤ b_f}}: {ts['facets']} facets, "
                 f"{ts['vertices']} vertices, finitely determined after {ts['iterations']} "
                 f"iterations (converged: {_fmt(ts['converged'])}), Chebyshev radius "
                 f"{ts['chebyshev_radius']:.4g} at {np.round(ts['chebyshev_centre'], 4).tolist()}."
                 " A_f and b_f are in stability.json.")
        ra = s["region_of_attraction"]
        L.append(f"- Region of attraction X_N (N = {ra['horizon']}): {ra['method']}.")
        bb = ra["bounding_box"]
        L.append(f"  - exact bounding box: lower {np.round(bb['lower'], 4).tolist()}, "
                 f"upper {np.round(bb['upper'], 4).tolist()}")
        if "area" in ra:
            L.append(f"  - X_N: {ra['X_N']['facets']} facets, area {ra['area']:.4g} "
                     f"(X: {ra['area_X']:.4g}, X_f: {ra['area_Xf']:.4g})")
            if "cross_check_max_distance" in ra:
                L.append(f"  - recursion vs direct projection: max vertex violation "
                         f"{ra['cross_check_max_distance']:.2e}")
        else:
            lo, hi = ra["fraction_ci95"]
            L.append(f"  - {ra['feasible']} of {ra['samples']} samples feasible: fraction "
                     f"{ra['fraction_of_bounding_box']:.3f} of the box, 95% CI [{lo:.3f}, "
                     f"{hi:.3f}]; volume ≈ {ra['volume_estimate']:.4g} (95% CI "
                     f"[{ra['volume_ci95'][0]:.4g}, {ra['volume_ci95'][1]:.4g}]), inner bound "
                     f"(hull of feasible samples) {ra['volume_inner_bound_hull']:.4g}; "
                     f"vol X = {ra['volume_X']:.4g}, vol X_f ≈ {ra['volume_Xf_estimate']:.4g}")
            if "exact" in ra:
                ex = ra["exact"]
                L.append(f"  - exact X_N (--exact-4d): {ex['X_N']['facets']} facets, "
                         f"{ex['vertices']} vertices, volume {ex['volume']:.4g} "
                         f"(inside the sampled 95% CI: {_fmt(ex['volume_in_sample_ci95'])}); "
                         f"{ex['samples_disagreeing_with_lp']} samples disagree with the LP; "
                         f"{ex['time_s']:.1f} s")
            for sl in ra["slices"]:
                L.append(f"  - exact slice ({', '.join(sl['states'])}) with "
                         f"{', '.join(sl['fixed_zero'])} = 0: X_N {sl['X_N']['facets']} facets,"
                         f" X_f {sl['X_f']['facets']} facets")
        L.append("- Assumptions:")
        for key, a in s["assumptions"].items():
            nums = {k: v for k, v in a.items() if k not in ("passed",)}
            L.append(f"  - {key}: **{'pass' if a['passed'] else 'FAIL'}** — "
                     + "; ".join(f"{k} = {_fmt(v)}" for k, v in nums.items()))
        cl = s["closed_loop"]
        if cl.get("ran"):
            L.append(f"- Closed loop (linear plant, {cl['solver']}): "
                     f"**{'pass' if cl['passed'] else 'FAIL'}** — {cl['starts']} starts in X_N,"
                     f" {cl['steps_checked']} steps, {cl['infeasible_steps']} infeasible, "
                     f"{cl['cost_decrease_violations']} cost-decrease violations; "
                     f"(V_N(x⁺) − V_N(x) + ℓ)/max(1, V_N) in "
                     f"[{_fmt(cl['min_relative_decrease_residual'])}, "
                     f"{_fmt(cl['max_relative_decrease_residual'])}].")
        else:
            L.append(f"- Closed loop: not run ({cl.get('reason', '')}).")
        L.append("- Timings [s]: " + ", ".join(f"{k} {v:.2f}" for k, v in s["timings_s"].items()))
        L.append("")
    return "\n".join(L) + "\n"


# --------------------------------------------------------------------------- figures


def _box_vertices(b: Box) -> np.ndarray:
    lo, hi = b.lower, b.upper
    return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def _fill(ax: Any, P: Polyhedron | np.ndarray, **kw: Any) -> None:
    V = P if isinstance(P, np.ndarray) else polygon_vertices(P)
    V = np.vstack([V, V[:1]])
    ax.fill(V[:, 0], V[:, 1], alpha=kw.pop("alpha", 0.35), **kw)


def plot_certificate(cert: SubsystemCertificate, path: Path) -> Path:
    """PNG of X, X_N and X_f (2-state) or of their 2-D slices (4-state)."""
    from ..plots import new_figure, save_figure

    names = cert.summary["states"]
    if cert.xn is not None:
        fig, axes = new_figure(1, 1, (5.5, 4.5))
        ax = axes[0, 0]
        _fill(ax, _box_vertices(cert.X), color="0.85", label="X (Table I)", alpha=1.0)
        _fill(ax, cert.xn, color="tab:blue", label="X_N")
        _fill(ax, cert.terminal.polyhedron, color="tab:orange", label="X_f", alpha=0.6)
        ax.set_xlabel(_label(names[0]))
        ax.set_ylabel(_label(names[1]))
        ax.legend(loc="best", fontsize=8)
        N = cert.summary["region_of_attraction"]["horizon"]
        ax.set_title(f"subsystem {cert.name}: X_f and exact X_{N}")
    else:
        k = len(cert.slices)
        fig, axes = new_figure(1, k, (4.6 * k, 4.2))
        for ax, sl in zip(axes[0], cert.slices, strict=True):
            _fill(ax, _box_vertices(sl["X"]), color="0.85", label="X", alpha=1.0)
            _fill(ax, sl["X_N"], color="tab:blue", label="X_N slice")
            _fill(ax, sl["X_f"], color="tab:orange", label="X_f slice", alpha=0.6)
            ax.set_xlabel(_label(sl["names"][0]))
            ax.set_ylabel(_label(sl["names"][1]))
            rest = [names[c] for c in range(len(names)) if c not in sl["dims"]]
            ax.set_title(f"{cert.name}: slice at {', '.join(rest)} = 0", fontsize=9)
            ax.legend(loc="best", fontsize=7)
    return save_figure(fig, path)


_UNITS = {"phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s",
          "r": "rad/s", "vx": "m/s", "vy": "m/s", "vz": "m/s (NED)", "x": "m", "y": "m",
          "z": "m (NED)"}


def _label(name: str) -> str:
    return f"{name} [{_UNITS.get(name, '-')}]"
