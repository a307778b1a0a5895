"""The comparison's table: the paper's Table 1 layout, with the paper's field-test values beside ours.

:func:`format_table` turns results rows into Markdown: per track, one row per speed limit and, per
figure of Eqs. 17-20 and controller, a column; on the ``"paper"`` track the paper's own field-test
figure (its Table 1, :data:`PAPER_TABLE1`) stands in italics beside ours. A second table per track
gives the figures beyond Table 1.
"""
from __future__ import annotations

import json
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

#: The paper's field test, Table 1: (max lateral m, max yaw rad, RMS lateral m, RMS yaw rad).
PAPER_TABLE1: Dict[str, Dict[float, Tuple[float, float, float, float]]] = {
    "clothoid": {10.0: (0.109, 0.0557, 0.0157, 0.0071),
                 15.0: (0.227, 0.0934, 0.0365, 0.0134),
                 20.0: (0.232, 0.0864, 0.0393, 0.0140)},
    "pure-pursuit": {10.0: (0.381, 0.1390, 0.1225, 0.03148),
                     15.0: (0.378, 0.1753, 0.1218, 0.03662),
                     20.0: (0.368, 0.1727, 0.1231, 0.03754)},
}
#: Table 1's four figures, in the paper's column order: (row field, header).
TABLE1_FIGURES: Tuple[Tuple[str, str], ...] = (
    ("max_lateral_m", "ε_d,max (m)"),
    ("max_yaw_rad", "ε_θ,max (rad)"),
    ("rms_lateral_m", "ε_d,rms (m)"),
    ("rms_yaw_rad", "ε_θ,rms (rad)"),
)


def _fmt(values: Sequence[Optional[float]], digits: int = 4, spread: bool = True) -> str:
    """``mean ± sample std`` of the finite values (just the value when there is one; ``–`` for none)."""
    vals = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if vals.size == 0:
        return "–"
    if vals.size == 1 or not spread:
        return f"{vals.mean():.{digits}f}"
    return f"{vals.mean():.{digits}f} ± {vals.std(ddof=1):.{digits}f}"


def _groups(rows: Sequence[Mapping[str, Any]]):
    order: Dict[str, Dict[float, Dict[str, List[Mapping[str, Any]]]]] = {}
    for r in rows:
        order.setdefault(r["track"], {}).setdefault(float(r["speed_kph"]), {}).setdefault(r["controller"], []).append(r)
    return order


def format_table(rows: Sequence[Mapping[str, Any]], overrides: Optional[Mapping[str, Any]] = None) -> str:
    """Markdown: per track, the paper's Table 1 layout (speed rows; per figure and controller a
    column, with the paper's field-test value beside ours on the ``"paper"`` track), and a second
    table of the figures beyond Table 1. ``overrides`` (the env config changes) are stated."""
    groups = _groups(rows)
    controllers: List[str] = []
    for r in rows:
        if r["controller"] not in controllers:
            controllers.append(r["controller"])
    n_seeds = max((len(cell) for t in groups.values() for sp in t.values() for cell in sp.values()), default=1)
    lines = ["# Tracking error (the paper's Table 1 layout)", ""]
    lines.append("Ours: simulation (`lane-following-v0`). "
                 + (f"Mean ± sample std over {n_seeds} seeds. " if n_seeds > 1 else "One seed. ")
                 + "ε_d: lateral deviation, ε_θ: yaw deviation; max and RMS over the run (Eqs. 17-20). "
                   "In (*italics*) on the `paper` track: the paper's field test (its Table 1) "
                   "for the same controller and speed, for reference.")
    lines.append("")
    changed = ", ".join(f"`{k}={json.dumps(v)}`" for k, v in (overrides or {}).items())
    lines += [f"Env config: the defaults{', with ' + changed if changed else ''}.", ""]
    any_incomplete = False
    for track, by_speed in groups.items():
        show_paper = track == "paper"
        lines += [f"## Track `{track}`", ""]
        header = ["Speed limit (km/h)"] + [f"{title} {c}" for _, title in TABLE1_FIGURES for c in controllers]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "|".join(["---:"] * len(header)) + "|")
        for speed, by_ctrl in by_speed.items():
            cells = [f"{speed:g}"]
            for j, (key, _) in enumerate(TABLE1_FIGURES):
                for c in controllers:
                    cell = by_ctrl.get(c, [])
                    text = _fmt([r[key] for r in cell])
                    if any(not r["completed"] for r in cell):
                        text += " †"
                        any_incomplete = True
                    ref = PAPER_TABLE1.get(c, {}).get(float(speed)) if show_paper else None
                    if ref is not None:
                        text += f" (*{ref[j]:g}*)"
                    cells.append(text)
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines += ["Beyond Table 1:", ""]
        extra = ["Speed limit (km/h)", "Controller", "Completed", "RMS steering-wheel rate (rad/s)",
                 "Peak lateral accel. (m/s²)", "Control rate (Hz)", "Mean cycle time (ms)", "Duration (s)",
                 "Distance (m)", "Settled after (m)"]
        lines.append("| " + " | ".join(extra) + " |")
        lines.append("|" + "|".join(["---:", ":---"] + ["---:"] * (len(extra) - 2)) + "|")
        for speed, by_ctrl in by_speed.items():
            for c in controllers:
                cell = by_ctrl.get(c, [])
                if not cell:
                    continue
                done = sum(bool(r["completed"]) for r in cell)
                lines.append("| " + " | ".join([
                    f"{speed:g}", c, f"{done}/{len(cell)}",
                    _fmt([r["rms_steering_rate_rad_s"] for r in cell], 3),
                    _fmt([r["peak_lateral_accel_mps2"] for r in cell], 3),
                    _fmt([r["control_rate_hz"] for r in cell], 0, spread=False),
                    _fmt([1e3 * r["mean_cycle_time_s"] if r["mean_cycle_time_s"] is not None else None
                          for r in cell], 3),
                    _fmt([r["duration_s"] for r in cell], 1),
                    _fmt([r["distance_m"] for r in cell], 1),
                    _fmt([r.get("settle_distance_m") for r in cell], 1),
                ]) + " |")
        lines.append("")
    lines += format_summary(rows, controllers).splitlines() + [""]
    learned = format_learned(rows)
    if learned:
        lines += learned.splitlines() + [""]
    bounded = format_bound_multiples(rows, controllers)
    if bounded:
        lines += bounded.splitlines() + [""]
    else:
        lines += ["No physical bound is cached for these runs, so there is no 'Against the bound' table: "
                  "`python -m eval bound` computes one for the tracks, speeds and env changes it supports "
                  "(docs/mpc-and-bound.md).", ""]
    if any_incomplete:
        lines += ["† at least one run did not complete the track (left the road or hit the time limit); "
                  "its figures are over the samples up to the end of the run.", ""]
    return "\n".join(lines)


def format_bound_multiples(rows: Sequence[Mapping[str, Any]], controllers: Sequence[str]) -> str:
    """Markdown: on the tracks and speeds with a cached bound (``python -m eval bound``), each
    controller's max and RMS lateral error as multiples of the bound's; empty when there is none."""
    cells = [r for r in rows if r.get("max_lateral_x_bound") is not None]
    if not cells:
        return ""
    groups = _groups(cells)
    lines = ["## Against the bound: max lateral / RMS lateral, as multiples of the best any controller could do", "",
             "The bound: `python -m eval bound` (offline optimal control of this plant, `rms` objective, "
             "replayed through the env); its own figures in the last column (m).", "",
             "| track | km/h | " + " | ".join(controllers) + " | bound max / RMS (m) |",
             "|:---|---:|" + "---:|" * (len(controllers) + 1)]
    for track, by_speed in groups.items():
        for speed, by_ctrl in by_speed.items():
            row = [f"{_fmt([r.get('max_lateral_x_bound') for r in by_ctrl[c]], 2, spread=False)} / "
                   f"{_fmt([r.get('rms_lateral_x_bound') for r in by_ctrl[c]], 2, spread=False)}" if c in by_ctrl else "–"
                   for c in controllers]
            first = next(iter(by_ctrl.values()))[0]
            row.append(f"{first['bound_max_lateral_m']:.4f} / {first['bound_rms_lateral_m']:.5f}")
            lines.append(f"| {track} | {speed:g} | " + " | ".join(row) + " |")
    return "\n".join(lines)


#: The figures of the summary table, each cell "max lateral / RMS lateral / RMS yaw".
SUMMARY_FIGURES: Tuple[Tuple[str, int], ...] = (("max_lateral_m", 3), ("rms_lateral_m", 3), ("rms_yaw_rad", 4))


def format_summary(rows: Sequence[Mapping[str, Any]], controllers: Optional[Sequence[str]] = None) -> str:
    """Markdown: one line per track and speed, one column per controller, each cell
    ``max lateral (m) / RMS lateral (m) / RMS yaw (rad)`` (means over seeds; † where a run did not
    complete)."""
    groups = _groups(rows)
    if controllers is None:
        controllers = list(dict.fromkeys(r["controller"] for r in rows))
    lines = ["## Summary: max lateral (m) / RMS lateral (m) / RMS yaw (rad)", "",
             "| track | km/h | " + " | ".join(controllers) + " |",
             "|:---|---:|" + "---:|" * len(controllers)]
    for track, by_speed in groups.items():
        for speed, by_ctrl in by_speed.items():
            cells = []
            for c in controllers:
                cell = by_ctrl.get(c, [])
                text = " / ".join(_fmt([r[k] for r in cell], d, spread=False) for k, d in SUMMARY_FIGURES)
                cells.append(text + (" †" if any(not r["completed"] for r in cell) else ""))
            lines.append(f"| {track} | {speed:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: Bootstrap resamples of :func:`bootstrap_ci` (seeded: the same rows give the same interval).
BOOTSTRAP_RESAMPLES = 10_000


def bootstrap_ci(values: Sequence[float], level: float = 0.95, seed: int = 0) -> Tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean of ``values`` and its percentile-bootstrap ``level`` interval.

    With n values the interval is that of the mean of n draws with replacement; with 3 training seeds
    it is coarse (it cannot be wider than the values' range), and is reported as such.
    """
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan, math.nan
    if v.size == 1:
        return float(v[0]), float(v[0]), float(v[0])
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, (BOOTSTRAP_RESAMPLES, v.size))].mean(axis=1)
    a = (1.0 - level) / 2.0
    return float(v.mean()), float(np.quantile(means, a)), float(np.quantile(means, 1.0 - a))


def format_learned(rows: Sequence[Mapping[str, Any]]) -> str:
    """Markdown: each learned agent's max and RMS lateral error as the mean over its training seeds
    (each seed's figure first averaged over the env seeds) with a 95% bootstrap interval; empty
    when no row has a ``model_seed``."""
    learned = [r for r in rows if r.get("model_seed") is not None]
    if not learned:
        return ""
    lines = ["## Learned agents over training seeds: mean [95% bootstrap interval]", "",
             "| track | km/h | agent | seeds | completed | max lateral (m) | RMS lateral (m) |",
             "|:---|---:|:---|---:|---:|---:|---:|"]
    for track, by_speed in _groups(learned).items():
        for speed, by_ctrl in by_speed.items():
            for agent, cell in by_ctrl.items():
                per_seed: Dict[int, List[Mapping[str, Any]]] = {}
                for r in cell:
                    per_seed.setdefault(int(r["model_seed"]), []).append(r)
                figs = []
                for key in ("max_lateral_m", "rms_lateral_m"):
                    m, lo, hi = bootstrap_ci([float(np.mean([r[key] for r in rs])) for rs in per_seed.values()])
                    figs.append(f"{m:.4f} [{lo:.4f}, {hi:.4f}]")
                done = sum(bool(r["completed"]) for r in cell)
                lines.append(f"| {track} | {speed:g} | {agent} | {len(per_seed)} | {done}/{len(cell)} | "
                             + " | ".join(figs) + " |")
    return "\n".join(lines)
