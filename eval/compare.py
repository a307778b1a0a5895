"""The comparison: every controller on every track and speed, scored as in the paper's Table 1.

``python -m eval compare [--track T ...] [--speeds 10 15 20] [--controllers ...] [--seeds N]
[--jobs J] [--out DIR] [--set key=value ...]``

Each run is one episode of ``lane-following-v0`` at a speed limit, driven by one controller from one
seed. The run loop is the one every controller shares (``agents.base``)::

    env = gym.make("envs:lane-following-v0", config=config); obs, info = env.reset(seed=seed)
    ctrl = make_controller(name); ctrl.reset(env.unwrapped.path, env.unwrapped.vehicle_params, dt)
    while not (terminated or truncated):
        action = ctrl.action(info["state"], obs)      # timed: the controller's cycle time
        obs, reward, terminated, truncated, info = env.step(action)

Outputs under ``--out`` (default ``results/``), each written atomically (temp name, then
``os.replace``):

- ``results.json``: ``{"rows": [...], "meta": {...}}``, one row per track x speed x controller x seed
  in that (deterministic) order; the fields are :data:`ROW_FIELDS`.
- ``table.md``: the paper's Table 1 layout per track, the paper's field-test numbers beside ours on
  the ``"paper"`` track, mean +- sample std over seeds when there are several.
- ``traces/<track>_<speed>kph_<controller>_seed<k>.csv.gz``: gzip-compressed CSV (``pandas.read_csv``
  and ``numpy.loadtxt`` read it as it is, as does :func:`read_trace`), one row per control cycle with
  :data:`TRACE_COLUMNS`; :func:`eval.metrics.tracking_metrics` of a trace gives the row's figures.
  ``traces/<track>_reference.csv``: the reference path (s, x, y, heading, curvature) of the first seed.
- ``figures/<track>_<speed>kph.png`` (the layout of the paper's Figs. 8-10) and
  ``figures/<track>_<speed>kph_plan.png`` (plan view), from the first seed.

A run that leaves the road (the env terminates with ``completed`` false) is a result: its figures
are over the samples up to the exit. Bad arguments (unknown track, controller or config key, a bad
speed) raise ``ValueError`` listing the valid choices before anything runs; the CLI turns that into
exit status 2.
"""
from __future__ import annotations

import argparse
import ast
import functools
import gzip
import io
import json
import math
import multiprocessing as mp
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np

from eval import metrics

ENV_ID = "envs:lane-following-v0"
DEFAULT_TRACKS: Tuple[str, ...] = ("paper",)
DEFAULT_SPEEDS_KPH: Tuple[float, ...] = (10.0, 15.0, 20.0)
DEFAULT_OUT_DIR = "results"
#: The real circuits (``x_m,y_m,...`` CSV files), found next to the repository.
SHARED_TRACKS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "tracks"
#: Config keys the comparison sets itself; ``--set`` may not override them.
RESERVED_KEYS = ("track", "speed_limit_kph")

#: Per-control-cycle columns of a trace CSV. Row 0 is the state at reset; row i the state after
#: step i. ``steering_wheel_command`` is the command as the env applied it in the step that led to
#: the row; ``cycle_time_s`` the time the controller took to compute the next command from the
#: row's state (NaN on the last row); ``reward`` is NaN on row 0.
TRACE_COLUMNS: Tuple[str, ...] = (
    "time",                    # s, simulation time
    "s",                       # m, arc length of the projection on the reference path
    "x", "y",                  # m, true rear-axle position
    "heading",                 # rad, true yaw angle
    "lateral_error",           # m, signed
    "yaw_error",               # rad
    "steering_wheel_command",  # rad, as applied
    "steering_wheel_angle",    # rad, actual
    "speed",                   # m/s
    "curvature",               # 1/m, reference curvature at the projection
    "reward",
    "cycle_time_s",            # s, wall time of ctrl.action
)
_TRACE_FROM_INFO = ("time", "s", "x", "y", "heading", "lateral_error", "yaw_error",
                    "steering_wheel_command", "steering_wheel_angle", "speed", "curvature")

#: Fields of a results.json row.
ROW_FIELDS: Tuple[str, ...] = (
    "controller", "track", "speed_kph", "seed", "completed", "outcome",
    "max_lateral_m", "rms_lateral_m", "max_yaw_rad", "rms_yaw_rad",
    "rms_steering_rate_rad_s", "peak_lateral_accel_mps2",
    "control_rate_hz", "mean_cycle_time_s",
    "steps", "duration_s", "distance_m", "progress_m", "path_length_m", "trace",
)
#: Fields that are wall-clock measurements, so differ between otherwise identical runs.
TIMING_FIELDS: Tuple[str, ...] = ("mean_cycle_time_s",)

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

TrackSpec = Union[str, np.ndarray, Tuple[str, Any]]


# --------------------------------------------------------------------------------------------------
# Argument resolution (everything that can be wrong is found here, before any run)
# --------------------------------------------------------------------------------------------------
def shared_circuits() -> Dict[str, Path]:
    """The CSV circuits in ``../shared/tracks`` by bare name (``"Norisring"`` -> its path)."""
    if not SHARED_TRACKS_DIR.is_dir():
        return {}
    return {p.stem: p for p in sorted(SHARED_TRACKS_DIR.glob("*.csv"))}


def _track_names() -> Tuple[str, ...]:
    from envs.tracks import TRACK_NAMES
    return tuple(TRACK_NAMES)


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", str(text)).strip("-") or "track"


def resolve_track(spec: TrackSpec, label: Optional[str] = None) -> Tuple[str, Any]:
    """``(label, env track spec)`` for a track name, a circuit name, a CSV path or an (N, 2) array.

    A tuple ``(label, spec)`` names an array (or overrides a label). Raises ``ValueError`` for a
    track that does not exist or does not load, with the valid names in the message.
    """
    if isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], str):
        return resolve_track(spec[1], label=spec[0])
    if isinstance(spec, (str, os.PathLike)):
        text = os.fspath(spec)
        names = _track_names()
        circuits = shared_circuits()
        by_lower = {k.lower(): v for k, v in circuits.items()}
        if text in names:
            resolved: Any = text
            default_label = text
        elif os.path.isfile(text):
            resolved = os.path.abspath(text)
            default_label = Path(text).stem
        elif text.lower().removesuffix(".csv") in by_lower:
            path = by_lower[text.lower().removesuffix(".csv")]
            resolved, default_label = str(path), path.stem
        else:
            raise ValueError(
                f"unknown track {text!r}; valid tracks: {', '.join(names + tuple(circuits))}, "
                f"or the path of an x_m,y_m CSV file")
    else:
        resolved = np.asarray(spec, dtype=float)
        default_label = "array"
    label = label or default_label
    try:
        from envs.tracks import make_track
        make_track(resolved)
    except Exception as exc:  # the env's message names the problem
        raise ValueError(f"track {label!r} does not load: {exc}") from None
    return label, resolved


def check_speeds(speeds_kph: Sequence[Any]) -> List[float]:
    """The speed limits as floats (km/h); ``ValueError`` unless each is finite and > 0."""
    out = []
    for v in speeds_kph:
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"bad speed {v!r}: speeds are positive numbers in km/h, e.g. 10 15 20") from None
        if not math.isfinite(f) or f <= 0:
            raise ValueError(f"bad speed {v!r}: speeds are positive numbers in km/h, e.g. 10 15 20")
        out.append(f)
    if not out:
        raise ValueError("no speeds given")
    return out


def check_controllers(names: Optional[Sequence[str]]) -> List[str]:
    """The controller names (when ``None``: every one that builds with default arguments now, e.g.
    ``"ppo"`` only once its model is trained); ``ValueError`` for an unknown or unbuildable one."""
    from agents import available_controllers, make_controller
    from agents.base import ready_controllers
    known = available_controllers()
    names = ready_controllers() if names is None else list(names)
    if not names:
        raise ValueError(f"no controllers given; known controllers: {', '.join(known)}")
    for name in names:
        make_controller(name)  # raises ValueError listing the known names
    return names


def parse_overrides(items: Optional[Sequence[str]]) -> Dict[str, Any]:
    """``["key=value", ...]`` -> dict; values are JSON (or Python) literals when they parse, else strings."""
    out: Dict[str, Any] = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"bad --set {item!r}: expected key=value")
        try:
            value: Any = json.loads(text)
        except ValueError:
            try:
                value = ast.literal_eval(text)
            except (ValueError, SyntaxError):
                value = text
        out[key] = value
    return out


def env_config(track: Any, speed_kph: float, overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """The env config of one run: the overrides, the track and the speed limit."""
    return {**dict(overrides or {}), "track": track, "speed_limit_kph": float(speed_kph)}


def check_overrides(overrides: Mapping[str, Any], track: Any, speed_kph: float) -> None:
    """Build the env once with the overrides; ``ValueError`` (the env's, listing valid keys) if bad."""
    reserved = [k for k in overrides if k in RESERVED_KEYS]
    if reserved:
        raise ValueError(f"--set cannot set {', '.join(reserved)}: use --track / --speeds")
    import gymnasium as gym
    import envs  # noqa: F401  (registers the env)
    try:
        env = gym.make(ENV_ID, config=env_config(track, speed_kph, overrides))
    except (ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"bad env config: {exc}") from None
    env.close()


# --------------------------------------------------------------------------------------------------
# One run
# --------------------------------------------------------------------------------------------------
@dataclass
class EpisodeResult:
    """One run: its results.json row, its per-cycle trace and the reference path it drove."""

    row: Dict[str, Any]
    trace: Dict[str, np.ndarray]
    reference: Dict[str, np.ndarray]


def summarize(trace: Mapping[str, np.ndarray]) -> Dict[str, float]:
    """The row figures that follow from a trace alone (what a reader recomputes from the CSV)."""
    out: Dict[str, Any] = dict(metrics.tracking_metrics(dict(trace)))
    t = np.asarray(trace["time"], dtype=float)
    x, y = np.asarray(trace["x"], dtype=float), np.asarray(trace["y"], dtype=float)
    s = np.asarray(trace["s"], dtype=float)
    cycle = np.asarray(trace["cycle_time_s"], dtype=float)
    cycle = cycle[np.isfinite(cycle)]
    out["mean_cycle_time_s"] = float(np.mean(cycle)) if cycle.size else float("nan")
    out["steps"] = int(t.size - 1)
    out["duration_s"] = float(t[-1] - t[0])
    out["distance_m"] = float(np.sum(np.hypot(np.diff(x), np.diff(y))))
    out["progress_m"] = float(s[-1] - s[0])
    return out


def run_episode(controller: str, track: TrackSpec, speed_kph: float, seed: int = 0,
                overrides: Optional[Mapping[str, Any]] = None,
                controller_kwargs: Optional[Mapping[str, Any]] = None,
                track_label: Optional[str] = None) -> EpisodeResult:
    """Drive one episode of ``controller`` on ``track`` at the ``speed_kph`` limit from ``seed``.

    ``track`` is anything :func:`resolve_track` takes (or an env track spec); ``overrides`` are
    further env config keys. Returns the row (without its ``trace`` file name), the trace and the
    reference path. Leaving the road ends the run with ``completed`` false; it is not an error.
    """
    import gymnasium as gym
    import envs  # noqa: F401  (registers the env)
    from agents import make_controller

    if track_label is None:
        track_label, track = resolve_track(track)
    config = env_config(track, speed_kph, overrides)
    env = gym.make(ENV_ID, config=config)
    try:
        obs, info = env.reset(seed=int(seed))
        base = env.unwrapped
        control_rate_hz = float(getattr(base, "config", {}).get("policy_frequency", config.get("policy_frequency", 100)))
        ctrl = make_controller(controller, **dict(controller_kwargs or {}))
        ctrl.reset(base.path, base.vehicle_params, dt=1.0 / control_rate_hz, speed_profile=base.speed_profile)

        cols: Dict[str, list] = {c: [] for c in TRACE_COLUMNS}

        def record(info: Mapping[str, Any], reward: float) -> None:
            for c in _TRACE_FROM_INFO:
                cols[c].append(float(info[c]))
            cols["reward"].append(float(reward))

        record(info, float("nan"))
        terminated = truncated = False
        while not (terminated or truncated):
            t0 = time.perf_counter()
            action = ctrl.action(info["state"], obs)
            cols["cycle_time_s"].append(time.perf_counter() - t0)
            obs, reward, terminated, truncated, info = env.step(action)
            record(info, reward)
        cols["cycle_time_s"].append(float("nan"))
        completed = bool(info.get("completed", False))

        path = base.path
        reference = {"s": np.asarray(path.s, float), "x": np.asarray(path.x, float),
                     "y": np.asarray(path.y, float), "heading": np.asarray(path.heading, float),
                     "curvature": np.asarray(path.curvature, float)}
        path_length = float(path.length)
    finally:
        env.close()

    trace = {c: np.asarray(v, dtype=float) for c, v in cols.items()}
    outcome = "completed" if completed else ("left_road" if terminated else "time_limit")
    label = track_label
    row: Dict[str, Any] = {
        "controller": controller, "track": str(label), "speed_kph": float(speed_kph), "seed": int(seed),
        "completed": completed, "outcome": outcome,
        **summarize(trace),
        "control_rate_hz": control_rate_hz, "path_length_m": path_length,
    }
    row = {k: row[k] for k in ROW_FIELDS if k in row}
    return EpisodeResult(row=row, trace=trace, reference=reference)


# --------------------------------------------------------------------------------------------------
# Many runs
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunSpec:
    """One cell of the sweep; ``index`` is its row number in results.json."""

    index: int
    track_label: str
    track: Any
    speed_kph: float
    controller: str
    seed: int
    overrides: Mapping[str, Any] = field(default_factory=dict)


def _run_spec(spec: RunSpec) -> Tuple[int, EpisodeResult]:
    try:
        result = run_episode(spec.controller, spec.track, spec.speed_kph, spec.seed,
                             overrides=spec.overrides, track_label=spec.track_label)
    except Exception as exc:  # name the run that failed (a controller bug, not a bad argument)
        raise RuntimeError(f"run failed: {spec.controller} on {spec.track_label} at {spec.speed_kph:g} km/h, "
                           f"seed {spec.seed}: {type(exc).__name__}: {exc}") from exc
    return spec.index, result


def _init_worker() -> None:
    os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
    os.environ.setdefault("MPLBACKEND", "Agg")


def _speed_tag(speed_kph: float) -> str:
    return f"{speed_kph:g}".replace(".", "p")


def trace_filename(track_label: str, speed_kph: float, controller: str, seed: int) -> str:
    """``traces/``-relative file name of one run's trace."""
    return f"{_slug(track_label)}_{_speed_tag(speed_kph)}kph_{_slug(controller)}_seed{int(seed)}.csv.gz"


@functools.lru_cache(maxsize=None)
def _file_mode() -> int:
    """0o666 less the process umask: the mode ``open()`` would give a new file."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: Path, write: Callable[[Any], None], mode: str = "w") -> None:
    """Write ``path`` via ``write(fh)`` on a temp file in the same folder, then ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, _file_mode())  # mkstemp makes 0600; give the file the usual permissions
        with os.fdopen(fd, mode) as fh:
            write(fh)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_csv(path: Path, columns: Mapping[str, np.ndarray], comment: str = "") -> None:
    """Atomically write equal-length columns as CSV: an optional ``# comment`` line, a header line,
    then the rows (12 significant digits, ``nan`` where a value does not exist).  A ``.gz`` path
    is gzip-compressed, with no time stamp in its header (the same data gives the same bytes)."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])

    def write(fh) -> None:
        if comment:
            fh.write(f"# {comment}\n")
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.12g")

    if path.suffix != ".gz":
        atomic_write(path, write)
        return

    def write_gz(raw) -> None:
        with gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=5, mtime=0, filename="") as gz:
            with io.TextIOWrapper(gz, encoding="ascii", newline="\n") as text:
                write(text)

    atomic_write(path, write_gz, mode="wb")


def read_trace(path: Union[str, Path]) -> Dict[str, np.ndarray]:
    """Columns of a trace CSV written by :func:`write_csv`, plain or ``.gz`` (``#`` lines skipped)."""
    with (gzip.open(path, "rt") if str(path).endswith(".gz") else open(path)) as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    names = lines[0].strip().split(",")
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


@dataclass
class Plan:
    """A checked sweep: the runs in row order and what the outputs need to know about them."""

    specs: List[RunSpec]
    tracks: List[Tuple[str, Any]]
    speeds_kph: List[float]
    controllers: List[str]
    seeds: List[int]
    overrides: Dict[str, Any]


def plan_comparison(tracks: Sequence[TrackSpec] = DEFAULT_TRACKS,
                    speeds_kph: Sequence[float] = DEFAULT_SPEEDS_KPH,
                    controllers: Optional[Sequence[str]] = None,
                    seeds: Sequence[int] = (0,),
                    overrides: Optional[Mapping[str, Any]] = None) -> Plan:
    """Check every argument and list the runs (track, speed, controller, seed order).

    Raises:
        ValueError: for a bad track, speed, controller, seed or config key; the message lists the
            valid choices. Nothing has run yet.
    """
    overrides = dict(overrides or {})
    if isinstance(tracks, (str, os.PathLike)):
        tracks = [tracks]
    resolved: List[Tuple[str, Any]] = []
    for t in tracks:
        label, spec = resolve_track(t)
        if any(label == seen and isinstance(spec, str) and spec == seen_spec for seen, seen_spec in resolved):
            continue  # the same track named twice
        if any(label == seen for seen, _ in resolved):
            raise ValueError(f"two tracks share the label {label!r}; pass (label, spec) pairs")
        resolved.append((label, spec))
    if not resolved:
        raise ValueError("no tracks given")
    speeds = list(dict.fromkeys(check_speeds(speeds_kph)))
    names = list(dict.fromkeys(check_controllers(controllers)))
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    if not seeds or any(s < 0 for s in seeds):
        raise ValueError(f"seeds must be a non-empty list of integers >= 0, got {seeds}")
    check_overrides(overrides, resolved[0][1], speeds[0])
    specs: List[RunSpec] = []
    for label, track in resolved:
        for speed in speeds:
            for name in names:
                for seed in seeds:
                    specs.append(RunSpec(len(specs), label, track, speed, name, seed, overrides))
    return Plan(specs, resolved, speeds, names, seeds, overrides)


def run_comparison(tracks: Sequence[TrackSpec] = DEFAULT_TRACKS,
                   speeds_kph: Sequence[float] = DEFAULT_SPEEDS_KPH,
                   controllers: Optional[Sequence[str]] = None,
                   seeds: Sequence[int] = (0,),
                   jobs: int = 1,
                   out_dir: Union[str, Path, None] = DEFAULT_OUT_DIR,
                   overrides: Optional[Mapping[str, Any]] = None,
                   figures: bool = True,
                   progress: bool = True,
                   start_method: Optional[str] = None) -> List[Dict[str, Any]]:
    """Run every track x speed x controller x seed and write the outputs to ``out_dir``.

    Args:
        tracks: names, circuit names, CSV paths, (N, 2) arrays or ``(label, array)`` pairs.
        speeds_kph: speed limits (km/h).
        controllers: controller names; ``None`` for every available one.
        seeds: env seeds; each run of a cell is ``env.reset(seed=seed)``.
        jobs: worker processes (``<= 0``: one per CPU). Results do not depend on it.
        out_dir: where results.json, table.md, traces/ and figures/ go; ``None`` writes nothing.
        overrides: further env config keys (not ``track`` or ``speed_limit_kph``).
        figures: also draw the PNG figures.
        progress: show a tqdm bar across runs.
        start_method: multiprocessing start method for ``jobs > 1``; default ``"fork"`` where the
            platform has it (workers then know controllers registered at run time), else ``"spawn"``.

    Returns:
        The rows of results.json, in the order track, speed, controller, seed.

    Raises:
        ValueError: for a bad track, speed, controller, seed or config key, before any run.
    """
    plan = plan_comparison(tracks, speeds_kph, controllers, seeds, overrides)
    return execute(plan, jobs=jobs, out_dir=out_dir, figures=figures, progress=progress,
                   start_method=start_method)


def execute(plan: Plan, jobs: int = 1, out_dir: Union[str, Path, None] = DEFAULT_OUT_DIR,
            figures: bool = True, progress: bool = True,
            start_method: Optional[str] = None) -> List[Dict[str, Any]]:
    """Run a :class:`Plan` (serially or over ``jobs`` processes) and write its outputs."""
    specs, seeds = plan.specs, plan.seeds
    out = Path(out_dir) if out_dir is not None else None
    results: List[Optional[EpisodeResult]] = [None] * len(specs)
    kept: Dict[int, EpisodeResult] = {}  # first-seed runs, for the figures

    def collect(index: int, result: EpisodeResult) -> None:
        spec = specs[index]
        result.row["trace"] = f"traces/{trace_filename(spec.track_label, spec.speed_kph, spec.controller, spec.seed)}"
        if out is not None:
            write_csv(out / result.row["trace"], result.trace,
                      comment=f"{spec.controller} on {spec.track_label} at {spec.speed_kph:g} km/h, seed {spec.seed}")
        if spec.seed == seeds[0]:
            kept[index] = result
        else:
            result.trace = {}
        results[index] = result

    from tqdm.auto import tqdm
    jobs = (os.cpu_count() or 1) if jobs <= 0 else int(jobs)
    jobs = max(1, min(jobs, len(specs)))
    if jobs == 1:
        with tqdm(total=len(specs), desc="compare", unit="run", disable=not progress) as bar:
            for spec in specs:
                bar.set_postfix_str(f"{spec.track_label} {spec.speed_kph:g} km/h {spec.controller} seed {spec.seed}")
                collect(*_run_spec(spec))
                bar.update()
    else:
        # fork keeps controllers registered at run time (and starts fast); spawn where there is none.
        method = start_method or ("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        with mp.get_context(method).Pool(processes=jobs, initializer=_init_worker) as pool:  # before tqdm's thread
            with tqdm(total=len(specs), desc="compare", unit="run", disable=not progress) as bar:
                for index, result in pool.imap_unordered(_run_spec, specs):
                    collect(index, result)
                    bar.update()

    rows = [r.row for r in results if r is not None]
    if out is not None:
        labels = [label for label, _ in plan.tracks]
        meta = {"env_id": ENV_ID, "tracks": labels, "speeds_kph": plan.speeds_kph,
                "controllers": plan.controllers, "seeds": seeds, "overrides": plan.overrides,
                "trace_columns": list(TRACE_COLUMNS), "timing_fields": list(TIMING_FIELDS)}
        payload = json.dumps(_json_safe({"rows": rows, "meta": meta}), indent=2, default=str) + "\n"
        atomic_write(out / "results.json", lambda fh: fh.write(payload))
        table = format_table(rows, plan.overrides)
        atomic_write(out / "table.md", lambda fh: fh.write(table))
        for label in labels:
            first = next((kept[s.index] for s in specs if s.track_label == label and s.index in kept), None)
            if first is not None:
                write_csv(out / "traces" / f"{_slug(label)}_reference.csv", first.reference,
                          comment=f"reference path of {label} (seed {seeds[0]})")
        if figures:
            _write_figures(out, specs, kept, labels, plan.speeds_kph, plan.controllers)
    return rows


def _write_figures(out: Path, specs: Sequence[RunSpec], kept: Mapping[int, EpisodeResult],
                   labels: Sequence[str], speeds: Sequence[float], names: Sequence[str]) -> None:
    from eval import figures
    for label in labels:
        for speed in speeds:
            runs = {s.controller: kept[s.index] for s in specs
                    if s.track_label == label and s.speed_kph == speed and s.index in kept}
            if not runs:
                continue
            reference = next(iter(runs.values())).reference
            traces = {n: r.trace for n, r in runs.items()}
            completed = {n: bool(r.row["completed"]) for n, r in runs.items()}
            title = f"{label}, speed limit {speed:g} km/h"
            stem = f"{_slug(label)}_{_speed_tag(speed)}kph"
            figures.save_png(figures.plot_tracking(traces, reference, title, controllers=names),
                             out / "figures" / f"{stem}.png")
            figures.save_png(figures.plot_plan(traces, reference, title, controllers=names, completed=completed),
                             out / "figures" / f"{stem}_plan.png")


# --------------------------------------------------------------------------------------------------
# The table
# --------------------------------------------------------------------------------------------------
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
                 "Distance (m)"]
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
                ]) + " |")
        lines.append("")
    if any_incomplete:
        lines += ["† at least one run did not complete the track (left the road or hit the time limit); "
                  "its figures are over the samples up to the end of the run.", ""]
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``compare`` subcommand's options; sets ``func`` so that ``args.func(args)`` runs it."""
    parser.description = "Compare lateral controllers on tracks and speed limits (the paper's Table 1, Figs. 8-10)."
    parser.add_argument("--track", dest="tracks", nargs="+", action="extend", metavar="T",
                        help="track names (paper, double-lane-change, random), circuit names "
                             "(Norisring, BrandsHatch, Zandvoort) or CSV paths; default: paper")
    parser.add_argument("--speeds", nargs="+", metavar="KPH", help="speed limits in km/h; default: 10 15 20")
    parser.add_argument("--controllers", nargs="+", metavar="NAME", help="controller names; default: all that build now (ppo once its model is trained)")
    parser.add_argument("--seeds", type=int, default=1, metavar="N",
                        help="run seeds 0..N-1 (they differ through the env's noise keys or the random track); "
                             "default: 1")
    parser.add_argument("--jobs", type=int, default=1, metavar="J", help="worker processes (0: one per CPU); results do not depend on it; default: 1")
    parser.add_argument("--out", default=DEFAULT_OUT_DIR, metavar="DIR", help="output folder; default: results/")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="env config override, value parsed as JSON when possible (repeatable)")
    parser.add_argument("--start-method", choices=("fork", "spawn", "forkserver"),
                        help="how --jobs starts its workers; default: fork where available, else spawn")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_main, _compare_parser=parser)


def _main(args: argparse.Namespace) -> int:
    parser: argparse.ArgumentParser = args._compare_parser
    try:
        if args.seeds < 1:
            raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
        if os.path.exists(args.out) and not os.path.isdir(args.out):
            raise ValueError(f"--out {args.out!r} exists and is not a folder")
        plan = plan_comparison(tracks=args.tracks or DEFAULT_TRACKS,
                               speeds_kph=args.speeds or DEFAULT_SPEEDS_KPH,
                               controllers=args.controllers, seeds=range(args.seeds),
                               overrides=parse_overrides(args.overrides))
    except ValueError as exc:
        parser.error(str(exc))  # prints usage and the message, exits with status 2
    t0 = time.perf_counter()
    rows = execute(plan, jobs=args.jobs, out_dir=args.out, figures=not args.no_figures,
                   progress=not args.no_progress, start_method=args.start_method)
    print(format_table(rows, plan.overrides))
    print(f"{len(rows)} runs in {time.perf_counter() - t0:.1f} s; outputs in {args.out}", file=sys.stderr)
    return 0
