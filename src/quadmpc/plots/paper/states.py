"""State figures: states over time with the reference, every trace overlaid (Figs 6, 7, 9,
11), and the weight study, one column per MPC mode (Figs 3, 4)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from quadmpc.plots.paper.axes import note_missing, note_off_scale, readable_log_ticks, value_span
from quadmpc.plots.paper.traces import (
    LINE_STYLES,
    NED_NOTE,
    StateSpec,
    Trace,
    first_usable,
    identical_groups,
    is_usable,
    joint_label,
    layered_widths,
)
from quadmpc.plots.runs import new_figure, save_figure

__all__ = ["column_title", "fig_states", "fig_weight_study", "identical_columns",
           "label_identical"]


def fig_states(traces: Sequence[Trace], states: Sequence[StateSpec], path: str | Path,
               title: str, reference_label: str = "reference",
               scale_by: Sequence[str] | None = None) -> Path:
    """States over time, one row per state, every trace overlaid, with the reference.

    Parameters
    ----------
    traces : sequence of Trace
    states : sequence of StateSpec
    path : str or Path
        PNG to write (and its ``.axes.json`` summary).
    title : str
    reference_label : str
    scale_by : sequence of str, optional
        Labels of the traces that set each panel's range (the others are drawn clipped, noted
        in the panel, and shown at full scale in an extra bottom panel of the position error
        on a log axis). ``None``: every trace.

    Traces whose plotted states are identical to plotting precision
    (:func:`~quadmpc.plots.paper.traces.identical_groups`) are drawn once, with one legend
    entry that says so (:func:`~quadmpc.plots.paper.traces.joint_label`).
    """
    traces, scale_by = _merge_identical(traces, states, scale_by)
    clipped = scale_by is not None and any(tr.label not in scale_by for tr in traces)
    rows = len(states) + (1 if clipped else 0)
    fig, ax = new_figure(rows, 1, (8.5, 1.9 * rows + 1.0))
    ref_drawn = False
    for i, spec in enumerate(states):
        a = ax[i, 0]
        ref = _plot_state(a, traces, spec, 1.4, 1.2, reference_label)
        ref_drawn = ref_drawn or (spec.ref_axis is not None and ref is not None)
        if clipped and scale_by is not None:
            keep = [tr.run.x[:, spec.index] * spec.scale for tr in traces
                    if tr.label in scale_by and is_usable(tr.run)]
            if spec.ref_axis is not None and ref is not None:
                keep.append(ref.ref_position[:, spec.ref_axis])
            lim = value_span(keep)
            if lim is not None:
                a.set_ylim(*lim)
            note_off_scale(a, traces, scale_by,
                           lambda r, j=spec.index, k=spec.scale: r.x[:, j] * k)
        a.set_ylabel(spec.label)
        a.grid(True, alpha=0.3)
        if spec.index == 11:
            a.invert_yaxis()
    if clipped:
        b = ax[-1, 0]
        for tr in traces:
            if is_usable(tr.run):
                e = np.linalg.norm(tr.run.x[:, 9:12] - tr.run.ref_position, axis=1)
                b.plot(tr.run.t, np.where(e > 0, e, np.nan), tr.style, lw=1.2)
        b.set_yscale("log")
        readable_log_ticks(b)
        b.set_ylabel("‖p − p_ref‖ [m], all")
        b.set_title("position error of every controller, full range (log scale)", fontsize=9)
        b.grid(True, which="both", alpha=0.3)
    ax[-1, 0].set_xlabel("time [s]")
    handles, labels = ax[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, fontsize=8, ncols=min(len(handles), 5),
                   loc="outside lower center")
    note = f"{NED_NOTE}; z axis drawn inverted (up is up)" if ref_drawn else NED_NOTE
    fig.suptitle(f"{title}\n({note})", fontsize=11)
    return save_figure(fig, path, sidecar=True)


def _merge_identical(traces: Sequence[Trace], states: Sequence[StateSpec],
                     scale_by: Sequence[str] | None) -> tuple[list[Trace], list[str] | None]:
    """The traces with each group of identical ones replaced by its first, relabelled."""
    cols = [sp.index for sp in states]
    scales = np.array([sp.scale for sp in states])
    groups = identical_groups(traces, lambda r: r.x[:, cols] * scales)
    out: list[Trace] = []
    keep = None if scale_by is None else list(scale_by)
    for g in groups:
        members = [traces[i] for i in g]
        if len(g) == 1:
            out.append(members[0])
            continue
        label = joint_label([m.label for m in members])
        out.append(replace(members[0], label=label))
        if keep is not None and any(m.label in keep for m in members):
            keep.append(label)
    return out, keep


def identical_columns(runs: Mapping[str, Sequence[Trace]],
                       series: Any) -> dict[str, str]:
    """Mode → the earlier mode whose traces it repeats to plotting precision (same labels,
    same curves), for the modes that repeat one."""
    modes = list(runs)
    same: dict[str, str] = {}
    for j, mode in enumerate(modes[1:], 1):
        for first in modes[:j]:
            a, b = runs[first], runs[mode]
            if (len(a) == len(b) and [t.label for t in a] == [t.label for t in b]
                    and all(is_usable(t.run) for t in [*a, *b])
                    and all(identical_groups([x, y], series) == [[0, 1]]
                            for x, y in zip(a, b, strict=True))):
                same[mode] = first
                break
    return same


def column_title(mode: str, same: Mapping[str, str]) -> str:
    """``"MPC, <mode> mode"``, saying when the column repeats an earlier one."""
    return (f"MPC, {mode} mode (identical to {same[mode]} mode)" if mode in same
            else f"MPC, {mode} mode")


def fig_weight_study(runs: Mapping[str, Sequence[Trace]], states: Sequence[StateSpec],
                     path: str | Path, title: str) -> Path:
    """Figs 3/4: one column per MPC mode, one row per state, one line per weight.

    Parameters
    ----------
    runs : mapping
        Mode name → traces (one per weight value).
    """
    modes = list(runs)
    cols = [sp.index for sp in states]
    scales = np.array([sp.scale for sp in states])
    same = identical_columns(runs, lambda r: r.x[:, cols] * scales)
    fig, ax = new_figure(len(states), len(modes), (5.2 * len(modes), 1.9 * len(states) + 1.2))
    for j, mode in enumerate(modes):
        traces = label_identical(runs[mode], lambda r: r.x[:, cols] * scales)
        for i, spec in enumerate(states):
            a = ax[i, j]
            _plot_state(a, traces, spec, layered_widths(len(traces)), 1.0)
            if spec.index == 11:
                a.invert_yaxis()
            a.grid(True, alpha=0.3)
            if j == 0:
                a.set_ylabel(spec.label)
            if i == 0:
                a.set_title(column_title(mode, same), fontsize=10)
        ax[-1, j].set_xlabel("time [s]")
    h, lab = ax[0, 0].get_legend_handles_labels()
    if h:
        fig.legend(h, lab, fontsize=8, ncols=min(len(h), 6), loc="outside lower center")
    fig.suptitle(f"{title}\n({NED_NOTE}; z axis drawn inverted)", fontsize=11)
    return save_figure(fig, path, sidecar=True)


def label_identical(traces: Sequence[Trace], series: Any) -> list[Trace]:
    """The traces (given one style: in turn in
    :data:`~quadmpc.plots.paper.traces.LINE_STYLES`), each one that repeats an earlier one
    to plotting precision labelled so ("R = 0.01·I (identical to R = 0.001·I)")."""
    out = list(traces)
    if len({tr.style for tr in traces}) == 1:  # one style given: take them in turn
        out = [replace(tr, style=LINE_STYLES[i % len(LINE_STYLES)]) for i, tr in enumerate(out)]
    for g in identical_groups(traces, series):
        for i in g[1:]:
            out[i] = replace(out[i], label=f"{out[i].label} (identical to {out[g[0]].label})")
    return out


def _plot_state(ax: Any, traces: Sequence[Trace], spec: StateSpec, lw: float | Sequence[float],
                ref_lw: float, reference_label: str = "reference") -> Any:
    """Draw ``spec`` of every usable trace on ``ax`` (line width ``lw``, or one per trace),
    then the reference of the first usable one (dotted, ``ref_lw``) when ``spec`` has a
    reference axis, or the "no data" note when no trace is usable; return that first usable
    run (or ``None``)."""
    widths = [lw] * len(traces) if isinstance(lw, (int, float)) else list(lw)
    for tr, w in zip(traces, widths, strict=True):
        if is_usable(tr.run):
            ax.plot(tr.run.t, tr.run.x[:, spec.index] * spec.scale, tr.style, lw=w,
                    label=tr.label)
    ref = first_usable(traces)
    if ref is None:
        note_missing(ax, spec.label)
    elif spec.ref_axis is not None:
        ax.plot(ref.t, ref.ref_position[:, spec.ref_axis], "k:", lw=ref_lw,
                label=reference_label)
    return ref
