"""Benchmark: building a track from a large waypoint file, beside the method of before.

The track: a smooth road sampled every 0.25 m (a 100 Hz satellite-navigation log at 90 km/h),
its curvature a sum of three sines (at most 0.023 1/m), each coordinate with 2 cm of Gaussian
noise, written as a track CSV file. Ours is ``make_track(file)`` as a user calls it (parsing,
the smoothing spline with its penalty chosen by GCV, resampling at 0.25 m, curvature), with the
file cache bypassed. The anchor is the implementation of before on the same file in the same
run: ``envs.path.EXACT_GCV_MAX_POINTS`` raised above the size, so that scipy's
``make_smoothing_spline`` chooses the penalty by GCV over all points, which is what every size
did before. Up to 2000 points the two are the same code, so the paths are bit-identical; above
it the table gives how far apart they are (the largest |dx|, |dy| from each of our samples to
the nearest point of the path of before, and |d kappa| there). The anchor runs only on the sizes
it can do in reasonable time (1e3 and 1e4 points; the issue measured 256 s for 1e5). The goal:
a million points in at most 10 s.

The shipped circuits are checked too: ours and the anchor build them identically.

Run it with ``python -m eval bench tracks`` (``--quick``: 300 and 2500 points, a smoke run).
"""
from __future__ import annotations

import os
import statistics
import tempfile
import time
from contextlib import contextmanager
from typing import Dict, Iterator, List

import numpy as np

GOAL_S = 10.0
GOAL_POINTS = 1_000_000
STEP_M = 0.25
NOISE_M = 0.02


def road_points(n: int, seed: int = 0) -> np.ndarray:
    """(n, 2) waypoints (m) of the benchmark road: 0.25 m apart, 2 cm noise, seeded."""
    s = np.arange(n) * STEP_M
    kappa = 0.010 * np.sin(s / 300.0) + 0.008 * np.sin(s / 77.0 + 1.0) + 0.005 * np.sin(s / 31.0 + 2.0)
    heading = np.cumsum(kappa) * STEP_M
    pts = np.column_stack([np.cumsum(np.cos(heading)), np.cumsum(np.sin(heading))]) * STEP_M
    return pts + np.random.default_rng(seed).normal(0.0, NOISE_M, pts.shape)


@contextmanager
def _method_of_before() -> Iterator[None]:
    """Scipy's GCV over all points at every size, as before (``EXACT_GCV_MAX_POINTS`` raised)."""
    from envs import path

    saved = path.EXACT_GCV_MAX_POINTS
    path.EXACT_GCV_MAX_POINTS = 1 << 62
    try:
        yield
    finally:
        path.EXACT_GCV_MAX_POINTS = saved


def _build(file: str):
    from envs.tracks import _csv_track

    t0 = time.perf_counter()
    p = _csv_track.__wrapped__(file, os.path.getmtime(file))  # make_track(file) without its cache
    return p, time.perf_counter() - t0


def _difference(ours, anchor) -> Dict[str, float]:
    """How far ``ours`` lies from ``anchor``: the largest |dx|, |dy| (m) from each of our samples to
    its nearest point on the anchor path, and |d kappa| (1/m) there; "identical" if the arrays are."""
    identical = (len(ours) == len(anchor) and all(np.array_equal(getattr(ours, a), getattr(anchor, a))
                                                  for a in ("s", "x", "y", "heading", "curvature")))
    dx, dy, dk = np.zeros(len(ours)), np.zeros(len(ours)), np.zeros(len(ours))
    if not identical:
        scale = anchor.length / ours.length
        for i, (s, x, y, k) in enumerate(zip(ours.s, ours.x, ours.y, ours.curvature)):
            foot = anchor.project(x, y, s_hint=s * scale)  # local: never a far part of the path
            fx, fy, _, fk = anchor.interpolate(min(max(foot.s, 0.0), anchor.length))  # not its tangent extensions
            dx[i], dy[i], dk[i] = x - fx, y - fy, k - fk
    return {"max_dx_m": float(np.max(np.abs(dx))), "max_dy_m": float(np.max(np.abs(dy))),
            "max_dkappa": float(np.max(np.abs(dk))), "identical": bool(identical)}


def run(quick: bool = False) -> dict:
    """Time ours (median and range of the repeats) and the anchor; ``quick``: tiny sizes, a smoke run."""
    sizes = (300, 2500) if quick else (1_000, 10_000, 100_000, 1_000_000)
    anchor_sizes = sizes[:2]
    repeats = 1 if quick else 3
    rows: List[dict] = []
    from envs.path import ReferencePath

    ReferencePath.from_waypoints(road_points(50))  # warm up: scipy's modules are imported on first use
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            file = os.path.join(tmp, f"road-{n}.csv")
            np.savetxt(file, road_points(n), delimiter=",", fmt="%.4f", header="x_m,y_m", comments="")
            times = []
            for _ in range(repeats):
                ours, dt = _build(file)
                times.append(dt)
            row = {"points": n, "samples": len(ours), "length_m": ours.length,
                   "ours_s": statistics.median(times), "ours_min_s": min(times), "ours_max_s": max(times)}
            if n in anchor_sizes:
                with _method_of_before():
                    anchor_times = []
                    for _ in range(repeats if n <= 1_000 else 1):
                        anchor, dt = _build(file)
                        anchor_times.append(dt)
                row.update(anchor_s=statistics.median(anchor_times), **_difference(ours, anchor))
            rows.append(row)
    circuits = []
    if not quick:
        from envs.tracks import CIRCUITS_DIR

        for file in sorted(CIRCUITS_DIR.glob("*.csv")):
            ours, dt = _build(str(file))
            with _method_of_before():
                anchor, dt_anchor = _build(str(file))
            circuits.append({"track": file.stem, "points": len(ours), "ours_s": dt, "anchor_s": dt_anchor,
                             **_difference(ours, anchor)})
    big = [r for r in rows if r["points"] == GOAL_POINTS]
    return {"quick": quick, "rows": rows, "circuits": circuits, "goal_s": GOAL_S, "goal_points": GOAL_POINTS,
            "goal_met": bool(big) and big[0]["ours_s"] <= GOAL_S}


def format_table(result: dict) -> str:
    lines = ["building a track from a waypoint file: make_track(file), ours beside the method of before "
             "(scipy's GCV over all points)"
             + (" [QUICK: smoke run, not a measurement]" if result.get("quick") else ""),
             "",
             f"| {'points':>9} | {'samples':>9} | {'ours (s), median [min-max]':>27} | {'before (s)':>10} | "
             f"{'max |dx| (m)':>12} | {'max |dy| (m)':>12} | {'max |dkappa| (1/m)':>18} |",
             f"|{'-' * 11}|{'-' * 11}|{'-' * 29}|{'-' * 12}|{'-' * 14}|{'-' * 14}|{'-' * 20}|"]
    for r in result["rows"]:
        ours = f"{r['ours_s']:.2f} [{r['ours_min_s']:.2f}-{r['ours_max_s']:.2f}]"
        if "anchor_s" in r:
            before = f"{r['anchor_s']:.2f}"
            diff = ("identical", "identical", "identical") if r["identical"] else (
                f"{r['max_dx_m']:.2e}", f"{r['max_dy_m']:.2e}", f"{r['max_dkappa']:.2e}")
        else:
            before, diff = "not run", ("", "", "")
        lines.append(f"| {r['points']:>9,} | {r['samples']:>9,} | {ours:>27} | {before:>10} | {diff[0]:>12} | "
                     f"{diff[1]:>12} | {diff[2]:>18} |")
    for c in result["circuits"]:
        same = "bit-identical" if c["identical"] else f"max |dx| {c['max_dx_m']:.2e} m, |dkappa| {c['max_dkappa']:.2e}"
        lines.append(f"circuit {c['track']}: ours {c['ours_s']:.2f} s, before {c['anchor_s']:.2f} s, paths {same}")
    big = [r for r in result["rows"] if r["points"] == result["goal_points"]]
    if big:
        lines.append(f"{result['goal_points']:,} points: {big[0]['ours_s']:.2f} s against the goal of "
                     f"<= {result['goal_s']:.0f} s ({'met' if result['goal_met'] else 'not met'})")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(format_table(run()))
