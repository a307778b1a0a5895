"""Benchmark: batched clothoid fits (clothoid/) against the C++ Clothoids library (pyclothoids).

``python -m eval bench clothoid`` times, on the same random problems, the batched
:func:`clothoid.fit_g1` / :func:`clothoid.fit_g2` against ``pyclothoids.Clothoid.G1Hermite`` and
``pyclothoids.SolveG2`` called in a Python loop (one problem per call, as a user would), and
reports microseconds per solve and the ratio ours / C++.  It also times a single-problem
``fit_g2`` call and the controller's call: one batch of candidate end points sharing the start
state.  Timings use ``time.perf_counter``.  The four 2000-problem runs (ours G1, C++ G1, ours G2,
C++ G2) are interleaved and repeated; the table shows the fastest repeat of each (the machine's
cores are shared, so slow repeats are load, not code), the JSON also the medians.  The single
and controller calls report the median of many calls.

Problems ("general"): chord 1-20 m in a random direction, headings relative to the chord uniform
in (-pi, pi), curvatures uniform in [-0.3, 0.3] 1/m; seed fixed.
"""
from __future__ import annotations

import math
import time

import numpy as np

SEED = 20240501


def _problems(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    x0, y0 = rng.uniform(-50.0, 50.0, (2, n))
    d = rng.uniform(1.0, 20.0, n)
    ang = rng.uniform(-math.pi, math.pi, n)
    x1, y1 = x0 + d * np.cos(ang), y0 + d * np.sin(ang)
    t0 = ang + rng.uniform(-math.pi, math.pi, n)
    t1 = ang + rng.uniform(-math.pi, math.pi, n)
    k0, k1 = rng.uniform(-0.3, 0.3, (2, n))
    return x0, y0, t0, k0, x1, y1, t1, k1


def _controller_batch(n: int) -> tuple:
    """A shared start state and n candidate end points along a gently curving path ahead."""
    s = np.linspace(3.0, 15.0, n)
    kr = 0.08  # reference path: an arc of radius 12.5 m
    th = kr * s
    return (0.0, 0.0, 0.05, 0.02, np.sin(th) / kr + 0.3, (1.0 - np.cos(th)) / kr - 0.2, th + 0.05, np.full(n, kr))


def _median_time(fn, repeat: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def run(quick: bool = False) -> dict:
    """Run the benchmark; returns the figures (times in microseconds)."""
    import pyclothoids

    from clothoid import fit_g1, fit_g2

    n = 50 if quick else 2000
    rep = 2 if quick else 7
    rng = np.random.default_rng(SEED)
    x0, y0, t0, k0, x1, y1, t1, k1 = _problems(n, rng)
    rows = list(zip(*(v.tolist() for v in (x0, y0, t0, k0, x1, y1, t1, k1))))

    # ours and C++ interleaved, so that both see the same machine load (2 shared cores here)
    calls = {
        "g1": lambda: fit_g1(x0, y0, t0, x1, y1, t1),
        "g1_cpp": lambda: [pyclothoids.Clothoid.G1Hermite(a, b, c, e, f, g) for a, b, c, _, e, f, g, _ in rows],
        "g2": lambda: fit_g2(x0, y0, t0, k0, x1, y1, t1, k1),
        "g2_cpp": lambda: [pyclothoids.SolveG2(*r) for r in rows],
    }
    times: dict[str, list[float]] = {k: [] for k in calls}
    for fn in calls.values():
        fn()  # warm-up
    for _ in range(rep):
        for key, fn in calls.items():
            t = time.perf_counter()
            fn()
            times[key].append(time.perf_counter() - t)
    best = {k: min(v) for k, v in times.items()}
    med = {k: float(np.median(v)) for k, v in times.items()}
    ok1 = float(np.mean(fit_g1(x0, y0, t0, x1, y1, t1).ok))
    res2 = fit_g2(x0, y0, t0, k0, x1, y1, t1, k1)

    # one problem per call, Python floats (the single-problem path)
    single = rows[0]
    n_single = 200 if quick else 2000
    ts = []
    fit_g2(*single)
    for _ in range(n_single):
        t = time.perf_counter()
        fit_g2(*single)
        ts.append(time.perf_counter() - t)
    single_us = float(np.median(ts)) * 1e6

    # the controller's call: ~50 candidate end points, start state shared (broadcast)
    batch = 50
    ctrl = _controller_batch(batch)
    ctrl_us = _median_time(lambda: fit_g2(*ctrl), 50 if quick else 500) * 1e6
    ctrl_ok = float(np.mean(fit_g2(*ctrl).ok))
    ctrl_cpp = _median_time(
        lambda: [pyclothoids.SolveG2(0.0, 0.0, 0.05, 0.02, a, b, c, d) for a, b, c, d in zip(*(np.asarray(v).tolist() for v in ctrl[4:]))],
        5 if quick else 50,
    ) * 1e6

    return {
        "problems": n,
        "quick": quick,
        "repeats": rep,
        "g1_us_per_solve": best["g1"] / n * 1e6,
        "g1_cpp_us_per_solve": best["g1_cpp"] / n * 1e6,
        "g1_ratio": best["g1"] / best["g1_cpp"],
        "g1_ratio_of_medians": med["g1"] / med["g1_cpp"],
        "g1_ok_fraction": ok1,
        "g2_us_per_solve": best["g2"] / n * 1e6,
        "g2_cpp_us_per_solve": best["g2_cpp"] / n * 1e6,
        "g2_ratio": best["g2"] / best["g2_cpp"],
        "g2_ratio_of_medians": med["g2"] / med["g2_cpp"],
        "g2_median_us_per_solve": med["g2"] / n * 1e6,
        "g2_cpp_median_us_per_solve": med["g2_cpp"] / n * 1e6,
        "g2_ok_fraction": float(np.mean(res2.ok)),
        "g2_newton_iterations_max": int(res2.iterations),
        "g2_single_call_us": single_us,
        "g2_single_call_repeats": n_single,
        "controller_batch_size": batch,
        "controller_batch_call_us": ctrl_us,
        "controller_batch_cpp_loop_us": ctrl_cpp,
        "controller_batch_ok_fraction": ctrl_ok,
    }


def format_table(result: dict) -> str:
    """The figures as a small text table."""
    r = result
    head = (
        f"clothoid fits: {r['problems']} random problems, batched numpy vs pyclothoids (C++) in a Python loop"
        f" (best of {r['repeats']} interleaved repeats)"
    )
    if r.get("quick"):
        head += "  [--quick: smoke run, not a measurement]"
    lines = [
        head,
        f"{'':26s}{'ours us/solve':>15s}{'C++ us/solve':>15s}{'ratio':>8s}{'ours ok':>9s}",
        f"{'G1 (fit_g1)':26s}{r['g1_us_per_solve']:15.2f}{r['g1_cpp_us_per_solve']:15.2f}{r['g1_ratio']:8.2f}"
        f"{r['g1_ok_fraction']:9.3f}",
        f"{'G2 (fit_g2, 3 arcs)':26s}{r['g2_us_per_solve']:15.2f}{r['g2_cpp_us_per_solve']:15.2f}{r['g2_ratio']:8.2f}"
        f"{r['g2_ok_fraction']:9.3f}",
        f"{'  G2, medians':26s}{r['g2_median_us_per_solve']:15.2f}{r['g2_cpp_median_us_per_solve']:15.2f}"
        f"{r['g2_ratio_of_medians']:8.2f}",
        f"G2 single-problem call (floats): {r['g2_single_call_us']:.1f} us (median of {r['g2_single_call_repeats']})",
        f"G2 controller call, {r['controller_batch_size']} end points, shared start: "
        f"{r['controller_batch_call_us']:.0f} us per call (median; C++ loop {r['controller_batch_cpp_loop_us']:.0f} us,"
        f" ok {r['controller_batch_ok_fraction']:.2f})",
    ]
    return "\n".join(lines)
