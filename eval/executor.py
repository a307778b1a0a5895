"""Running many runs: serially, over a process pool on this machine, or on a Ray cluster.

The result of a run depends only on its spec, never on the worker, the executor or the order, so
the executor and ``jobs`` change the wall time and nothing else. Two layers:

- :func:`map_unordered` is the one place tasks are spread over workers: ``fn(task)`` for every task,
  yielded in completion order, by the ``"local"`` executor (in this process for ``jobs == 1``,
  else a :class:`concurrent.futures.ProcessPoolExecutor`, whose killed worker raises
  ``BrokenProcessPool`` instead of hanging) or the ``"ray"`` executor (Ray imported only then;
  tasks sent in strided batches, :func:`batches`, to amortize Ray's per-task cost).
- :func:`run_specs` runs a comparison's :class:`eval.plan.RunSpec` s through it with a progress bar.

Workers keep one env per full env config (:func:`cached_env`, at most :data:`ENV_CACHE_SIZE`):
:func:`eval.runner.run_episode` re-configures and resets it from the run's seed, so a reused env
gives the same numbers as a fresh one (``tests/test_sweep.py`` checks it).
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import numbers
import os
import socket
import threading
from collections import OrderedDict
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

from eval.plan import RunSpec
from eval.runner import EpisodeResult, env_config, run_episode

EXECUTORS = ("local", "ray")
#: Envs a worker keeps (one per full env config), least recently used dropped first.
ENV_CACHE_SIZE = 8
#: Seconds :func:`connect_ray` waits for a cluster before giving up with an error.
DEFAULT_CONNECT_TIMEOUT_S = 15.0

_ENV_CACHE: "OrderedDict[str, Any]" = OrderedDict()


def cached_env(track: Any, speed_kph: float, overrides: Optional[Mapping[str, Any]] = None):
    """This process's env for the full config (track, speed limit in km/h, overrides), made once.

    The caller passes it to :func:`eval.runner.run_episode`, which re-configures and resets it, so
    reuse changes the time of a run and not its numbers.
    """
    import gymnasium as gym

    import envs

    config = env_config(track, speed_kph, overrides)
    key = json.dumps(config, sort_keys=True, default=lambda v: getattr(v, "tolist", lambda: str(v))())
    env = _ENV_CACHE.get(key)
    if env is None:
        env = gym.make(envs.ENV_ID, config=config)
        _ENV_CACHE[key] = env
        while len(_ENV_CACHE) > ENV_CACHE_SIZE:
            _ENV_CACHE.popitem(last=False)[1].close()
    else:
        _ENV_CACHE.move_to_end(key)
    return env


def run_spec(spec: RunSpec) -> Tuple[int, EpisodeResult]:
    """Run one spec; returns ``(spec.index, result)``. A failure names the run that failed."""
    try:
        result = run_episode(spec.controller, spec.track, spec.speed_kph, spec.seed,
                             overrides=spec.overrides, track_label=spec.track_label,
                             controller_kwargs=None if spec.model_seed is None else {"seed": spec.model_seed})
    except Exception as exc:  # a controller bug, not a bad argument (those fail in the plan)
        model = "" if spec.model_seed is None else f" (model seed {spec.model_seed})"
        raise RuntimeError(f"run failed: {spec.controller}{model} on {spec.track_label} at {spec.speed_kph:g} km/h, "
                           f"seed {spec.seed}: {type(exc).__name__}: {exc}") from exc
    return spec.index, result


def _init_worker() -> None:
    from envs import headless
    headless()


def _run_batch(fn: Callable[[Any], Any], batch: Sequence[Any]) -> List[Any]:
    """``[fn(task) for task in batch]`` in a (Ray) worker, headless."""
    _init_worker()
    return [fn(task) for task in batch]


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: pending tasks cancelled, running workers terminated (not waited for)."""
    stop = getattr(pool, "terminate_workers", None)  # Python >= 3.14
    if stop is not None:
        stop()
        return
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _local_map(fn: Callable[[Any], Any], tasks: Sequence[Any], jobs: int,
               start_method: Optional[str]) -> Iterator[Any]:
    """The local executor; the pool (if any) is started here, before the caller starts any thread."""
    if jobs == 1:
        return (fn(task) for task in tasks)
    method = start_method or ("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context(method), initializer=_init_worker)
    todo = iter(tasks)
    # a bounded window of submitted tasks: an interruption cancels only what was sent
    pending = {pool.submit(fn, task) for _, task in zip(range(4 * jobs), todo)}
    return _drain(pool, pending, todo, fn)


def _drain(pool: ProcessPoolExecutor, pending: set, todo: Iterator[Any], fn: Callable[[Any], Any]) -> Iterator[Any]:
    try:
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                for task in todo:
                    pending.add(pool.submit(fn, task))
                    break
                yield fut.result()
    except BaseException:
        _terminate(pool)
        raise
    finally:
        if not pending:
            pool.shutdown(wait=True)


def _gcs_address(address: str) -> Optional[Tuple[str, int]]:
    """``(host, port)`` of an explicit Ray address (``host:port`` or ``ray://host:port``), else None."""
    text = address.split("://", 1)[-1]
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        return None
    return host.strip("[]") or "127.0.0.1", int(port)


#: The longest a sweep waits to join a Ray cluster (s; ``--connect-timeout``).
MAX_CONNECT_TIMEOUT_S = 3600.0


def connect_ray(address: Optional[str] = None, num_cpus: Optional[int] = None,
                timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S):
    """Import Ray and connect to it; returns the ``ray`` module.

    Args:
        address: ``None`` starts a local cluster (``num_cpus`` CPUs, default all); ``"auto"`` joins
            the cluster running on this node (``ray start``); ``"host:port"`` joins that one.
        num_cpus: CPUs of a local cluster (ignored when joining one).
        timeout_s: the most seconds to wait when joining: an explicit address whose port does not
            answer within it, or a connection that has not completed within it, is an error, not a
            hang. (Starting a local cluster is not bounded by it: Ray's processes must be started
            from this thread, and Ray bounds its own start.)

    Raises:
        ValueError: Ray is not installed, or the cluster cannot be reached (the message says which
            address and why).
    """
    if (isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float))
            or not 0 < timeout_s <= MAX_CONNECT_TIMEOUT_S):  # NaN fails too
        raise ValueError(f"the Ray connect timeout must be in (0, {MAX_CONNECT_TIMEOUT_S:g}] s, got {timeout_s!r}")
    try:
        import ray
    except ImportError:
        raise ValueError("--executor ray needs Ray: pip install -e '.[ray]'") from None
    if ray.is_initialized():
        return ray
    if address is not None and address != "auto":
        target = _gcs_address(address)
        if target is None:
            raise ValueError(f"bad Ray address {address!r}: expected 'auto' or host:port (e.g. 10.0.0.1:6379)")
        try:
            socket.create_connection(target, timeout=timeout_s).close()
        except OSError as exc:
            raise ValueError(f"cannot reach the Ray cluster at {address!r} within {timeout_s:g} s: {exc}; "
                             "start it with `ray start --head` or pass --address auto on a node of it") from None
    # "local": a new local cluster even where `ray start` runs one (or left its address file)
    kwargs: Dict[str, Any] = {"address": address or "local", "include_dashboard": False, "log_to_driver": False,
                              "logging_level": "ERROR"}
    if address is None:
        # a local cluster runs this checkout's code (the same as the driver's, even un-installed)
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
        kwargs.update(num_cpus=num_cpus, runtime_env={"env_vars": {"PYTHONPATH": path}})
    where = "a new local cluster" if address is None else repr(address)
    if address is None:
        # in this thread: Ray's local processes die with the thread that started them (PDEATHSIG)
        try:
            ray.init(**kwargs)
        except Exception as exc:
            raise ValueError(f"cannot start {where} of Ray: {type(exc).__name__}: {exc}") from None
        return ray
    outcome: Dict[str, Any] = {}

    def init() -> None:
        try:
            ray.init(**kwargs)
        except BaseException as exc:  # handed to the caller's thread
            outcome["error"] = exc

    # joining starts no process of ours, so a thread bounds the wait
    thread = threading.Thread(target=init, daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        raise ValueError(f"Ray did not connect to {where} within {timeout_s:g} s")
    if "error" in outcome:
        exc = outcome["error"]
        raise ValueError(f"cannot connect Ray to {where}: {type(exc).__name__}: {exc}") from None
    return ray


def default_batch(n_tasks: int, workers: int) -> int:
    """Tasks per Ray task: about 4 batches per worker, at most 20 tasks each."""
    return max(1, min(20, math.ceil(n_tasks / max(1, 4 * workers))))


def batches(tasks: Sequence[Any], size: int) -> List[List[Any]]:
    """``tasks`` in ``ceil(len / size)`` batches of at most ``size``, strided (batch j holds tasks
    j, j + B, j + 2B, ...): neighbours in a sweep's order (often runs of one controller, alike in
    length) spread over batches, so no batch is all long runs."""
    n = max(1, math.ceil(len(tasks) / max(1, int(size))))
    return [list(tasks[j::n]) for j in range(n) if tasks[j::n]]


def _ray_map(fn: Callable[[Any], Any], tasks: Sequence[Any], jobs: int, address: Optional[str],
             batch: Optional[int], timeout_s: float) -> Iterator[Any]:
    ray = connect_ray(address, num_cpus=None if jobs <= 0 else jobs, timeout_s=timeout_s)
    workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
    size = batch or default_batch(len(tasks), workers)
    remote = ray.remote(num_cpus=1)(_run_batch)
    fn_ref = ray.put(fn)
    refs = [remote.remote(fn_ref, chunk) for chunk in batches(tasks, size)]
    try:
        while refs:
            done, refs = ray.wait(refs, num_returns=1)
            for result in ray.get(done[0]):
                yield result
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise


#: At most this many worker processes per CPU (``--jobs``; a local pool, or a Ray cluster started
#: here): the runs are CPU-bound, so more workers add only memory (each imports torch and the env).
MAX_JOBS_PER_CPU = 4


def check_jobs(jobs: int) -> int:
    """The worker count ``jobs`` asks for (``<= 0``: one per CPU); ``ValueError`` above
    :data:`MAX_JOBS_PER_CPU` per CPU of this machine."""
    cpus = os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, numbers.Integral):
        raise ValueError(f"--jobs must be an integer, got {jobs!r}")
    if int(jobs) > MAX_JOBS_PER_CPU * cpus:
        raise ValueError(f"--jobs {jobs}: at most {MAX_JOBS_PER_CPU * cpus} ({MAX_JOBS_PER_CPU} per CPU, {cpus} CPUs "
                         "here); the runs are CPU-bound, so more workers add only memory")
    return cpus if jobs <= 0 else int(jobs)


def map_unordered(fn: Callable[[Any], Any], tasks: Sequence[Any], executor: str = "local", jobs: int = 1,
                  start_method: Optional[str] = None, address: Optional[str] = None,
                  batch: Optional[int] = None, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S) -> Iterator[Any]:
    """``fn(task)`` for every task, yielded in completion order.

    Args:
        fn: a module-level function (it is pickled by reference); it must not depend on the worker.
        tasks: picklable tasks.
        executor: ``"local"`` (this machine) or ``"ray"`` (a Ray cluster, see :func:`connect_ray`).
        jobs: ``"local"``: worker processes (``<= 0``: one per CPU; 1 runs in this process; at most
            :data:`MAX_JOBS_PER_CPU` per CPU, :func:`check_jobs`).
            ``"ray"``: the CPUs of a local cluster (``<= 0``: all); a joined cluster uses all it has.
        start_method: multiprocessing start method of the local pool; default ``"fork"`` where the
            platform has it (workers then know controllers registered at run time), else ``"spawn"``.
        address: Ray's address (``None``: start a local cluster; ``"auto"``: the running one).
        batch: tasks per Ray task (default :func:`default_batch`).
        connect_timeout_s: the most seconds to wait for a Ray cluster.

    An exception of ``fn`` (or a dead worker, ``BrokenProcessPool``) propagates; an interruption
    stops the workers and propagates.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}")
    if executor == "ray":
        if address is None:  # a cluster started here, with that many CPUs
            check_jobs(jobs)
        return _ray_map(fn, list(tasks), jobs, address, batch, connect_timeout_s)
    jobs = check_jobs(jobs)
    return _local_map(fn, tasks, max(1, min(jobs, len(tasks))), start_method)


def run_specs(specs: Sequence[RunSpec], on_result: Callable[[RunSpec, EpisodeResult], None], jobs: int = 1,
              progress: bool = True, start_method: Optional[str] = None, desc: str = "compare") -> None:
    """Run every spec and hand each result to ``on_result(spec, result)`` as it arrives.

    Args:
        specs: the runs.
        on_result: called in this process, once per run, in completion order.
        jobs: worker processes (``<= 0``: one per CPU).
        progress: show a tqdm bar.
        start_method: multiprocessing start method for ``jobs > 1`` (see :func:`map_unordered`).
    """
    from tqdm.auto import tqdm

    by_index = {s.index: s for s in specs}
    results = map_unordered(run_spec, specs, "local", jobs, start_method)
    with tqdm(total=len(specs), desc=desc, unit="run", disable=not progress) as bar:
        for index, result in results:
            spec = by_index[index]
            bar.set_postfix_str(f"{spec.track_label} {spec.speed_kph:g} km/h {spec.controller} seed {spec.seed}")
            on_result(spec, result)
            bar.update()
