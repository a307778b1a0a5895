"""The comparison: every controller on every track and speed, scored as in the paper's Table 1.

``python -m eval compare [--track T ...] [--speeds 10 15 20] [--controllers ...] [--seeds N]
[--jobs J] [--out DIR] [--set key=value ...]``

Each run is one episode of ``lane-following-v0`` at a speed limit, driven by one controller from one
seed (:func:`eval.runner.run_episode`). The pieces, each in its own module:

- :mod:`eval.plan`: check the arguments and list the runs (bad input fails here, exit status 2);
- :mod:`eval.executor`: run them, serially or over ``--jobs`` processes (same results either way);
- :mod:`eval.outputs`: the output folder (results.json, results.csv, table.md, traces/, figures/),
  written as one set;
- :mod:`eval.table`: the paper's Table 1 layout; :mod:`eval.figures`: its Figs. 8-10 layout.

A run that leaves the road (the env terminates with ``completed`` false) is a result: its figures
are over the samples up to the exit.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import envs
from eval import metrics, outputs
from eval.executor import check_jobs, run_specs
from eval.plan import (DEFAULT_SPEEDS_KPH, DEFAULT_TRACKS, MAX_SEEDS, Plan, RunSpec, TrackSpec, parse_overrides,
                       plan_comparison)
from eval.runner import TRACE_COLUMNS, EpisodeResult, row_fields
from eval.table import format_table

DEFAULT_OUT_DIR = "results/compare"


def run_comparison(tracks: Sequence[TrackSpec] = DEFAULT_TRACKS,
                   speeds_kph: Sequence[float] = DEFAULT_SPEEDS_KPH,
                   controllers: Optional[Sequence[str]] = None,
                   seeds: Sequence[int] = (0,),
                   jobs: int = 1,
                   out_dir: Union[str, Path, None] = DEFAULT_OUT_DIR,
                   overrides: Optional[Mapping[str, Any]] = None,
                   figures: bool = True,
                   progress: bool = True,
                   start_method: Optional[str] = None,
                   model_seeds: Optional[Sequence[int]] = None) -> List[Dict[str, Any]]:
    """Run every track x speed x controller (x model seed) x seed and write the outputs to ``out_dir``.

    Args:
        tracks: names (:func:`envs.available_tracks`), CSV paths, (N, 2) arrays or ``(label, array)`` pairs.
        speeds_kph: speed limits (km/h).
        controllers: controller names; ``None`` for every one that builds now.
        seeds: env seeds; each run of a cell is ``env.reset(seed=seed)``.
        jobs: worker processes (``<= 0``: one per CPU). Results do not depend on it.
        out_dir: where the outputs go (:mod:`eval.outputs`); ``None`` writes nothing.
        overrides: further env config keys (not ``track`` or ``speed_limit_kph``).
        figures: also draw the PNG figures.
        progress: show a tqdm bar across runs.
        start_method: multiprocessing start method for ``jobs > 1`` (:func:`eval.executor.run_specs`).
        model_seeds: the training seeds of the learned agents' models (default: every shipped one).

    Returns:
        The rows of results.json, in the order track, speed, controller, seed.

    Raises:
        ValueError: for a bad track, speed, controller, seed, config key or output folder, before any run.
    """
    plan = plan_comparison(tracks, speeds_kph, controllers, seeds, overrides, model_seeds)
    if out_dir is not None:
        outputs.check_out_dir(out_dir)
    return execute(plan, jobs=jobs, out_dir=out_dir, figures=figures, progress=progress,
                   start_method=start_method)


def execute(plan: Plan, jobs: int = 1, out_dir: Union[str, Path, None] = DEFAULT_OUT_DIR,
            figures: bool = True, progress: bool = True,
            start_method: Optional[str] = None) -> List[Dict[str, Any]]:
    """Run a :class:`eval.plan.Plan` and write its outputs (as one set) to ``out_dir``."""
    if out_dir is None:
        return _run(plan, None, jobs, figures, progress, start_method)
    with outputs.OutputFolder(out_dir) as folder:
        rows = _run(plan, folder, jobs, figures, progress, start_method)
        folder.commit()
    return rows


def _run(plan: Plan, folder: Optional[outputs.OutputFolder], jobs: int, figures: bool, progress: bool,
         start_method: Optional[str]) -> List[Dict[str, Any]]:
    specs, first_seed = plan.specs, plan.seeds[0]
    results: Dict[int, EpisodeResult] = {}

    first_model = {name: seeds[0] for name, seeds in plan.model_seeds.items()}

    def first(spec: RunSpec) -> bool:  # the runs whose traces the figures draw
        return spec.seed == first_seed and spec.model_seed == first_model.get(spec.controller)

    def collect(spec: RunSpec, result: EpisodeResult) -> None:
        name = outputs.trace_name(spec.track_label, spec.speed_kph, spec.controller, spec.seed, spec.model_seed)
        result.row["trace"] = f"traces/{name}"
        if folder is not None:
            outputs.write_trace(folder, name, result.trace,
                                f"{spec.controller} on {spec.track_label} at {spec.speed_kph:g} km/h, seed {spec.seed}")
        if not first(spec):
            result.trace = {}  # only the first seed's (and model seed's) traces are kept, for the figures
        results[spec.index] = result

    run_specs(specs, collect, jobs=jobs, progress=progress, start_method=start_method)
    from eval.bound import annotate
    rows = [annotate(results[s.index].row, s.track, s.overrides) for s in specs]
    rows = [{k: r.get(k) for k in row_fields()} for r in rows]  # the documented field order
    if folder is None:
        return rows
    labels = [label for label, _ in plan.tracks]
    meta = {"env_id": envs.ENV_ID, "tracks": labels, "speeds_kph": plan.speeds_kph,
            "controllers": plan.controllers, "seeds": plan.seeds, "overrides": plan.overrides,
            "model_seeds": plan.model_seeds,
            "trace_columns": list(TRACE_COLUMNS), "timing_fields": list(metrics.TIMING_METRICS)}
    outputs.write_results(folder, rows, meta, row_fields(), list(plan.overrides), format_table(rows, plan.overrides))
    kept: List[Tuple[RunSpec, EpisodeResult]] = [(s, results[s.index]) for s in specs if first(s)]
    for label in labels:
        first = next((r for s, r in kept if s.track_label == label), None)
        if first is not None:
            outputs.write_reference(folder, label, first.reference, first_seed)
    if figures:
        from eval.figures import write_figures
        write_figures(folder, kept, plan.speeds_kph, plan.controllers)
    return rows


# --------------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``compare`` subcommand's options; sets ``func`` so that ``args.func(args)`` runs it."""
    from envs import available_tracks

    parser.description = "Compare lateral controllers on tracks and speed limits (the paper's Table 1, Figs. 8-10)."
    parser.add_argument("--track", dest="tracks", nargs="+", action="extend", metavar="T",
                        help=f"track names ({', '.join(available_tracks())}) or CSV paths; default: paper")
    parser.add_argument("--speeds", nargs="+", metavar="KPH", help="speed limits in km/h; default: 10 15 20")
    parser.add_argument("--controllers", nargs="+", metavar="NAME",
                        help="controller names; default: all that build now (the learned agents once their models exist)")
    parser.add_argument("--seeds", type=int, default=1, metavar="N",
                        help="run seeds 0..N-1 (they differ through the env's noise keys or the random track); "
                             "default: 1")
    parser.add_argument("--first-seed", type=int, default=0, metavar="K",
                        help="run seeds K..K+N-1 instead (e.g. 2000000 for random roads no training run drew); "
                             "default: 0")
    parser.add_argument("--model-seeds", type=int, nargs="+", metavar="S",
                        help="training seeds of the learned agents' models; default: every shipped one")
    parser.add_argument("--jobs", type=int, default=1, metavar="J",
                        help="worker processes (0: one per CPU); results do not depend on it; default: 1")
    parser.add_argument("--out", default=DEFAULT_OUT_DIR, metavar="DIR",
                        help="output folder (new, empty, or a previous comparison's, which is replaced); "
                             "default: results/compare/ (beside the other commands' outputs in results/)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="env config override, value parsed as JSON when possible (repeatable)")
    parser.add_argument("--start-method", choices=("fork", "spawn", "forkserver"),
                        help="how --jobs starts its workers; default: fork where available, else spawn")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=main, parser=parser)


def main(args: argparse.Namespace) -> int:
    """Run ``python -m eval compare`` from parsed arguments; bad arguments exit 2 before any run."""
    try:
        check_jobs(args.jobs)
        if not 1 <= args.seeds <= MAX_SEEDS:
            raise ValueError(f"--seeds must be in [1, {MAX_SEEDS}], got {args.seeds}")
        if args.first_seed < 0:
            raise ValueError(f"--first-seed must be >= 0, got {args.first_seed}")
        outputs.check_out_dir(args.out)
        plan = plan_comparison(tracks=args.tracks or DEFAULT_TRACKS,
                               speeds_kph=args.speeds or DEFAULT_SPEEDS_KPH,
                               controllers=args.controllers,
                               seeds=range(args.first_seed, args.first_seed + args.seeds),
                               overrides=parse_overrides(args.overrides), model_seeds=args.model_seeds)
    except ValueError as exc:
        args.parser.error(str(exc))  # prints usage and the message, exits with status 2
    t0 = time.perf_counter()
    rows = execute(plan, jobs=args.jobs, out_dir=args.out, figures=not args.no_figures,
                   progress=not args.no_progress, start_method=args.start_method)
    print(format_table(rows, plan.overrides))
    print(f"{len(rows)} runs in {time.perf_counter() - t0:.1f} s; outputs in {args.out}", file=sys.stderr)
    return 0
