"""Figures of the comparison: the paper's Figs. 8-10 layout and a plan view, and writing them.

Both plots take traces (dicts of per-cycle columns, :data:`eval.runner.TRACE_COLUMNS`) keyed by
controller name, and the reference path as a dict of ``s``, ``x``, ``y``, ``curvature`` arrays.
Controllers keep one colour across all figures. The figures are matplotlib ``Figure`` objects
made without pyplot, so drawing them never changes the backend of a notebook or a GUI session.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import matplotlib
import numpy as np
from matplotlib.figure import Figure

Trace = Mapping[str, np.ndarray]

#: The panels of Figs. 8-10, top to bottom: (trace column, y label, scale to the plotted unit).
TRACKING_PANELS = (
    ("curvature", "reference\ncurvature (1/m)", 1.0),
    ("speed", "speed\n(km/h)", 3.6),
    ("steering_wheel_command", "steering-wheel\ncommand (rad)", 1.0),
    ("yaw_error", "yaw\ndeviation (rad)", 1.0),
    ("lateral_error", "lateral\ndeviation (m)", 1.0),
)


def _colours(names: Sequence[str]) -> dict:
    cycle = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    return {n: cycle[i % len(cycle)] for i, n in enumerate(names)}


def plot_tracking(traces: Mapping[str, Trace], reference: Mapping[str, np.ndarray], title: str = "",
                  controllers: Optional[Sequence[str]] = None) -> Figure:
    """Five stacked panels against distance along the path (m), controllers overlaid.

    Top to bottom as in the paper's Figs. 8-10: the reference curvature (of the whole path), the
    speed (km/h), the steering-wheel angle command (rad), the yaw deviation (rad) and the lateral
    deviation (m).
    """
    names = list(controllers) if controllers is not None else list(traces)
    colours = _colours(names)
    fig = Figure(figsize=(10, 11))
    axes = fig.subplots(len(TRACKING_PANELS), 1, sharex=True)
    for ax, (column, ylabel, scale) in zip(axes, TRACKING_PANELS):
        if column == "curvature":
            ax.plot(reference["s"], np.asarray(reference["curvature"]) * scale, color="k", lw=1.0, label="reference")
        else:
            for name in names:
                if name in traces:
                    tr = traces[name]
                    ax.plot(tr["s"], np.asarray(tr[column]) * scale, color=colours[name], lw=0.9, label=name)
            if column in ("yaw_error", "lateral_error"):
                ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3, alpha=0.6)
    axes[2].legend(loc="upper right", fontsize=8, ncol=max(1, len(names)))
    axes[-1].set_xlabel("distance along the reference path s (m)")
    if title:
        axes[0].set_title(title)
    fig.align_ylabels(axes)
    fig.tight_layout()
    return fig


def plot_plan(traces: Mapping[str, Trace], reference: Mapping[str, np.ndarray], title: str = "",
              controllers: Optional[Sequence[str]] = None,
              completed: Optional[Mapping[str, bool]] = None) -> Figure:
    """Plan view (x, y in m, equal axes): the reference path and each controller's driven path.

    A run that did not complete is marked with a cross where it ended.
    """
    names = list(controllers) if controllers is not None else list(traces)
    colours = _colours(names)
    xs = np.concatenate([np.asarray(reference["x"])] + [np.asarray(traces[n]["x"]) for n in names if n in traces])
    ys = np.concatenate([np.asarray(reference["y"])] + [np.asarray(traces[n]["y"]) for n in names if n in traces])
    aspect = (np.ptp(ys) + 1.0) / (np.ptp(xs) + 1.0)  # figure shaped like the track
    fig = Figure(figsize=(10, float(np.clip(10 * aspect, 3.5, 10)) + 1.0))
    ax = fig.subplots()
    ax.plot(reference["x"], reference["y"], color="k", lw=0.8, ls="--", zorder=3, label="reference")
    ax.plot(reference["x"][:1], reference["y"][:1], "o", color="k", ms=5)
    for name in names:
        if name not in traces:
            continue
        tr = traces[name]
        ax.plot(tr["x"], tr["y"], color=colours[name], lw=0.9, label=name)
        if completed is not None and not completed.get(name, True):
            ax.plot(tr["x"][-1:], tr["y"][-1:], "x", color=colours[name], ms=10, mew=2,
                    label=f"{name}: left the road")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.3, alpha=0.6)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(f"{title}: plan view")
    fig.tight_layout()
    return fig


def save_png(fig: Figure, path: Union[str, Path], dpi: int = 120) -> Path:
    """Save ``fig`` as PNG, atomically."""
    from eval.io import atomic_write

    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi), binary=True)


def write_figures(folder, runs: Sequence[Any], speeds_kph: Sequence[float], controllers: Sequence[str]) -> None:
    """Per track and speed, the tracking figure and the plan view of the given runs.

    Args:
        folder: an :class:`eval.outputs.OutputFolder`.
        runs: ``(spec, result)`` pairs (:class:`eval.plan.RunSpec`, :class:`eval.runner.EpisodeResult`),
            one seed per track, speed and controller.
        speeds_kph: the speeds, in the order of the figures.
        controllers: the controllers, in the order of the legend (and the colours).
    """
    from eval.outputs import slug, speed_tag

    labels = list(dict.fromkeys(spec.track_label for spec, _ in runs))
    for label in labels:
        for speed in speeds_kph:
            cell = {spec.controller: result for spec, result in runs
                    if spec.track_label == label and spec.speed_kph == speed}
            if not cell:
                continue
            reference = next(iter(cell.values())).reference
            traces = {n: r.trace for n, r in cell.items()}
            completed = {n: bool(r.row["completed"]) for n, r in cell.items()}
            title = f"{label}, speed limit {speed:g} km/h"
            stem = f"{slug(label)}_{speed_tag(speed)}kph"
            save_png(plot_tracking(traces, reference, title, controllers=controllers),
                     folder.path(f"figures/{stem}.png"))
            save_png(plot_plan(traces, reference, title, controllers=controllers, completed=completed),
                     folder.path(f"figures/{stem}_plan.png"))
