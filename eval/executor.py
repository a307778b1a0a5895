"""Running a list of runs, serially or over a process pool, with a progress bar.

The result of a run depends only on its :class:`eval.plan.RunSpec`, never on the worker or the
order, so ``jobs`` changes the wall time and nothing else.
"""
from __future__ import annotations

import multiprocessing as mp
import os
from typing import Callable, Optional, Sequence, Tuple

from eval.plan import RunSpec
from eval.runner import EpisodeResult, run_episode


def run_spec(spec: RunSpec) -> Tuple[int, EpisodeResult]:
    """Run one spec; returns ``(spec.index, result)``. A failure names the run that failed."""
    try:
        result = run_episode(spec.controller, spec.track, spec.speed_kph, spec.seed,
                             overrides=spec.overrides, track_label=spec.track_label,
                             controller_kwargs=None if spec.model_seed is None else {"seed": spec.model_seed})
    except Exception as exc:  # a controller bug, not a bad argument (those fail in the plan)
        raise RuntimeError(f"run failed: {spec.controller}{'' if spec.model_seed is None else f' (model seed {spec.model_seed})'} on {spec.track_label} at {spec.speed_kph:g} km/h, "
                           f"seed {spec.seed}: {type(exc).__name__}: {exc}") from exc
    return spec.index, result


def _init_worker() -> None:
    from envs import headless
    headless()


def run_specs(specs: Sequence[RunSpec], on_result: Callable[[RunSpec, EpisodeResult], None], jobs: int = 1,
              progress: bool = True, start_method: Optional[str] = None, desc: str = "compare") -> None:
    """Run every spec and hand each result to ``on_result(spec, result)`` as it arrives.

    Args:
        specs: the runs.
        on_result: called in this process, once per run, in completion order.
        jobs: worker processes (``<= 0``: one per CPU).
        progress: show a tqdm bar.
        start_method: multiprocessing start method for ``jobs > 1``; default ``"fork"`` where the
            platform has it (workers then know controllers registered at run time), else ``"spawn"``.
    """
    from tqdm.auto import tqdm

    jobs = (os.cpu_count() or 1) if jobs <= 0 else int(jobs)
    jobs = max(1, min(jobs, len(specs)))
    by_index = {s.index: s for s in specs}
    if jobs == 1:
        with tqdm(total=len(specs), desc=desc, unit="run", disable=not progress) as bar:
            for spec in specs:
                bar.set_postfix_str(f"{spec.track_label} {spec.speed_kph:g} km/h {spec.controller} seed {spec.seed}")
                on_result(spec, run_spec(spec)[1])
                bar.update()
        return
    method = start_method or ("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with mp.get_context(method).Pool(processes=jobs, initializer=_init_worker) as pool:  # before tqdm's thread
        with tqdm(total=len(specs), desc=desc, unit="run", disable=not progress) as bar:
            for index, result in pool.imap_unordered(run_spec, specs):
                on_result(by_index[index], result)
                bar.update()
