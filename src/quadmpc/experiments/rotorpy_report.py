"""The RotorPy study's outputs: ratio table, figure and HTML page (no RotorPy needed).

Everything here works on the plain result dict of
:func:`quadmpc.experiments.rotorpy_study.run_study` (``config`` and ``runs``), so a stored
``rotorpy_study.json`` can be rendered again without flying anything.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from quadmpc.experiments.report import (
    Block,
    Bullets,
    Figure,
    Heading,
    Para,
    Table,
    to_html,
    to_markdown,
)

__all__ = ["RATIO_FLOOR_M", "lookup", "losses", "plot_study", "ratio", "study_blocks",
           "study_page", "study_rows", "study_table"]

RATIO_FLOOR_M = 1e-4
"""SE3 errors below this [m] (0.1 mm) give no ratio: a ratio to almost zero says nothing."""

Key = tuple[str, str, str, str]


def lookup(result: dict[str, Any]) -> dict[Key, dict[str, Any]]:
    """Runs by ``(vehicle, case, wind, controller)``."""
    return {(r["vehicle"], r["case"], r["wind"], r["controller"]): r for r in result["runs"]}


def ratio(a: dict[str, Any] | None, b: dict[str, Any] | None, key: str) -> float | None:
    """``a[key] / b[key]``, or ``None`` when either is missing, ``a`` did not complete or
    ``b[key]`` is below :data:`RATIO_FLOOR_M`."""
    if not a or not b or a.get(key) is None or b.get(key) is None:
        return None
    if float(b[key]) < RATIO_FLOOR_M or a.get("exit_reason") != "completed":
        return None
    return float(a[key]) / float(b[key])


def _fmt(v: Any) -> str:
    return "—" if v is None else f"{float(v):.4f}"


def _cell(r: dict[str, Any] | None, se3: dict[str, Any] | None) -> str:
    if r is None:
        return "—"
    if "error" in r:
        return f"error: {r['error'][:60]}"
    txt = f"{r['rmse_xyz']:.4f} / {_fmt(r['rmse_steady_xyz'])}"
    if r["exit_reason"] != "completed":
        return txt + f" **{r['exit_reason']} at {r['t_end']:.1f} s**"
    ra, rs = ratio(r, se3, "rmse_xyz"), ratio(r, se3, "rmse_steady_xyz")
    if ra is not None:
        txt += f" ({ra:.2f}×" + ("" if rs is None else f" / {rs:.2f}×") + ")"
    return txt


def study_rows(result: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """``(columns, rows)`` of the study table: per vehicle, case and wind, SE3's 3-D RMSE
    (whole run / t ≥ 5 s) [m] and each MPC variant's, with its ratio to SE3's in brackets
    (below 1: better than SE3; none where SE3's error is below :data:`RATIO_FLOOR_M`);
    crashes named."""
    look = lookup(result)
    cfg = result["config"]
    ctrls = [k for k in cfg["controllers"] if k != "se3"]
    cols = ["vehicle", "case", "wind", "SE3 RMSE / steady [m]",
            *[f"{k} RMSE / steady [m] (ratio to SE3)" for k in ctrls]]
    rows: list[list[str]] = []
    for v in cfg["vehicles"]:
        for c in cfg["cases"]:
            for w in cfg["winds"]:
                se3 = look.get((v, c, w, "se3"))
                rows.append([v, c, w, _cell(se3, None) if se3 else "—",
                             *[_cell(look.get((v, c, w, k)), se3) for k in ctrls]])
    return cols, rows


def study_table(result: dict[str, Any]) -> str:
    """The study table (:func:`study_rows`) in Markdown."""
    cols, rows = study_rows(result)
    return to_markdown([Table(cols, rows)])


def losses(result: dict[str, Any], controllers: tuple[str, ...] = ("mpc_preview",
                                                                  "mpc_offset_free"),
           ) -> list[dict[str, Any]]:
    """The runs of ``controllers`` that do not beat SE3's whole-run 3-D RMSE (ratio ≥ 1, a
    crash, an error, or no ratio), each with ``ratio`` (``None`` when there is none). A run
    whose case SE3 did not fly (``se3`` not among the study's controllers) is compared with
    nothing and is not listed."""
    look = lookup(result)
    out = []
    for r in result["runs"]:
        if r["controller"] not in controllers:
            continue
        se3 = look.get((r["vehicle"], r["case"], r["wind"], "se3"))
        if se3 is None:
            continue
        q = ratio(r, se3, "rmse_xyz")
        if q is None or q >= 1.0:
            out.append({**{k: r[k] for k in ("vehicle", "case", "wind", "controller")},
                        "ratio": q, "exit_reason": r.get("exit_reason", "error")})
    return out


def plot_study(result: dict[str, Any], path: str | Path) -> Path:
    """Bar chart of each MPC variant's 3-D RMSE ratio to SE3 (log scale; 1 = parity), one
    panel per vehicle; runs without a ratio (crashed) are drawn as hatched bars at the top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    look = lookup(result)
    cfg = result["config"]
    ctrls = [k for k in cfg["controllers"] if k != "se3"]
    groups = [(c, w) for c in cfg["cases"] for w in cfg["winds"]]
    fig, axes = plt.subplots(len(cfg["vehicles"]), 1, figsize=(10, 3.2 * len(cfg["vehicles"])),
                             squeeze=False)
    width = 0.8 / max(len(ctrls), 1)
    for ax, v in zip(axes[:, 0], cfg["vehicles"], strict=True):
        top = 1.0
        vals: dict[str, list[float | None]] = {}
        for k in ctrls:
            vals[k] = [ratio(look.get((v, c, w, k)), look.get((v, c, w, "se3")), "rmse_xyz")
                       for c, w in groups]
            top = max([top, *[x for x in vals[k] if x is not None]])
        for i, k in enumerate(ctrls):
            xs = np.arange(len(groups)) + (i - (len(ctrls) - 1) / 2) * width
            ys = [x if x is not None else top * 1.5 for x in vals[k]]
            bars = ax.bar(xs, ys, width, label=k)
            for b, x in zip(bars, vals[k], strict=True):
                if x is None:
                    b.set_hatch("xx")
                    b.set_alpha(0.4)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_yscale("log")
        ax.set_xticks(np.arange(len(groups)), [f"{c}\n{w}" for c, w in groups], fontsize=8)
        ax.set_ylabel("RMSE / SE3 RMSE")
        ax.set_title(f"{v}: quadmpc MPC vs RotorPy SE3Control (below 1: MPC better; "
                     "hatched: no ratio)", fontsize=9)
        ax.legend(fontsize=7, ncols=len(ctrls))
    fig.tight_layout()
    p = Path(path)
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def study_blocks(result: dict[str, Any], figure: str = "rotorpy_study.png") -> list[Block]:
    """The study as report blocks: settings, the table, the figure and the lost cases."""
    cfg = result["config"]
    cols, rows = study_rows(result)
    cases = "; ".join(f"`{k}`: {v}" for k, v in cfg["cases"].items())
    winds = ", ".join(f"`{k}`: " + ("none" if v is None else f"{v} m/s (NED)")
                      for k, v in cfg["winds"].items())
    lost = losses(result)
    n_pf = sum(1 for r in result["runs"] if r["controller"] in ("mpc_preview", "mpc_offset_free"))
    blocks: list[Block] = [
        Heading("Settings"),
        Para(f"RotorPy plant at {cfg['plant_rate_hz']:g} Hz, aerodynamic drag "
             f"{'on' if cfg['aero'] else 'off'}, {cfg['duration_s']:g} s runs; MPC sample "
             f"time {_dt_text(cfg['mpc_dt_s'])} s with the package's defaults for each vehicle; "
             "RotorPy's "
             f"SE3Control with its default gains at the plant rate. Vehicles: "
             f"{', '.join(cfg['vehicles'])}. Cases: {cases}. Winds: {winds}. The steady RMSE "
             f"is over t ≥ {cfg['steady_from_s']:g} s."),
        Heading("Results"),
        Table(cols, rows, caption="3-D position RMSE, whole run / steady [m], and in brackets "
              "the ratio to SE3's (below 1: the MPC is better)"),
        Figure(figure, "MPC / SE3 3-D RMSE ratio per case (log scale)"),
        Heading("Cases lost to SE3"),
    ]
    if "se3" not in cfg["controllers"]:
        blocks.append(Para("SE3 was not flown in this study: no comparison."))
    elif lost:
        blocks.append(Para(f"{len(lost)} of {n_pf} preview-mode and offset-free runs do not beat "
                           "SE3 over the whole run:"))
        blocks.append(Bullets([
            f"{x['vehicle']} / {x['case']} / {x['wind']} / {x['controller']}: "
            + (f"{x['ratio']:.2f}× SE3" if x["ratio"] is not None
               else f"no ratio ({x['exit_reason']})") for x in lost]))
    else:
        blocks.append(Para(f"None: all {n_pf} preview-mode and offset-free runs beat SE3."))
    return blocks


def study_page(result: dict[str, Any], out: str | Path,
               figure: str = "rotorpy_study.png") -> Path:
    """Write ``study.html`` (one self-contained page: settings, table, figure, losses)."""
    d = Path(out)
    page = to_html(study_blocks(result, figure), "quadmpc MPC vs RotorPy SE3Control", d)
    p = d / "study.html"
    p.write_text(page)
    return p


def _dt_text(dt: Any) -> str:
    """The study's MPC sample time: one number, or ``name = value`` per vehicle."""
    if isinstance(dt, dict):
        return ", ".join(f"{v} {d:g}" for v, d in dt.items())
    return f"{float(dt):g}"
