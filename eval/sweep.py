"""Robustness sweeps: error against delay, noise and model mismatch, resumable, on one machine or Ray.

``python -m eval sweep --grid comm_delay_s=0:0.3:0.05 [--grid KEY=VALUES ...] [--controllers ...]
[--track T ...] [--speeds KPH ...] [--seeds N] [--set KEY=VALUE ...] [--executor local|ray]
[--address ADDR] [--jobs J] [--out DIR]``

A sweep is a comparison (:func:`eval.plan.plan_comparison` checks its tracks, speeds, controllers,
seeds and ``--set`` keys) crossed with grids:

- ``--grid KEY=VALUES`` over any env config key of :data:`envs.config.ENV_CONFIG` (not ``track`` or
  ``speed_limit_kph``: those are ``--track`` and ``--speeds``). ``VALUES`` is a comma-separated
  list (``0,0.02``; each parsed like a ``--set`` value, by :func:`eval.plan.parse_value`), a JSON
  list (``[[1,2],[1,2,4]]`` for a sequence-valued key) or an inclusive range ``lo:hi:step``
  (``0:0.3:0.05`` is 0, 0.05, ..., 0.3; rounded to 12 significant digits, so float error neither
  drops ``hi`` nor gives 0.15000000000000002). Every value is checked against the key's schema.
- ``--grid CONTROLLER.PARAM=VALUES`` over a keyword parameter of one controller's constructor, e.g.
  ``clothoid.t1=0.05,0.1,0.2`` (the delay the clothoid controller compensates for; ``None``: the
  env's): **model mismatch**, the controller's assumption swept apart from the plant. It multiplies
  the runs of that controller only.

Output folder ``DIR`` (see docs/sweeps.md):

- ``runs/<id>.json``: one finished run each (its spec, results row and run time), ``<id>`` the
  hash of its full spec (:func:`run_id`); ``failed/<id>.json``: a run that raised, with its error.
  Written as each run ends, by the one atomic writer (:func:`eval.io.write_json`): a file there is
  always whole. A finished run is never recomputed; a failed one is retried by the next sweep.
- ``report/``: ``runs.csv`` (one row per run of this sweep: the run's fields, every swept and
  ``--set`` key as a column, every metric of :data:`eval.metrics.METRICS`), ``runs.parquet`` (when
  pyarrow is installed), ``sweep.json`` (what was swept, the counts, the failures) and
  ``figures/``: rebuilt by every sweep in a staging folder and swapped in as a whole
  (:class:`eval.outputs.OutputFolder`).

Exit status: 0 when every run succeeded; 1 when a run failed (recorded, the others still run, the
report is written) or a worker died; 2 for bad input (before any run); 130 when interrupted.
"""
from __future__ import annotations

import argparse
import hashlib
import inspect
import itertools
import json
import math
import os
import socket
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

from agents.learned import sha256_file
from eval import io, metrics, outputs
from eval.plan import (MAX_SEEDS, RESERVED_KEYS, SCENARIOS, Plan, TrackSpec, check_env_config, parse_overrides,
                       parse_value, plan_comparison)

#: Bump when a change of code or format makes stored runs wrong: it is part of every run id.
FORMAT_VERSION = 1
DEFAULT_OUT_DIR = "results/sweep"
DEFAULT_TRACKS: Tuple[str, ...] = ("paper",)
DEFAULT_SPEEDS_KPH: Tuple[float, ...] = (15.0,)
RUNS_DIR = "runs"
FAILED_DIR = "failed"
REPORT_DIR = "report"
#: The file that marks ``report/`` as a sweep's report.
REPORT_MARKER = "sweep.json"
#: What ``report/`` holds (a folder holding anything else is not replaced).
REPORT_NAMES = frozenset({REPORT_MARKER, "runs.csv", "runs.parquet", "figures"})
#: The metrics drawn against each swept key (every metric is in runs.csv).
FIGURE_METRICS: Tuple[str, ...] = ("max_lateral_m", "rms_lateral_m", "max_yaw_rad", "rms_yaw_rad")
#: At most this many runs per sweep (tracks x speeds x grid points x controller settings x seeds),
#: checked before the runs are listed, so that no grid makes the plan take unbounded time or memory.
MAX_RUNS = 1_000_000
#: At most this many figure files per sweep (one per swept key and combination of the others).
MAX_FIGURES = 60
#: Fields of a runs.csv row before the swept keys, and after the metrics.
ROW_HEAD: Tuple[str, ...] = ("run_id", "status", "controller", "track", "speed_kph", "seed")
ROW_TAIL: Tuple[str, ...] = ("completed", "outcome", *metrics.METRIC_NAMES, "recovery_cycles", "fallback_cycles",
                             "control_rate_hz", "path_length_m", "run_s", "cpu_s", "error")


# --------------------------------------------------------------------------------------------------
# grids
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    """One ``--grid``: a key and its values.

    Attributes:
        key: an env config key, or ``"CONTROLLER.PARAM"`` for a controller parameter.
        values: the values, in order, without repeats.
        controller, param: the two parts of a controller parameter's key (``None`` for an env key).
    """

    key: str
    values: Tuple[Any, ...]
    controller: Optional[str] = None
    param: Optional[str] = None


def _round(x: float) -> float:
    return float(f"{x:.12g}")


def parse_range(text: str, key: str = "") -> List[Any]:
    """``"lo:hi:step"`` -> ``[lo, lo + step, ..., hi]`` (inclusive; integers if all three are).

    The count is ``floor((hi - lo) / step + 1e-9) + 1`` and every value is rounded to 12
    significant digits. ``ValueError`` for a part that is not a number, ``step <= 0``, ``hi < lo``
    or more than 100000 values.
    """
    parts = text.split(":")
    where = f"--grid {key}={text}" if key else f"range {text!r}"
    if len(parts) != 3:
        raise ValueError(f"bad {where}: a range is lo:hi:step, e.g. 0:0.3:0.05")
    nums = []
    for part in parts:
        v = parse_value(part.strip())
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"bad {where}: {part.strip()!r} is not a number (a range is lo:hi:step)")
        nums.append(v)
    lo, hi, step = nums
    if step <= 0:
        raise ValueError(f"bad {where}: step must be > 0, got {step!r}")
    if hi < lo:
        raise ValueError(f"bad {where}: hi ({hi!r}) is below lo ({lo!r})")
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    if n > 100_000:
        raise ValueError(f"bad {where}: {n} values; at most 100000")
    if all(isinstance(v, int) for v in nums):
        return [lo + i * step for i in range(n)]
    return [_round(lo + i * step) for i in range(n)]


def parse_grid(item: str) -> Axis:
    """``"KEY=VALUES"`` -> :class:`Axis` (syntax only: the key and values are checked by :func:`plan_sweep`).

    ``VALUES``: ``lo:hi:step`` (:func:`parse_range`), a JSON list (``[...]``), or values separated
    by commas, each by :func:`eval.plan.parse_value`. ``ValueError`` for no ``=``, no key or no value.
    """
    key, sep, text = item.partition("=")
    key, text = key.strip(), text.strip()
    if not sep or not key:
        raise ValueError(f"bad --grid {item!r}: expected KEY=VALUES, e.g. comm_delay_s=0:0.3:0.05 or "
                         "position_noise_std=0,0.02")
    if not text:
        raise ValueError(f"empty --grid {key}=: give values, e.g. {key}=0,0.1 or {key}=0:0.3:0.05")
    if text.startswith("["):
        values = parse_value(text)
        if not isinstance(values, list):
            raise ValueError(f"bad --grid {item!r}: {text!r} is not a JSON list")
    elif text.count(":") == 2 and "," not in text:
        values = parse_range(text, key)
    else:
        parts = [p.strip() for p in text.split(",")]
        if any(not p for p in parts):
            raise ValueError(f"bad --grid {item!r}: an empty value between commas")
        values = [parse_value(p) for p in parts]
    if not values:
        raise ValueError(f"empty --grid {key}=: give values, e.g. {key}=0,0.1")
    controller, dot, param = key.partition(".")
    if dot:
        if not controller or not param:
            raise ValueError(f"bad --grid key {key!r}: a controller parameter is CONTROLLER.PARAM, e.g. clothoid.t1")
        return Axis(key, _unique(values), controller, param)
    return Axis(key, _unique(values))


def _unique(values: Sequence[Any]) -> Tuple[Any, ...]:
    seen, out = set(), []
    for v in values:
        tag = json.dumps(io.json_safe(v), sort_keys=True, default=str)
        if tag not in seen:
            seen.add(tag)
            out.append(v)
    return tuple(out)


def _check_env_axis(axis: Axis, set_keys: Sequence[str]) -> Axis:
    from envs.config import ENV_CONFIG

    if axis.key in RESERVED_KEYS:
        raise ValueError(f"--grid cannot sweep {axis.key}: use --track / --speeds")
    if axis.key not in ENV_CONFIG:
        raise ValueError(f"--grid over unknown config key {axis.key!r}; valid keys: "
                         f"{', '.join(k for k in ENV_CONFIG.names() if k not in RESERVED_KEYS)}, or "
                         "CONTROLLER.PARAM for a controller parameter")
    if axis.key in set_keys:
        raise ValueError(f"{axis.key} is both swept (--grid) and set (--set); drop one")
    key = ENV_CONFIG.keys[axis.key]
    values = []
    for v in axis.values:
        try:
            values.append(key.check(v))
        except ValueError as exc:
            raise ValueError(f"--grid {axis.key}: {exc}") from None
    return Axis(axis.key, _unique(values))


def _check_controller_axis(axis: Axis, controllers: Sequence[str]) -> Axis:
    from agents.base import controller_factory, make_controller

    if axis.controller not in controllers:
        raise ValueError(f"--grid {axis.key}: controller {axis.controller!r} is not swept "
                         f"(controllers: {', '.join(controllers)})")
    factory = controller_factory(axis.controller)
    target = factory.__init__ if inspect.isclass(factory) else factory
    params = inspect.signature(target).parameters
    names = [n for n, p in params.items() if n != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    takes_any = any(p.kind == p.VAR_KEYWORD for p in params.values())
    if axis.param not in names and not takes_any:
        raise ValueError(f"--grid {axis.key}: controller {axis.controller!r} has no parameter {axis.param!r}; "
                         f"its parameters: {', '.join(names) or 'none'}")
    for v in axis.values:
        try:
            make_controller(axis.controller, **{axis.param: v})
        except ValueError as exc:
            raise ValueError(f"--grid {axis.key}={v!r}: {exc}") from None
    return axis


def _check_config_range(controller: str, overrides: Mapping[str, Any]) -> None:
    """``ValueError`` if a value of ``overrides`` is outside the controller's ``config_range``."""
    from agents.base import controller_factory

    ranges = getattr(controller_factory(controller), "config_range", None) or {}
    for key, (lo, hi) in ranges.items():
        if key not in overrides:
            continue
        v = overrides[key]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and lo <= v <= hi
        if not ok:
            raise ValueError(f"{key}={v!r} is outside the range [{lo:g}, {hi:g}] that controller {controller!r} "
                             f"supports (its config_range): drop the value or the controller")


def _check_observation_shapes(controller: str, configs: Sequence[Mapping[str, Any]]) -> None:
    """``ValueError`` naming both shapes if a grid point changes the observation a learned model reads."""
    from agents import make_controller
    from agents.base import controller_factory
    from envs.lane_following import LaneFollowingEnv

    if not hasattr(controller_factory(controller), "check_observation"):
        return
    ctrl = make_controller(controller)
    for o in configs:
        try:
            ctrl.check_observation(LaneFollowingEnv.observation_shape(o))
        except ValueError as exc:
            shown = {k: o[k] for k in ("preview_offsets_m",) if k in o}
            raise ValueError(f"grid point {shown}: {exc}") from None


# --------------------------------------------------------------------------------------------------
# the plan
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SweepRun:
    """One run of a sweep.

    Attributes:
        run_id: the hash of its full spec (:func:`run_id`), the name of its result file.
        index: its row in runs.csv.
        controller, controller_kwargs: the controller and its keyword parameters (sorted pairs).
        track_label, track: the track's label and env spec; speed_kph: the speed limit (km/h).
        seed: the reset seed.
        overrides: every env config key it sets beyond track and speed (``--set``, scenario, grid).
        point: the swept and ``--set`` keys' values, as runs.csv's columns (a controller
            parameter only for runs of its controller).
        track_spec: the track as its run id records it.
    """

    run_id: str
    index: int
    controller: str
    controller_kwargs: Tuple[Tuple[str, Any], ...]
    track_label: str
    track: Any
    speed_kph: float
    seed: int
    overrides: Mapping[str, Any]
    point: Mapping[str, Any]
    #: what the run id records of the track (:func:`_track_descriptor`), computed once per plan
    track_spec: Any = None


@dataclass
class SweepPlan:
    """A checked sweep: the runs in row order, the grids, and the comparison plan it crosses them with."""

    runs: List[SweepRun]
    axes: List[Axis]
    base: Plan
    overrides: Dict[str, Any]

    @property
    def keys(self) -> List[str]:
        """The columns of runs.csv after the run's fields: the swept keys, then the ``--set`` keys."""
        return [a.key for a in self.axes] + [k for k in self.overrides if k not in {a.key for a in self.axes}]


def _track_descriptor(track: Any) -> Any:
    """What a run id records of a track: its name; a CSV's path and content hash; an array's points.
    :func:`plan_sweep` computes it once per track, not once per run."""
    if isinstance(track, str):
        if os.path.isfile(track):
            return {"path": track, "sha256": sha256_file(track)}
        return track
    return {"array": io.json_safe(getattr(track, "tolist", lambda: track)())}


#: ``run_id``'s default for ``model_sha256``: compute it from the model file.
_COMPUTE: Any = object()


def _model_digest(controller: str, controller_kwargs: Mapping[str, Any]) -> Optional[str]:
    """The SHA-256 of a learned controller's model file (None for the classical controllers)."""
    from agents.learned import CONTROLLERS, model_paths

    path = controller_kwargs.get("model_path")
    if path is None and controller in CONTROLLERS:
        path = model_paths(controller, int(controller_kwargs.get("seed", 0)))[0]
    return sha256_file(path) if path is not None and Path(path).is_file() else None


def run_id(controller: str, controller_kwargs: Mapping[str, Any], track_label: str, track: Any,
           speed_kph: float, seed: int, overrides: Mapping[str, Any], track_spec: Any = None,
           model_sha256: Optional[str] = _COMPUTE) -> str:
    """The hash (20 hex digits) of a run's full spec: :data:`FORMAT_VERSION`, the env id, the
    controller and its parameters, the track (its name; a CSV's path and content hash; an array's
    points), the speed limit (km/h), the seed, the **complete** validated env config (defaults
    included, so a changed default changes the id) and, for a learned controller, its model file's
    SHA-256 (so a retrained model is run again). ``track_spec`` (:func:`_track_descriptor`) and
    ``model_sha256`` (:func:`_model_digest`) may be passed in, computed once for many runs."""
    import envs
    from envs.config import ENV_CONFIG
    from eval.runner import env_config

    config = ENV_CONFIG.validate({**ENV_CONFIG.defaults(), **env_config(track, speed_kph, overrides)})
    config.pop("track")
    payload = {"format": FORMAT_VERSION, "env_id": envs.ENV_ID, "controller": controller,
               "controller_kwargs": dict(sorted(controller_kwargs.items())), "track_label": track_label,
               "track": _track_descriptor(track) if track_spec is None else track_spec,
               "speed_kph": float(speed_kph), "seed": int(seed), "env_config": config}
    digest = _model_digest(controller, controller_kwargs) if model_sha256 is _COMPUTE else model_sha256
    if digest is not None:  # a retrained model is a new run, not a finished one
        payload["model_sha256"] = digest
    text = json.dumps(io.json_safe(payload), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def plan_sweep(grid: Sequence[Union[str, Axis]] = (), tracks: Sequence[TrackSpec] = DEFAULT_TRACKS,
               speeds_kph: Sequence[float] = DEFAULT_SPEEDS_KPH, controllers: Optional[Sequence[str]] = None,
               seeds: Sequence[int] = (0,), overrides: Optional[Mapping[str, Any]] = None) -> SweepPlan:
    """Check every argument and list the runs (track, speed, controller, grid point, seed order).

    Args:
        grid: ``"KEY=VALUES"`` strings (:func:`parse_grid`) or :class:`Axis` es.
        tracks, speeds_kph, controllers, seeds, overrides: as for :func:`eval.plan.plan_comparison`.

    Raises:
        ValueError: naming what is wrong: a bad track, speed, controller, seed or ``--set`` key; an
            unknown grid key, an empty or bad grid, a value outside its key's bounds (or outside a
            chosen controller's ``config_range``), an unknown controller parameter or a bad value
            of one, a key swept twice, more than :data:`MAX_RUNS` runs. Nothing has run yet.
    """
    overrides = dict(overrides or {})
    axes = [parse_grid(g) if isinstance(g, str) else g for g in grid]
    seen: Dict[str, int] = {}
    for a in axes:
        if a.key in seen:
            raise ValueError(f"--grid {a.key} given twice; give all its values in one --grid")
        seen[a.key] = 1
    base = plan_comparison(tracks, speeds_kph, controllers, seeds, overrides)
    env_axes = [_check_env_axis(a, list(overrides)) for a in axes if a.controller is None]
    ctrl_axes = [_check_controller_axis(a, base.controllers) for a in axes if a.controller is not None]
    axes = [next(x for x in env_axes + ctrl_axes if x.key == a.key) for a in axes]
    n_env = math.prod(len(a.values) for a in env_axes)
    n_ctrl = sum(math.prod(len(a.values) for a in ctrl_axes if a.controller == name) for name in base.controllers)
    n_runs = len(base.tracks) * len(base.speeds_kph) * n_env * n_ctrl * len(base.seeds)
    if n_runs > MAX_RUNS:
        raise ValueError(f"the sweep has {n_runs} runs ({len(base.tracks)} tracks x {len(base.speeds_kph)} speeds x "
                         f"{n_env} grid points x {n_ctrl} controller settings x {len(base.seeds)} seeds); "
                         f"at most {MAX_RUNS}: use fewer grid values or seeds")
    env_points = [dict(zip([a.key for a in env_axes], values))
                  for values in itertools.product(*[a.values for a in env_axes])]
    per_track: Dict[str, List[Dict[str, Any]]] = {}
    for label, track in base.tracks:
        extra = dict(SCENARIOS[label].config) if label in SCENARIOS else {}
        clash = sorted(set(extra) & {a.key for a in env_axes})
        if clash:
            raise ValueError(f"scenario {label!r} sets {', '.join(clash)} itself; drop --grid {clash[0]}")
        full = [{**overrides, **extra, **p} for p in env_points]
        for o in full:
            for speed in base.speeds_kph:
                try:
                    check_env_config(track, speed, o)
                except (ValueError, TypeError) as exc:
                    shown = {k: o[k] for k in o if k in seen} or o
                    raise ValueError(f"bad env config at grid point {shown}: {exc}") from None
        per_track[label] = full
    for name in base.controllers:
        for full in per_track.values():
            for o in full:
                _check_config_range(name, o)
        _check_observation_shapes(name, [o for full in per_track.values() for o in full])
    runs: List[SweepRun] = []
    set_point = {k: v for k, v in overrides.items() if k not in seen}
    digests: Dict[Tuple[str, Tuple], Optional[str]] = {}  # each model file hashed once
    for label, track in base.tracks:
        spec = _track_descriptor(track)  # a CSV read and hashed once, not once per run
        for speed in base.speeds_kph:
            for name in base.controllers:
                mine = [a for a in ctrl_axes if a.controller == name]
                kw_points = [dict(zip([a.param for a in mine], values))
                             for values in itertools.product(*[a.values for a in mine])]
                for env_point, full in zip(env_points, per_track[label]):
                    for kwargs in kw_points:
                        point = {**env_point, **{f"{name}.{k}": v for k, v in kwargs.items()}, **set_point}
                        kw = tuple(sorted(kwargs.items()))
                        for seed in base.seeds:
                            if (name, kw) not in digests:
                                digests[name, kw] = _model_digest(name, kwargs)
                            rid = run_id(name, kwargs, label, track, speed, seed, full, spec, digests[name, kw])
                            runs.append(SweepRun(rid, len(runs), name, kw, label, track, speed, seed, full, point,
                                                 spec))
    return SweepPlan(runs, axes, base, overrides)


# --------------------------------------------------------------------------------------------------
# one run, in a worker
# --------------------------------------------------------------------------------------------------
def describe(run: SweepRun) -> Dict[str, Any]:
    """A run's spec as JSON-able data (stored with its result)."""
    return io.json_safe({"controller": run.controller, "controller_kwargs": dict(run.controller_kwargs),
                         "track": run.track_label,
                         "track_spec": _track_descriptor(run.track) if run.track_spec is None else run.track_spec,
                         "speed_kph": run.speed_kph, "seed": run.seed, "overrides": dict(run.overrides),
                         "point": dict(run.point)})


def execute_run(run: SweepRun) -> Dict[str, Any]:
    """Run one sweep run (in a worker) and return its record; an exception becomes a failed record.

    The env comes from :func:`eval.executor.cached_env` (one per full config and worker). The
    record: ``format``, ``id``, ``status`` (``"ok"`` or ``"failed"``), ``spec``, ``row`` (the
    results row of :func:`eval.runner.run_episode`) or ``error`` and ``traceback``, ``run_s`` (s,
    the worker's wall time for the run, env included), ``cpu_s`` (s, the worker process's CPU time
    for it) and ``worker`` (host:pid).
    """
    from eval.executor import cached_env
    from eval.runner import run_episode

    t0, c0 = time.perf_counter(), time.process_time()
    record: Dict[str, Any] = {"format": FORMAT_VERSION, "id": run.run_id, "spec": describe(run)}
    try:
        env = cached_env(run.track, run.speed_kph, run.overrides)
        result = run_episode(run.controller, run.track, run.speed_kph, run.seed, overrides=run.overrides,
                             controller_kwargs=dict(run.controller_kwargs), track_label=run.track_label, env=env)
        record.update(status="ok", row=io.json_safe(result.row))
    except Exception as exc:
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
    record["run_s"] = time.perf_counter() - t0
    record["cpu_s"] = time.process_time() - c0
    record["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return record


# --------------------------------------------------------------------------------------------------
# the store of results, and the sweep
# --------------------------------------------------------------------------------------------------
def check_sweep_dir(out: Union[str, os.PathLike]) -> Path:
    """``out`` as a Path if a sweep may use it: new, empty, or a sweep's (it holds ``runs/``)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / RUNS_DIR).is_dir():
        raise ValueError(f"--out {str(out)!r} holds files that are not a sweep's (no {RUNS_DIR}/); "
                         "choose a new or empty folder, or a previous sweep's")
    outputs.check_out_dir(out / REPORT_DIR, REPORT_MARKER, "a sweep report's", REPORT_NAMES)
    return out


class Store:
    """The result files of a sweep folder: ``runs/<id>.json`` (finished) and ``failed/<id>.json``."""

    def __init__(self, out: Union[str, os.PathLike]) -> None:
        self.out = check_sweep_dir(out)
        self.runs = self.out / RUNS_DIR
        self.failed = self.out / FAILED_DIR

    def open(self) -> "Store":
        self.runs.mkdir(parents=True, exist_ok=True)
        self.failed.mkdir(parents=True, exist_ok=True)
        io.remove_stale_temporaries(self.runs)
        io.remove_stale_temporaries(self.failed)
        return self

    def load(self, run_id: str) -> Optional[Dict[str, Any]]:
        """The finished record of ``run_id``, or None (absent, or not a whole record of this format)."""
        try:
            record = io.read_json(self.runs / f"{run_id}.json")
        except (OSError, ValueError):
            return None
        ok = (isinstance(record, dict) and record.get("id") == run_id and record.get("status") == "ok"
              and record.get("format") == FORMAT_VERSION and isinstance(record.get("row"), dict))
        return record if ok else None

    def put(self, record: Mapping[str, Any]) -> None:
        """Store a record (atomically): a finished one in runs/ (and its old failure removed), a failed one in failed/."""
        name = f"{record['id']}.json"
        if record["status"] == "ok":
            io.write_json(self.runs / name, record)
            try:
                (self.failed / name).unlink()
            except FileNotFoundError:
                pass
        else:
            io.write_json(self.failed / name, record)


@dataclass
class SweepResult:
    """What a sweep did: the rows of runs.csv (plan order), the failed records, the counts and times (s)."""

    rows: List[Dict[str, Any]]
    failed: List[Dict[str, Any]]
    computed: int
    reused: int
    report: Optional[Path]
    timings: Dict[str, float] = field(default_factory=dict)


def run_sweep(plan: SweepPlan, out_dir: Union[str, os.PathLike] = DEFAULT_OUT_DIR, executor: str = "local",
              jobs: int = 0, address: Optional[str] = None, batch: Optional[int] = None, figures: bool = True,
              progress: bool = True, start_method: Optional[str] = None,
              connect_timeout_s: Optional[float] = None) -> SweepResult:
    """Run the runs of ``plan`` not yet stored in ``out_dir``, then rebuild the report.

    Args:
        plan: from :func:`plan_sweep`.
        out_dir: the sweep folder (module docstring).
        executor, jobs, address, batch, start_method, connect_timeout_s: those of
            :func:`eval.executor.map_unordered` (``jobs <= 0``: one worker per CPU).
        figures: draw the figures of the report.
        progress: show a tqdm bar (with ETA).

    Returns:
        The :class:`SweepResult`; ``timings`` holds ``run_wall_s`` (from the first run sent to the
        last result stored, pool or cluster start included), ``report_s`` and ``figures_s``.

    Raises:
        KeyboardInterrupt: interrupted; every run finished before it is stored, the report is not
            rebuilt (the previous one stays as it was).
        concurrent.futures.process.BrokenProcessPool: a worker process died (likewise).
        ValueError: the folder is not a sweep's, or the Ray cluster cannot be reached.
    """
    from tqdm.auto import tqdm

    from eval.executor import DEFAULT_CONNECT_TIMEOUT_S, map_unordered

    store = Store(out_dir).open()
    runs = list({r.run_id: r for r in plan.runs}.values())
    records: Dict[str, Dict[str, Any]] = {}
    for r in runs:
        rec = store.load(r.run_id)
        if rec is not None:
            records[r.run_id] = rec
    todo = [r for r in runs if r.run_id not in records]
    reused = len(records)
    failed: Dict[str, Dict[str, Any]] = {}
    t0 = time.perf_counter()
    if todo:
        results = map_unordered(execute_run, todo, executor, jobs, start_method=start_method, address=address,
                                batch=batch, connect_timeout_s=connect_timeout_s or DEFAULT_CONNECT_TIMEOUT_S)
        with tqdm(total=len(todo), desc="sweep", unit="run", disable=not progress) as bar:
            for rec in results:
                store.put(rec)
                (records if rec["status"] == "ok" else failed)[rec["id"]] = rec
                if failed:
                    bar.set_postfix_str(f"{len(failed)} failed")
                bar.update()
    run_wall = time.perf_counter() - t0
    rows = [_row(plan, run, records.get(run.run_id) or failed.get(run.run_id)) for run in plan.runs]
    t1 = time.perf_counter()
    report, figures_s = write_report(plan, rows, store.out, list(failed.values()), computed=len(todo),
                                     reused=reused, figures=figures)
    timings = {"run_wall_s": run_wall, "report_s": time.perf_counter() - t1, "figures_s": figures_s}
    return SweepResult(rows, list(failed.values()), len(todo), reused, report, timings)


def _row(plan: SweepPlan, run: SweepRun, record: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    row: Dict[str, Any] = {"run_id": run.run_id, "controller": run.controller, "track": run.track_label,
                           "speed_kph": run.speed_kph, "seed": run.seed}
    row.update({k: run.point.get(k) for k in plan.keys})
    if record is None:  # not stored (cannot happen after a complete sweep)
        row["status"] = "missing"
        return row
    row["status"] = record["status"]
    row["run_s"] = record.get("run_s")
    row["cpu_s"] = record.get("cpu_s")
    if record["status"] == "ok":
        data = record["row"]
        row.update({k: data.get(k) for k in ROW_TAIL if k in data})
    else:
        row["error"] = record.get("error")
    return row


def columns(plan: SweepPlan) -> List[str]:
    """The columns of runs.csv, in order: :data:`ROW_HEAD`, the swept and set keys, :data:`ROW_TAIL`."""
    return [*ROW_HEAD, *plan.keys, *ROW_TAIL]


def _parquet_bytes(rows: Sequence[Mapping[str, Any]], cols: Sequence[str]) -> Optional[bytes]:
    """runs.parquet's bytes, or None without pyarrow. A column of mixed types is stored as JSON text."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for c in cols:
        values = [io.json_safe(r.get(c)) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and kinds:
            values = [None if v is None else (float(v) if float in kinds else v) for v in values]
        elif len(kinds) > 1 or kinds & {list, dict}:
            values = [None if v is None else json.dumps(v) for v in values]
        data[c] = values
    table = pa.table(data)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def write_report(plan: SweepPlan, rows: Sequence[Mapping[str, Any]], out: Path,
                 failed: Sequence[Mapping[str, Any]], computed: int, reused: int,
                 figures: bool = True) -> Tuple[Path, float]:
    """Write ``out/report`` as one set (staged, then swapped in); returns its path and the figures' time (s)."""
    cols = columns(plan)
    base = plan.base
    meta = {
        "format": FORMAT_VERSION, "grid": {a.key: list(a.values) for a in plan.axes},
        "overrides": plan.overrides, "tracks": [label for label, _ in base.tracks], "speeds_kph": base.speeds_kph,
        "controllers": base.controllers, "seeds": base.seeds, "runs": len(rows), "computed": computed,
        "reused": reused, "ok": sum(r.get("status") == "ok" for r in rows),
        "failed": [{"run_id": f["id"], **{k: f["spec"][k] for k in ("controller", "track", "speed_kph", "seed",
                                                                    "point")}, "error": f.get("error")}
                   for f in failed],
        "failed_total": sum(r.get("status") == "failed" for r in rows),
        "columns": cols, "metrics": {m.name: m.doc for m in metrics.METRICS},
        "timing_fields": [*metrics.TIMING_METRICS, "run_s", "cpu_s"], "figure_metrics": list(FIGURE_METRICS),
    }
    figures_s = 0.0
    with outputs.OutputFolder(out / REPORT_DIR, REPORT_MARKER, "a sweep report's", REPORT_NAMES) as folder:
        io.write_rows_csv(folder.path("runs.csv"), rows, cols)
        blob = _parquet_bytes(rows, cols)
        if blob is not None:
            io.atomic_write(folder.path("runs.parquet"), lambda fh: fh.write(blob), binary=True)
        if figures:
            from eval.figures import write_sweep_figures
            t0 = time.perf_counter()
            meta["figures"] = write_sweep_figures(folder, rows, plan, FIGURE_METRICS, MAX_FIGURES)
            figures_s = time.perf_counter() - t0
        io.write_json(folder.path(REPORT_MARKER), meta)
        path = folder.commit()
    return path, figures_s


# --------------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``sweep`` subcommand's options; sets ``func`` so that ``args.func(args)`` runs it."""
    from envs import available_tracks

    parser.description = ("Sweep env config keys and controller parameters (model mismatch) over controllers, "
                          "tracks, speeds and seeds; resumable; local process pool or Ray. See docs/sweeps.md.")
    parser.add_argument("--grid", action="append", default=[], metavar="KEY=VALUES",
                        help="a swept key and its values: a list 0,0.02, a JSON list, or lo:hi:step inclusive "
                             "(0:0.3:0.05); KEY an env config key or CONTROLLER.PARAM (clothoid.t1); repeatable")
    parser.add_argument("--track", dest="tracks", nargs="+", action="extend", metavar="T",
                        help=f"track names ({', '.join(available_tracks())}), scenarios or CSV paths; default: paper")
    parser.add_argument("--speeds", nargs="+", metavar="KPH", help="speed limits in km/h; default: 15")
    parser.add_argument("--controllers", nargs="+", metavar="NAME",
                        help="controller names; default: all that build now")
    parser.add_argument("--seeds", type=int, default=1, metavar="N", help="run seeds 0..N-1; default: 1")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="env config key held fixed (a column of runs.csv); repeatable")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="local: a process pool here (default); ray: a Ray cluster (pip install -e '.[ray]')")
    parser.add_argument("--address", metavar="ADDR",
                        help="Ray cluster to join: auto (the one `ray start` runs on this node) or host:port; "
                             "default: start a local one")
    parser.add_argument("--jobs", type=int, default=0, metavar="J",
                        help="local: worker processes (1: in this process); ray without --address: the local "
                             "cluster's CPUs; 0 (default): one per CPU. Results do not depend on it")
    parser.add_argument("--batch", type=int, metavar="B", help="runs per Ray task; default: about 4 tasks per CPU")
    parser.add_argument("--connect-timeout", type=float, default=None, metavar="S",
                        help="seconds to wait for a Ray cluster before an error; default: 15")
    parser.add_argument("--out", default=DEFAULT_OUT_DIR, metavar="DIR",
                        help="sweep folder: new, empty or a previous sweep's (finished runs are reused); "
                             f"default: {DEFAULT_OUT_DIR}")
    parser.add_argument("--start-method", choices=("fork", "spawn", "forkserver"),
                        help="how the local executor starts its workers; default: fork where available")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=main, parser=parser)


def main(args: argparse.Namespace) -> int:
    """Run ``python -m eval sweep``; exit status as in the module docstring."""
    from concurrent.futures.process import BrokenProcessPool

    try:
        if args.executor == "local" or args.address is None:
            from eval.executor import check_jobs
            check_jobs(args.jobs)
        if not 1 <= args.seeds <= MAX_SEEDS:
            raise ValueError(f"--seeds must be in [1, {MAX_SEEDS}], got {args.seeds}")
        if args.batch is not None and args.batch < 1:
            raise ValueError(f"--batch must be >= 1, got {args.batch}")
        if args.address is not None and args.executor != "ray":
            raise ValueError("--address is for --executor ray")
        from eval.executor import MAX_CONNECT_TIMEOUT_S

        if args.connect_timeout is not None and not 0 < args.connect_timeout <= MAX_CONNECT_TIMEOUT_S:  # NaN fails
            raise ValueError(f"--connect-timeout must be in (0, {MAX_CONNECT_TIMEOUT_S:g}] s, got {args.connect_timeout}")
        check_sweep_dir(args.out)
        plan = plan_sweep(args.grid, tracks=args.tracks or DEFAULT_TRACKS, speeds_kph=args.speeds or DEFAULT_SPEEDS_KPH,
                          controllers=args.controllers, seeds=range(args.seeds),
                          overrides=parse_overrides(args.overrides))
        if args.executor == "ray":
            from eval.executor import DEFAULT_CONNECT_TIMEOUT_S, connect_ray
            connect_ray(args.address, num_cpus=None if args.jobs <= 0 else args.jobs,
                        timeout_s=args.connect_timeout or DEFAULT_CONNECT_TIMEOUT_S)
    except ValueError as exc:
        args.parser.error(str(exc))  # prints usage and the message, exits with status 2
    t0 = time.perf_counter()
    try:
        result = run_sweep(plan, args.out, executor=args.executor, jobs=args.jobs, address=args.address,
                           batch=args.batch, figures=not args.no_figures, progress=not args.no_progress,
                           start_method=args.start_method, connect_timeout_s=args.connect_timeout)
    except KeyboardInterrupt:
        print(f"\ninterrupted: the runs finished so far are stored in {Path(args.out) / RUNS_DIR}; "
              "rerun the same command to resume", file=sys.stderr)
        return 130
    except BrokenProcessPool as exc:
        print(f"a worker process died ({exc}); the runs finished so far are stored in "
              f"{Path(args.out) / RUNS_DIR}; rerun the same command to resume", file=sys.stderr)
        return 1
    print(f"{len(result.rows)} runs: {result.computed} computed, {result.reused} reused, {len(result.failed)} failed; "
          f"{time.perf_counter() - t0:.1f} s; report in {result.report}", file=sys.stderr)
    if result.failed:
        print(f"failed runs ({len(result.failed)}; each with its traceback in {Path(args.out) / FAILED_DIR}/):",
              file=sys.stderr)
        for f in result.failed[:20]:
            s = f["spec"]
            print(f"  {f['id']}: {s['controller']} on {s['track']} at {s['speed_kph']:g} km/h, seed {s['seed']}, "
                  f"{s['point']}: {f['error']}", file=sys.stderr)
        if len(result.failed) > 20:
            print(f"  ... and {len(result.failed) - 20} more (report/sweep.json lists them all)", file=sys.stderr)
        return 1
    return 0
