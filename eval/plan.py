"""The plan of a comparison: every argument checked, then the list of runs.

Everything that can be wrong with a comparison's arguments (an unknown track, controller or config
key, a bad speed or seed) is found here, before any run starts: :func:`plan_comparison` raises
``ValueError`` with the valid choices, and the command line turns that into exit status 2.
"""
from __future__ import annotations

import ast
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from eval.outputs import slug
from eval.runner import env_config

DEFAULT_TRACKS: Tuple[str, ...] = ("paper",)
DEFAULT_SPEEDS_KPH: Tuple[float, ...] = (10.0, 15.0, 20.0)
#: Config keys the comparison sets itself; ``--set`` may not override them.
RESERVED_KEYS = ("track", "speed_limit_kph")
#: At most this many seeds per comparison or sweep (``--seeds``), so that a plan's size is bounded.
MAX_SEEDS = 100_000

TrackSpec = Union[str, os.PathLike, np.ndarray, Tuple[str, Any]]


@dataclass(frozen=True)
class Scenario:
    """A named case of the comparison: a track and the env config it starts from."""

    track: str
    config: Mapping[str, Any]
    doc: str


#: Named scenarios, given like tracks (``--track recovery-10m``): a car that starts beside its path
#: or across it must come back (every controller; :data:`eval.metrics.SETTLE_BAND_M`).
SCENARIOS: Dict[str, Scenario] = {
    "recovery-5m": Scenario("straight", {"initial_lateral_offset_m": 5.0, "max_lateral_error_m": 12.0},
                            "start 5 m beside a straight"),
    "recovery-10m": Scenario("straight", {"initial_lateral_offset_m": 10.0, "max_lateral_error_m": 12.0},
                             "start 10 m beside a straight"),
    "recovery-45deg": Scenario("straight", {"initial_yaw_offset_rad": math.pi / 4, "max_lateral_error_m": 12.0},
                               "start on a straight with a 45 degree heading error"),
}


def resolve_track(spec: TrackSpec, label: Optional[str] = None) -> Tuple[str, Any]:
    """``(label, env track spec)`` for a track name, a CSV path or an (N, 2) array.

    Names are those of :func:`envs.available_tracks` (the real circuits among them) and of
    :data:`SCENARIOS` (the scenario's track), matched without regard to case or a ``.csv`` suffix. A tuple ``(label, spec)`` names an array (or
    overrides a label). Raises ``ValueError`` for a track that does not exist or does not load,
    with the valid names in the message.
    """
    from envs import available_tracks, make_track

    if isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[0], str):
        return resolve_track(spec[1], label=spec[0])
    if isinstance(spec, (str, os.PathLike)):
        text = os.fspath(spec)
        names = available_tracks()
        by_lower = {n.lower(): n for n in names}
        if text in SCENARIOS:
            return text, SCENARIOS[text].track
        if text in names:
            resolved: Any = text
        elif os.path.isfile(text):
            resolved = os.path.abspath(text)
        elif text.lower().removesuffix(".csv") in by_lower:
            resolved = by_lower[text.lower().removesuffix(".csv")]
        else:
            raise ValueError(f"unknown track {text!r}; valid tracks: {', '.join(names)}, scenarios: "
                             f"{', '.join(SCENARIOS)}, or the path of an x_m,y_m CSV file")
        default_label = resolved if resolved in names else Path(text).stem
    else:
        resolved = np.asarray(spec, dtype=float)
        default_label = "array"
    label = label or default_label
    try:
        make_track(resolved)
    except Exception as exc:  # the env's message names the problem
        raise ValueError(f"track {label!r} does not load: {exc}") from None
    return label, resolved


def check_speeds(speeds_kph: Sequence[Any]) -> List[float]:
    """The speed limits as floats (km/h); ``ValueError`` unless each is within the env's bounds."""
    from envs.config import MAX_SPEED_KPH, MIN_SPEED_KPH

    out = []
    for v in speeds_kph:
        try:
            f = float(v)
        except (TypeError, ValueError):
            f = math.nan
        if not MIN_SPEED_KPH <= f <= MAX_SPEED_KPH:
            raise ValueError(f"bad speed {v!r}: speeds are speed limits in km/h from {MIN_SPEED_KPH:g} to "
                             f"{MAX_SPEED_KPH:g}, e.g. 10 15 20")
        out.append(f)
    if not out:
        raise ValueError("no speeds given")
    return out


def check_controllers(names: Optional[Sequence[str]]) -> List[str]:
    """The controller names (when ``None``: every one that builds with default arguments now, e.g.
    ``"ppo"`` only once its model is trained); ``ValueError`` for an unknown or unbuildable one."""
    from agents import available_controllers, make_controller, ready_controllers

    known = available_controllers()
    names = ready_controllers() if names is None else list(names)
    if not names:
        raise ValueError(f"no controllers given; known controllers: {', '.join(known)}")
    for name in names:
        make_controller(name)  # raises ValueError listing the known names
    return names


def parse_value(text: str) -> Any:
    """A ``--set`` value: a JSON (or Python) literal when it parses, else the string itself;
    ``ValueError`` for a literal nested too deeply to parse."""
    try:
        try:
            return json.loads(text)
        except ValueError:
            try:
                return ast.literal_eval(text)
            except (ValueError, SyntaxError):
                return text
    except (RecursionError, MemoryError):
        raise ValueError(f"value {text[:40]!r}... is nested too deeply") from None


def parse_overrides(items: Optional[Sequence[str]], option: str = "--set") -> Dict[str, Any]:
    """``["key=value", ...]`` -> dict, values by :func:`parse_value`; errors name ``option``."""
    out: Dict[str, Any] = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"bad {option} {item!r}: expected key=value")
        if key in out:
            raise ValueError(f"{option} {key} given twice")
        out[key] = parse_value(text)
    return out


def check_overrides(overrides: Mapping[str, Any], track: Any, speed_kph: float) -> Tuple[int, ...]:
    """Build the env once with the overrides; ``ValueError`` (the env's, listing valid keys) if bad.

    Returns the env's observation shape."""
    reserved = [k for k in overrides if k in RESERVED_KEYS]
    if reserved:
        raise ValueError(f"--set cannot set {', '.join(reserved)}: use --track / --speeds")
    import gymnasium as gym

    import envs
    try:
        env = gym.make(envs.ENV_ID, config=env_config(track, speed_kph, overrides))
    except (ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"bad env config: {exc}") from None
    shape = tuple(env.observation_space.shape)
    env.close()
    return shape


def check_env_config(track: Any, speed_kph: float, overrides: Mapping[str, Any]) -> None:
    """``ValueError`` if the env config of one run is bad: every key's bounds and every cross-check
    (e.g. ``initial_speed_kph`` against this speed), and the vehicle parameters, without building
    the env (cheap enough to call for every track and speed of a plan)."""
    from envs.config import ENV_CONFIG
    from envs.vehicle import VehicleParams

    VehicleParams.from_config(ENV_CONFIG.validate({**ENV_CONFIG.defaults(), **env_config(track, speed_kph, overrides)}))


def check_model_seeds(names: Sequence[str], model_seeds: Optional[Sequence[int]],
                      observation_shape: Tuple[int, ...]) -> Dict[str, List[Optional[int]]]:
    """``{controller: [model seed, ...]}``: the training seeds of each learned agent (default: every
    shipped one; ``[None]`` for a classical controller). Each model is loaded and its observation
    shape checked against the env's: ``ValueError`` naming both shapes, or a missing model, before
    any run."""
    from agents import make_controller
    from agents.learned import CONTROLLERS, shipped_seeds

    out: Dict[str, List[Optional[int]]] = {}
    for name in names:
        if name not in CONTROLLERS:
            out[name] = [None]
            continue
        seeds = shipped_seeds(name) if model_seeds is None else list(dict.fromkeys(int(k) for k in model_seeds))
        if not seeds:
            raise ValueError(f"no {name!r} models found; train them with `make train`")
        for k in seeds:
            make_controller(name, seed=k).check_observation(observation_shape)
        out[name] = seeds
    return out


@dataclass(frozen=True)
class RunSpec:
    """One run of a plan; ``index`` is its row number in the results."""

    index: int
    track_label: str
    track: Any
    speed_kph: float
    controller: str
    seed: int
    overrides: Mapping[str, Any] = field(default_factory=dict)
    #: the training seed of a learned agent's model (``None`` for a classical controller)
    model_seed: Optional[int] = None


@dataclass
class Plan:
    """A checked comparison: the runs in row order and what the outputs need to know about them."""

    specs: List[RunSpec]
    tracks: List[Tuple[str, Any]]
    speeds_kph: List[float]
    controllers: List[str]
    seeds: List[int]
    overrides: Dict[str, Any]
    #: per controller, the training seeds of its models (``[None]`` for a classical one)
    model_seeds: Dict[str, List[Optional[int]]] = field(default_factory=dict)


def plan_comparison(tracks: Sequence[TrackSpec] = DEFAULT_TRACKS,
                    speeds_kph: Sequence[float] = DEFAULT_SPEEDS_KPH,
                    controllers: Optional[Sequence[str]] = None,
                    seeds: Sequence[int] = (0,),
                    overrides: Optional[Mapping[str, Any]] = None,
                    model_seeds: Optional[Sequence[int]] = None) -> Plan:
    """Check every argument and list the runs (track, speed, controller, model seed, seed order).

    ``model_seeds``: the training seeds of the learned agents' models (default: every shipped one).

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
    slugs: Dict[str, str] = {}
    for label, _ in resolved:
        other = slugs.setdefault(slug(label), label)
        if other != label:
            raise ValueError(f"tracks {other!r} and {label!r} would write the same output files "
                             f"({slug(label)!r}); rename one or pass (label, spec) pairs")
    speeds = list(dict.fromkeys(check_speeds(speeds_kph)))
    names = list(dict.fromkeys(check_controllers(controllers)))
    seeds = list(itertools.islice(seeds, MAX_SEEDS + 1))  # a range or generator is not listed whole
    if len(seeds) > MAX_SEEDS:
        raise ValueError(f"more than {MAX_SEEDS} seeds; at most {MAX_SEEDS}")
    seeds = list(dict.fromkeys(int(s) for s in seeds))
    if not seeds or any(s < 0 for s in seeds):
        raise ValueError(f"seeds must be a non-empty list of integers >= 0, got {seeds}")
    shape = check_overrides(overrides, resolved[0][1], speeds[0])
    by_model = check_model_seeds(names, model_seeds, shape)
    per_track: Dict[str, Dict[str, Any]] = {}
    for label, track in resolved:
        extra = dict(SCENARIOS[label].config) if label in SCENARIOS else {}
        clash = sorted(set(extra) & set(overrides))
        if clash:
            raise ValueError(f"scenario {label!r} sets {', '.join(clash)} itself; drop --set {clash[0]}")
        per_track[label] = {**overrides, **extra}
        if extra:
            check_overrides(per_track[label], track, speeds[0])
        for speed in speeds:  # the cross-checks that depend on the speed, before any run
            try:
                check_env_config(track, speed, per_track[label])
            except (ValueError, TypeError) as exc:
                raise ValueError(f"bad env config on {label} at {speed:g} km/h: {exc}") from None
    specs: List[RunSpec] = []
    for label, track in resolved:
        for speed in speeds:
            for name in names:
                for model_seed in by_model[name]:
                    for seed in seeds:
                        specs.append(RunSpec(len(specs), label, track, speed, name, seed, per_track[label],
                                             model_seed))
    return Plan(specs, resolved, speeds, names, seeds, overrides, by_model)
