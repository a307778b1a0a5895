"""Figures of the comparison: the paper's Figs. 8-10 layout and a plan view, and writing them.

Both plots take traces (dicts of per-cycle columns, :data:`eval.runner.TRACE_COLUMNS`) keyed by
controller name, and the reference path as a dict of ``s``, ``x``, ``y``, ``curvature`` arrays.
Controllers keep one colour across all figures. The figures are matplotlib ``Figure`` objects
made without pyplot, so drawing them never changes the backend of a notebook or a GUI session.
"""
from __future__ import annotations

import json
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


# --------------------------------------------------------------------------------------------------
# sweeps: metrics against a swept key, one line per controller, a 95 % band over seeds
# --------------------------------------------------------------------------------------------------
#: Confidence level of the bands of the sweep figures.
BAND_LEVEL = 0.95


def confidence_band(values: Sequence[float], level: float = BAND_LEVEL):
    """``(mean, lo, hi)`` of the finite ``values``: Student's t interval of the mean at ``level``,
    ``mean -+ t_{(1+level)/2, n-1} * s / sqrt(n)`` (s the sample standard deviation). With one
    value the band is that value; with none, all three are NaN."""
    x = np.asarray([v for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (float("nan"),) * 3
    mean = float(np.mean(x))
    if x.size < 2:
        return mean, mean, mean
    from scipy.stats import t

    half = float(t.ppf(0.5 + level / 2.0, x.size - 1) * np.std(x, ddof=1) / np.sqrt(x.size))
    return mean, mean - half, mean + half


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def plot_sweep(rows: Sequence[Mapping[str, Any]], key: str, metric_names: Sequence[str], title: str = "",
               lines: Optional[Sequence[str]] = None) -> Figure:
    """Each metric against ``key``: one panel per metric, one line per ``row["line"]`` (e.g. a
    controller), the mean over the rows at each value with its :func:`confidence_band` shaded.

    Args:
        rows: runs.csv rows (of one track, speed and combination of the other swept keys) with a
            ``line`` label each; failed rows and rows without a numeric ``key`` are left out.
        key: the swept key (the x axis); metric_names: names of :data:`eval.metrics.METRICS`.
        lines: the line labels in legend order (default: order of appearance).

    A point where a run left the road is drawn as a cross: its metrics cover the samples up to the exit.
    """
    from eval.metrics import METRICS

    docs = {m.name: m.doc for m in METRICS}
    rows = [r for r in rows if r.get("status") == "ok" and _number(r.get(key))]
    names = list(lines) if lines is not None else list(dict.fromkeys(r["line"] for r in rows))
    colours = _colours(names)
    ncols = 2 if len(metric_names) > 1 else 1
    nrows = -(-len(metric_names) // ncols)
    fig = Figure(figsize=(5.2 * ncols, 3.4 * nrows + 0.6))
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, metric in zip(axes, metric_names):
        for name in names:
            mine = [r for r in rows if r["line"] == name]
            xs = sorted({float(r[key]) for r in mine})
            if not xs:
                continue
            stats = [confidence_band([r.get(metric) for r in mine if float(r[key]) == x]) for x in xs]
            mean = np.array([s[0] for s in stats])
            ax.plot(xs, mean, "-o", color=colours[name], lw=1.2, ms=3.5, label=name)
            ax.fill_between(xs, [s[1] for s in stats], [s[2] for s in stats], color=colours[name], alpha=0.2, lw=0)
            off = [i for i, x in enumerate(xs) if any(float(r[key]) == x and r.get("outcome") == "left_road"
                                                      for r in mine)]
            if off:
                ax.plot([xs[i] for i in off], mean[off], "x", color=colours[name], ms=9, mew=2)
        ax.set_xlabel(key)
        ax.set_ylabel(docs.get(metric, metric), fontsize=8)
        ax.grid(True, lw=0.3, alpha=0.6)
    for ax in axes[len(metric_names):]:
        ax.set_visible(False)
    axes[0].legend(loc="best", fontsize=7)
    fig.suptitle((title + "\n" if title else "") + f"mean over seeds, {BAND_LEVEL:.0%} t band; x: left the road",
                 fontsize=9)
    fig.tight_layout()
    return fig


def write_sweep_figures(folder, rows: Sequence[Mapping[str, Any]], plan, metric_names: Sequence[str],
                        max_figures: int = 60) -> list:
    """A :func:`plot_sweep` figure for each swept key with two or more numeric values and each
    track, speed and combination of the other swept env keys: ``figures/<key>__<track>_<speed>kph
    [__<other>=<value>...].png``. Lines: controller, with its swept parameters in the label (so
    ``clothoid t1=0.05`` is a line of its own). Returns the files' ``figures/`` paths (at most
    ``max_figures``).

    Args:
        folder: an :class:`eval.outputs.OutputFolder`; rows: runs.csv rows; plan: the
            :class:`eval.sweep.SweepPlan`.
    """
    from eval.outputs import slug, speed_tag

    env_keys = [a.key for a in plan.axes if a.controller is None]
    written: list = []
    for axis in plan.axes:
        if sum(_number(v) for v in axis.values) < 2:
            continue
        others = [k for k in env_keys if k != axis.key]
        chosen = [r for r in rows if axis.controller is None or r["controller"] == axis.controller]
        labelled = []
        for r in chosen:
            params = [f"{k.split('.', 1)[1]}={r[k]}" for k in r
                      if "." in k and k.split(".", 1)[0] == r["controller"] and k != axis.key and k in plan.keys]
            labelled.append({**r, "line": " ".join([r["controller"], *params])})
        lines = list(dict.fromkeys(r["line"] for r in labelled))
        groups: dict = {}
        for r in labelled:
            ctx = (r["track"], r["speed_kph"], tuple((k, json.dumps(r.get(k))) for k in others))
            groups.setdefault(ctx, []).append(r)
        for (track, speed, ctx), members in groups.items():
            if len(written) >= max_figures:
                return written
            extra = "".join(f"__{slug(k)}={slug(v)}" for k, v in ctx)
            name = f"figures/{slug(axis.key)}__{slug(track)}_{speed_tag(speed)}kph{extra}.png"
            title = f"{track}, speed limit {speed:g} km/h" + "".join(f", {k}={v}" for k, v in ctx)
            save_png(plot_sweep(members, axis.key, metric_names, title, lines=[n for n in lines if any(
                m["line"] == n for m in members)]), folder.path(name))
            written.append(name)
    return written
