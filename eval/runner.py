"""One run: a controller drives one episode of ``lane-following-v0``; its row, trace and reference.

:func:`run_episode` is what every cell of the comparison (and of a sweep) is. It makes the env,
drives it with :func:`agents.rollout` (the project's one episode loop), records a per-cycle trace
(:data:`TRACE_COLUMNS`) and scores it with every metric of :data:`eval.metrics.METRICS`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from eval import metrics

#: Per-control-cycle columns of a trace. Row 0 is the state at reset; row i the state after step i.
#: ``steering_wheel_command`` is the command as the env applied it in the step that led to the row;
#: ``cycle_time_s`` the time the controller took to compute the next command from the row's state
#: (NaN on the last row); ``reward`` is NaN on row 0.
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
_FROM_INFO = TRACE_COLUMNS[:11]

#: The fields of a results row before the metrics: which run it is and how it ended.
RUN_FIELDS: Tuple[str, ...] = ("controller", "model_seed", "track", "speed_kph", "seed", "completed", "outcome")
#: The fields after the metrics: how often the controller left its main law (the clothoid
#: controller's and the MPC's ``recovery_count`` and ``fallback_count``; empty for the others),
#: facts of the run's env, and the trace file.
CONTEXT_FIELDS: Tuple[str, ...] = ("recovery_cycles", "fallback_cycles", "control_rate_hz", "path_length_m",
                                   "trace")


def row_fields() -> List[str]:
    """Every field of a comparison's results row, in order: the run, every metric, the multiples of
    the bound (:data:`eval.bound.ROW_FIELDS`), the context."""
    from eval.bound import ROW_FIELDS as BOUND_FIELDS
    return [*RUN_FIELDS, *metrics.METRIC_NAMES, *BOUND_FIELDS, *CONTEXT_FIELDS]


@dataclass
class EpisodeResult:
    """One run: its results row, its per-cycle trace and the reference path it drove."""

    row: Dict[str, Any]
    trace: Dict[str, np.ndarray]
    reference: Dict[str, np.ndarray]


def env_config(track: Any, speed_kph: float, overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """The env config of one run: the overrides, the track and the speed limit."""
    return {**dict(overrides or {}), "track": track, "speed_limit_kph": float(speed_kph)}


def run_episode(controller: str, track: Any, speed_kph: float, seed: int = 0,
                overrides: Optional[Mapping[str, Any]] = None,
                controller_kwargs: Optional[Mapping[str, Any]] = None,
                track_label: Optional[str] = None, env=None) -> EpisodeResult:
    """Drive one episode of ``controller`` on ``track`` at the ``speed_kph`` limit from ``seed``.

    Args:
        controller: a name of :func:`agents.make_controller`.
        track: an env track spec (a name of :func:`envs.available_tracks`, a CSV path, an array);
            :func:`eval.plan.resolve_track` turns user input into one.
        speed_kph: the speed limit (km/h).
        seed: the reset seed.
        overrides: further env config keys.
        controller_kwargs: keyword parameters of the controller.
        track_label: the row's ``track`` (default: the track spec if it is a string, else ``"array"``).
        env: an env to reuse (it is reconfigured with the run's config); default: a new one.

    Returns:
        The row (``trace`` is set by the caller that writes the trace file), the trace and the
        reference path. Leaving the road ends the run with ``completed`` false; it is not an error.
    """
    import gymnasium as gym

    import envs
    from agents import make_controller, rollout

    config = env_config(track, speed_kph, overrides)
    own_env = env is None
    if own_env:
        env = gym.make(envs.ENV_ID, config=config)
    else:
        env.unwrapped.configure(config)
    try:
        ctrl = make_controller(controller, **dict(controller_kwargs or {}))
        infos: List[Mapping[str, Any]] = []
        rewards: List[float] = []
        cycles: List[float] = []

        def record(step) -> None:
            infos.append(step.info)
            rewards.append(step.reward)
            cycles.append(step.cycle_time_s)

        episode = rollout(env, ctrl, seed=int(seed), on_step=record)
        base = env.unwrapped
        path = base.path
        reference = {"s": np.asarray(path.s, float), "x": np.asarray(path.x, float),
                     "y": np.asarray(path.y, float), "heading": np.asarray(path.heading, float),
                     "curvature": np.asarray(path.curvature, float)}
        control_rate_hz = float(base.config["policy_frequency"])
    finally:
        if own_env:
            env.close()

    rows = [episode.reset_info] + infos
    trace = {c: np.array([float(info[c]) for info in rows], dtype=float) for c in _FROM_INFO}
    trace["reward"] = np.array([float("nan")] + rewards, dtype=float)
    trace["cycle_time_s"] = np.array(cycles + [float("nan")], dtype=float)
    completed = episode.completed
    outcome = "completed" if completed else ("left_road" if episode.terminated else "time_limit")
    label = track_label if track_label is not None else (track if isinstance(track, str) else "array")
    row: Dict[str, Any] = {
        "controller": controller, "model_seed": (None if controller_kwargs is None
                                                  else dict(controller_kwargs).get("seed")), "track": str(label), "speed_kph": float(speed_kph), "seed": int(seed),
        "completed": completed, "outcome": outcome,
        **metrics.trace_metrics(trace),
        "recovery_cycles": getattr(ctrl, "recovery_count", None), "fallback_cycles": getattr(ctrl, "fallback_count", None),
        "control_rate_hz": control_rate_hz, "path_length_m": float(path.length),
    }
    return EpisodeResult(row=row, trace=trace, reference=reference)
