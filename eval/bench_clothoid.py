"""Benchmark: batched clothoid fits (clothoid/) against the C++ Clothoids library.

``python -m eval bench clothoid`` times, on the same random problems, the batched
:func:`clothoid.fit_g1` / :func:`clothoid.fit_g2` against the C++ library called in a Python loop
(one problem per call, as a user would) through both of its Python bindings when installed:
``pyclothoids`` (``Clothoid.G1Hermite``, ``SolveG2``) and the ``Clothoids`` wheel
(``ClothoidCurve.build_G1``, ``G2solve3arc.build``), and reports microseconds per solve and the
ratio ours / C++.  It also times one problem per call, ``fit_g2`` on eight Python floats (for
ours a batch of one: the library has one path), against each binding, interleaved problem by
problem; each problem's time is the fastest of several rounds, and the figure is the median over
500 different problems of each set.  And the controller's call: one batch of candidate end
points sharing the start state.  Timings use ``time.perf_counter``.  The four 2000-problem runs
(ours G1, C++ G1, ours G2, C++ G2) are interleaved and repeated; the table shows the fastest
repeat of each (the machine's cores are shared, so slow repeats are load, not code), the JSON
also the medians.  The controller call reports the median of many calls.

Problems: "general": chord 1-20 m in a random direction, headings relative to the chord uniform
in (-pi, pi), curvatures uniform in [-0.3, 0.3] 1/m; "well-posed" (what a path follower asks):
headings within +-pi/2 of the chord, |kappa| <= 0.2 1/m. Seed fixed.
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


def _anchors() -> dict:
    """The C++ Clothoids library through each Python binding that is installed, one problem per call.

    ``pyclothoids`` (a test extra) wraps every arc in Python objects; the ``Clothoids`` wheel
    (SWIG, ``pip install Clothoids``) is a thinner binding, so it is the faster anchor.
    """
    out = {}
    import pyclothoids

    out["pyclothoids"] = (
        lambda rows: [pyclothoids.Clothoid.G1Hermite(a, b, c, e, f, g) for a, b, c, _, e, f, g, _ in rows],
        lambda rows: [pyclothoids.SolveG2(*r) for r in rows],
    )
    try:
        import Clothoids
    except ImportError:
        return out
    curve, g2 = Clothoids.ClothoidCurve(), Clothoids.G2solve3arc()
    out["Clothoids wheel"] = (
        lambda rows: [curve.build_G1(a, b, c, e, f, g) for a, b, c, _, e, f, g, _ in rows],
        lambda rows: [g2.build(*r) for r in rows],
    )
    return out


def _time_set(name: str, problems: tuple, rep: int, anchors: dict) -> dict:
    """Ours (one batched call) and each anchor (a Python loop), interleaved, on one problem set."""
    from clothoid import fit_g1, fit_g2

    x0, y0, t0, k0, x1, y1, t1, k1 = problems
    n = x0.size
    rows = list(zip(*(v.tolist() for v in problems)))
    calls = {("ours", "g1"): lambda: fit_g1(x0, y0, t0, x1, y1, t1),
             ("ours", "g2"): lambda: fit_g2(x0, y0, t0, k0, x1, y1, t1, k1)}
    for anchor, (g1, g2) in anchors.items():
        calls[(anchor, "g1")] = lambda g1=g1: g1(rows)
        calls[(anchor, "g2")] = lambda g2=g2: g2(rows)
    times = {k: [] for k in calls}
    for fn in calls.values():
        fn()  # warm-up
    for _ in range(rep):
        for key, fn in calls.items():
            t = time.perf_counter()
            fn()
            times[key].append(time.perf_counter() - t)
    res2 = fit_g2(x0, y0, t0, k0, x1, y1, t1, k1)
    out = {"set": name, "problems": n,
           "g1_ok_fraction": float(np.mean(fit_g1(x0, y0, t0, x1, y1, t1).ok)),
           "g2_ok_fraction": float(np.mean(res2.ok)), "g2_newton_iterations_max": int(res2.iterations),
           "us_per_solve": {}, "median_us_per_solve": {}}
    for (who, fit), ts in times.items():
        out["us_per_solve"].setdefault(who, {})[fit] = min(ts) / n * 1e6
        out["median_us_per_solve"].setdefault(who, {})[fit] = float(np.median(ts)) / n * 1e6
    return out


def _single_call_us(problems: tuple, n: int, rounds: int, anchors: dict) -> dict:
    """Median over the first n problems of one fit_g2 call on floats, each problem's time the
    fastest of ``rounds`` rounds (ours and the anchors interleaved, problem by problem)."""
    from clothoid import fit_g2

    rows = list(zip(*(v[:n].tolist() for v in problems)))
    calls = {"ours": lambda r: fit_g2(*r)}
    for name, (_, g2) in anchors.items():
        calls[name] = lambda r, g2=g2: g2([r])
    best = {k: np.full(len(rows), np.inf) for k in calls}
    for fn in calls.values():
        fn(rows[0])  # warm-up
    for _ in range(rounds):
        for i, row in enumerate(rows):
            for key, fn in calls.items():
                t = time.perf_counter()
                fn(row)
                best[key][i] = min(best[key][i], time.perf_counter() - t)
    return {k: float(np.median(v)) * 1e6 for k, v in best.items()}


def _well_posed(n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Path-following problems: headings within +-pi/2 of the chord, |kappa| <= 0.2 1/m."""
    x0, y0, t0, k0, x1, y1, t1, k1 = _problems(n, rng)
    ang = np.arctan2(y1 - y0, x1 - x0)
    t0 = ang + rng.uniform(-0.5 * math.pi, 0.5 * math.pi, n)
    t1 = ang + rng.uniform(-0.5 * math.pi, 0.5 * math.pi, n)
    return x0, y0, t0, 0.2 / 0.3 * k0, x1, y1, t1, 0.2 / 0.3 * k1


def run(quick: bool = False) -> dict:
    """Run the benchmark; returns the figures (times in microseconds)."""
    from clothoid import fit_g2

    n = 50 if quick else 2000
    rep = 2 if quick else 7
    rng = np.random.default_rng(SEED)
    anchors = _anchors()
    general = _problems(n, rng)
    well_posed = _well_posed(n, rng)
    sets = [_time_set("general", general, rep, anchors), _time_set("well-posed", well_posed, rep, anchors)]

    # one problem per call, Python floats (a batch of one), on many different problems
    single = {"general": general, "well-posed": well_posed}
    n_single = 50 if quick else 500
    single_us = {name: _single_call_us(probs, n_single, 2 if quick else 25, anchors) for name, probs in single.items()}

    # the controller's call: ~50 candidate end points, start state shared (broadcast)
    batch = 50
    ctrl = _controller_batch(batch)
    ctrl_us = _median_time(lambda: fit_g2(*ctrl), 50 if quick else 500) * 1e6
    ctrl_rows = [(0.0, 0.0, 0.05, 0.02, a, b, c, d) for a, b, c, d in zip(*(np.asarray(v).tolist() for v in ctrl[4:]))]
    ctrl_anchor_us = {name: _median_time(lambda g2=g2: g2(ctrl_rows), 5 if quick else 50) * 1e6
                      for name, (_, g2) in anchors.items()}

    return {
        "quick": quick,
        "repeats": rep,
        "anchors": list(anchors),
        "sets": sets,
        "g2_single_call_us": single_us,  # {set: {who: median over problems of the fastest round}}
        "g2_single_call_problems": n_single,
        "controller_batch_size": batch,
        "controller_batch_call_us": ctrl_us,
        "controller_batch_anchor_loop_us": ctrl_anchor_us,
        "controller_batch_ok_fraction": float(np.mean(fit_g2(*ctrl).ok)),
    }


def format_table(result: dict) -> str:
    """The figures as a small text table: us per solve, and ours / anchor (< 1: ours is faster)."""
    r = result
    anchors = r["anchors"]
    head = (f"clothoid fits: batched numpy (one call) vs the C++ Clothoids library in a Python loop "
            f"(best of {r['repeats']} interleaved repeats; medians in the JSON)")
    if r.get("quick"):
        head += "  [--quick: smoke run, not a measurement]"
    lines = [head, "| set | fit | ours us/solve | " + " | ".join(f"{a} us/solve | ratio" for a in anchors) + " | ours ok |",
             "|---|---|---|" + "---|---|" * len(anchors) + "---|"]
    for st in r["sets"]:
        us = st["us_per_solve"]
        for fit in ("g1", "g2"):
            cells = " | ".join(f"{us[a][fit]:.2f} | {us['ours'][fit] / us[a][fit]:.2f}" for a in anchors)
            lines.append(f"| {st['set']} ({st['problems']}) | {fit.upper()} | {us['ours'][fit]:.2f} | {cells} | "
                         f"{st[fit + '_ok_fraction']:.3f} |")
    lines.append(f"G2 single-problem call (floats), us: median over {r['g2_single_call_problems']} different problems "
                 "(each the fastest of its interleaved rounds)")
    for name, us in r["g2_single_call_us"].items():
        cells = ", ".join(f"{a} {us[a]:.1f}" for a in anchors)
        lines.append(f"  {name}: ours {us['ours']:.1f} ({cells})")
    anchor_ctrl = ", ".join(f"{a} loop {v:.0f} us" for a, v in r["controller_batch_anchor_loop_us"].items())
    lines += [
        f"G2 controller call, {r['controller_batch_size']} end points, shared start: {r['controller_batch_call_us']:.0f} us"
        f" (median; {anchor_ctrl}; ok {r['controller_batch_ok_fraction']:.2f})",
    ]
    return "\n".join(lines)
