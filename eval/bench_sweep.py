"""Benchmark: a sweep's throughput and per-run overhead, serial vs the local pool vs Ray, and a projection.

The sweep: 100 short runs (pure pursuit on the first 5 % of the ``straight`` track at 15 km/h, 10
delays x 10 seeds with position noise; ``quick``: 12 runs). Measured, one after the other:

- **serial loop (anchor)**: :func:`eval.runner.run_episode` in a plain loop (a fresh env each run):
  what the runs cost with no sweep machinery at all;
- **local, 1 worker** and **local, 2 workers**: :func:`eval.sweep.run_sweep` into a new folder
  (runs stored, runs.csv and runs.parquet written; no figures, whose fixed cost is shown apart);
- **ray, 2 CPUs**: the same on a local Ray cluster started for it (its start shown apart).

Figures: ``wall_s`` (first run sent to report written), throughput ``runs / wall_s``, speedup
``anchor wall / wall`` (goal >= 1.8 for 2 local workers), and the overhead per run beyond the run
itself, ``(wall_s * workers - sum of run_s) / runs`` where ``run_s`` is each run's wall time in its
worker (env included): scheduling, pickling, result I/O and the report, with idle workers at the
end counted against it (goal <= 50 ms for local and Ray).

:func:`simulate` then predicts a 1,000-run sweep on N nodes from per-run times and overheads (see
docs/sweeps.md for the figures and what limits them).
"""
from __future__ import annotations

import argparse
import heapq
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

GOAL_SPEEDUP = 1.8
GOAL_OVERHEAD_S = 0.050
NODES = (1, 2, 4, 8, 16)


def _plan(quick: bool):
    from eval.sweep import plan_sweep

    grid = ["comm_delay_s=0:0.03:0.01"] if quick else ["comm_delay_s=0:0.09:0.01"]
    seeds = range(3) if quick else range(10)
    return plan_sweep(grid, tracks=["straight"], speeds_kph=[15.0], controllers=["pure-pursuit"], seeds=seeds,
                      overrides={"time_limit_factor": 0.05, "position_noise_std": 0.02})


def _row(name: str, workers: int, runs: int, wall: float, run_s: Sequence[float], anchor_wall: float,
         **extra: Any) -> Dict[str, Any]:
    total = float(np.sum(run_s))
    return {"executor": name, "workers": workers, "runs": runs, "wall_s": wall, "sum_run_s": total,
            "throughput_runs_per_s": runs / wall, "speedup": anchor_wall / wall,
            "overhead_per_run_s": (wall * workers - total) / runs, **extra}


def simulate(run_times_s: Sequence[float], workers: int, overhead_s: float = 0.0, driver_s: float = 0.0,
             startup_s: float = 0.0, batch: int = 1) -> float:
    """Predicted wall time (s) of a sweep: a list scheduler over ``workers`` identical workers.

    Runs go out in the batches of :func:`eval.executor.batches` (``batch`` runs at most, strided,
    as the Ray executor sends them), each to the worker that frees first; a batch costs the sum of
    its ``run_times_s`` plus ``overhead_s`` per run (scheduling and transfer, s). The
    driver stores results one at a time at ``driver_s`` each (result I/O, s), so it caps throughput
    at ``1 / driver_s``. ``startup_s`` (cluster start or join) comes first.
    """
    from eval.executor import batches

    times = [float(t) for t in run_times_s]
    free = [0.0] * max(1, int(workers))
    heapq.heapify(free)
    ends = []
    for chunk in batches(times, batch):
        start = heapq.heappop(free)
        end = start + sum(chunk) + overhead_s * len(chunk)
        heapq.heappush(free, end)
        ends.append((end, len(chunk)))
    driver = 0.0
    for end, n in sorted(ends):
        driver = max(driver, end) + driver_s * n
    return startup_s + driver


def project(run_times_s: Sequence[float], runs: int = 1000, nodes: Sequence[int] = NODES, cpus_per_node: int = 2,
            overhead_s: float = 0.0, driver_s: float = 0.0, startup_s: float = 0.0,
            batch: Optional[int] = None) -> List[Dict[str, Any]]:
    """:func:`simulate` for ``runs`` runs (``run_times_s`` repeated in order to that count) on each
    node count, with the bounds that limit it: the work over the CPUs, the largest run, the driver's
    result I/O (all s)."""
    from eval.executor import default_batch

    base = [float(t) for t in run_times_s]
    times = [base[i % len(base)] for i in range(runs)]
    out = []
    for n in nodes:
        workers = n * cpus_per_node
        size = batch or default_batch(runs, workers)
        wall = simulate(times, workers, overhead_s, driver_s, startup_s, size)
        out.append({"nodes": n, "cpus": workers, "runs": runs, "batch": size, "wall_s": wall,
                    "work_bound_s": startup_s + sum(times) / workers + overhead_s * runs / workers,
                    "largest_run_s": max(times), "driver_bound_s": driver_s * runs})
    return out


def _time_result_io(n: int = 50) -> float:
    """Seconds to store one run's record (the driver's result I/O), median of ``n`` atomic writes."""
    from eval import io

    record = {"format": 1, "id": "x" * 20, "status": "ok", "spec": {"point": {"comm_delay_s": 0.1}},
              "row": {f"metric_{i}": 0.123456789 * i for i in range(30)}, "run_s": 0.1, "worker": "host:1"}
    with tempfile.TemporaryDirectory() as tmp:
        times = []
        for i in range(n):
            t0 = time.perf_counter()
            io.write_json(Path(tmp) / f"{i}.json", record)
            times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(quick: bool = False, ray: bool = True) -> dict:
    """Measure the sweep of the module docstring; ``quick`` runs 12 runs instead of 100."""
    from eval.runner import run_episode
    from eval.sweep import run_sweep

    plan = _plan(quick)
    n = len(plan.runs)
    rows = []
    t0 = time.perf_counter()
    anchor_times = []
    for r in plan.runs:
        t1 = time.perf_counter()
        run_episode(r.controller, r.track, r.speed_kph, r.seed, overrides=r.overrides, track_label=r.track_label)
        anchor_times.append(time.perf_counter() - t1)
    anchor_wall = time.perf_counter() - t0
    rows.append(_row("serial loop (anchor)", 1, n, anchor_wall, anchor_times, anchor_wall))
    figures_s = None
    configs = [("local, 1 worker", "local", 1), ("local, 2 workers", "local", 2)]
    if ray:
        import importlib.util
        if importlib.util.find_spec("ray") is not None:
            configs.append(("ray, 2 CPUs (local cluster)", "ray", 2))
    for name, executor, jobs in configs:
        extra: Dict[str, Any] = {}
        if executor == "ray":
            from eval.executor import connect_ray
            t1 = time.perf_counter()
            ray_mod = connect_ray(None, num_cpus=jobs)
            extra["startup_s"] = time.perf_counter() - t1
            # start and warm one worker per CPU (they import the project), a fixed cost shown apart
            from eval.executor import _run_batch
            from eval.sweep import execute_run
            warm = ray_mod.remote(num_cpus=1)(_run_batch)
            ray_mod.get([warm.remote(execute_run, []) for _ in range(jobs)])
            extra["warmup_s"] = time.perf_counter() - t1 - extra["startup_s"]
        try:
            with tempfile.TemporaryDirectory() as tmp:
                res = run_sweep(plan, Path(tmp) / "sweep", executor=executor, jobs=jobs, figures=False,
                                progress=False)
                wall = res.timings["run_wall_s"] + res.timings["report_s"]
                rows.append(_row(name, jobs, n, wall, [r["run_s"] for r in res.rows], anchor_wall,
                                 failed=len(res.failed), **extra))
                if figures_s is None and not quick:  # the report's figures, once: a fixed cost per sweep
                    from eval.sweep import write_report
                    t1 = time.perf_counter()
                    write_report(plan, res.rows, Path(tmp) / "sweep", [], 0, n, figures=True)
                    figures_s = time.perf_counter() - t1
        finally:
            if executor == "ray":
                ray_mod.shutdown()
    driver_s = _time_result_io(10 if quick else 50)
    by_name = {r["executor"]: r for r in rows}
    ray_row = next((r for r in rows if r["executor"].startswith("ray")), None)
    over = max(0.0, (ray_row or by_name["local, 2 workers"])["overhead_per_run_s"])
    projection = project(anchor_times, runs=1000, nodes=NODES, cpus_per_node=2, overhead_s=over,
                         driver_s=driver_s, startup_s=(ray_row or {}).get("startup_s", 0.0) + (ray_row or {}).get("warmup_s", 0.0))
    import os
    return {"runs": n, "track": "straight", "speed_kph": 15.0, "controller": "pure-pursuit",
            "mean_run_s": float(np.mean(anchor_times)), "goal_speedup": GOAL_SPEEDUP,
            "goal_overhead_s": GOAL_OVERHEAD_S, "rows": rows, "figures_s": figures_s, "result_io_s": driver_s,
            "load_average": list(os.getloadavg()), "cpus": os.cpu_count(), "projection": projection,
            "projection_overhead_s": over}


def format_table(result: dict) -> str:
    lines = [f"Sweep of {result['runs']} short runs ({result['controller']} on {result['track']!r} at "
             f"{result['speed_kph']:g} km/h, mean run {result['mean_run_s'] * 1e3:.0f} ms) on {result['cpus']} CPUs, "
             f"load average {result['load_average'][0]:.2f} at the end. Goals: speedup >= {result['goal_speedup']:g} "
             f"with 2 local workers; overhead <= {result['goal_overhead_s'] * 1e3:g} ms per run "
             "(overhead = (wall x workers - sum of run times) / runs).",
             "| executor | workers | wall (s) | runs/s | speedup vs serial loop | overhead per run (ms) | goal | "
             "start (s) |",
             "|---|---:|---:|---:|---:|---:|---|---:|"]
    for r in result["rows"]:
        if r["executor"].startswith("serial"):
            goal = "anchor"
        elif r["workers"] == 2 and r["executor"].startswith("local"):
            goal = (f"speedup {'met' if r['speedup'] >= result['goal_speedup'] else 'NOT met'}, overhead "
                    f"{'met' if r['overhead_per_run_s'] <= result['goal_overhead_s'] else 'NOT met'}")
        else:
            goal = f"overhead {'met' if r['overhead_per_run_s'] <= result['goal_overhead_s'] else 'NOT met'}"
        start = f"{r['startup_s']:.1f} + {r['warmup_s']:.1f}" if "startup_s" in r else ""
        lines.append(f"| {r['executor']} | {r['workers']} | {r['wall_s']:.2f} | {r['throughput_runs_per_s']:.1f} | "
                     f"{r['speedup']:.2f} | {r['overhead_per_run_s'] * 1e3:.1f} | {goal} | {start} |")
    if result.get("figures_s") is None:
        lines.append("A local Ray cluster's start + its workers' warm-up (imports): the start column; not in the overhead.")
    else:
        lines.append(f"Fixed per-sweep costs, not in the overhead: the figures {result['figures_s']:.2f} s; "
                     "a local Ray cluster's start + its workers' warm-up (imports): the start column.")
    lines += ["", f"Projection of 1,000 such runs (list scheduler, {result['projection_overhead_s'] * 1e3:.1f} ms "
                  f"overhead per run, {result['result_io_s'] * 1e3:.2f} ms result I/O per run at the driver):",
              "| nodes (2 CPUs each) | batch | predicted wall (s) | work / CPUs (s) | largest run (s) | driver I/O (s) |",
              "|---:|---:|---:|---:|---:|---:|"]
    for p in result["projection"]:
        lines.append(f"| {p['nodes']} | {p['batch']} | {p['wall_s']:.1f} | {p['work_bound_s']:.1f} | "
                     f"{p['largest_run_s']:.2f} | {p['driver_bound_s']:.2f} |")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m eval.bench_sweep --project RUNS_CSV [--runs 1000] [--nodes 1 2 4] [--cpus-per-node 16]
    [--overhead-ms 5] [--io-ms 1] [--startup-s 10] [--column cpu_s|run_s]``: the projection
    (:func:`project`) from a finished sweep's run times."""
    import pandas as pd

    parser = argparse.ArgumentParser(prog="python -m eval.bench_sweep", description=main.__doc__)
    parser.add_argument("--project", required=True, metavar="RUNS_CSV", help="a sweep's report/runs.csv")
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--nodes", type=int, nargs="+", default=list(NODES))
    parser.add_argument("--cpus-per-node", type=int, default=2)
    parser.add_argument("--overhead-ms", type=float, default=5.0, help="per-run overhead (ms); bench sweep measures it")
    parser.add_argument("--io-ms", type=float, default=1.0, help="driver's result I/O per run (ms)")
    parser.add_argument("--startup-s", type=float, default=0.0, help="cluster start or join (s)")
    parser.add_argument("--column", choices=("cpu_s", "run_s"),
                        help="which time of each run to use; default: cpu_s where every run has it, else run_s")
    args = parser.parse_args(argv)
    df = pd.read_csv(args.project)
    ok = df[df["status"] == "ok"]
    # the CPU time of a run is what a dedicated CPU takes; the wall time also counts a loaded machine's waits
    column = args.column or ("cpu_s" if "cpu_s" in ok and ok["cpu_s"].notna().all() else "run_s")
    times = ok[column].to_numpy(dtype=float) if column in ok else np.array([])
    if not times.size or not np.all(np.isfinite(times)):
        parser.error(f"{args.project} has no finished runs with a {column}")
    rows = project(times, args.runs, args.nodes, args.cpus_per_node, args.overhead_ms / 1e3, args.io_ms / 1e3,
                   args.startup_s)
    print(f"{args.runs} runs, drawn in order from the {times.size} run times ({column}) of {args.project} "
          f"(mean {times.mean():.2f} s, largest {times.max():.2f} s); {args.overhead_ms:g} ms overhead and "
          f"{args.io_ms:g} ms driver I/O per run; start {args.startup_s:g} s")
    print(f"| nodes ({args.cpus_per_node} CPUs each) | batch | predicted wall (s) | work / CPUs (s) | largest run (s) "
          "| driver I/O (s) |")
    print("|---:|---:|---:|---:|---:|---:|")
    for p in rows:
        print(f"| {p['nodes']} | {p['batch']} | {p['wall_s']:.1f} | {p['work_bound_s']:.1f} | {p['largest_run_s']:.2f} "
              f"| {p['driver_bound_s']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
