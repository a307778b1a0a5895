"""Tracking metrics: the paper's Eqs. 17-20 and two comfort figures, as pure functions on arrays.

Every function takes 1-D arrays sampled once per control cycle (the env's ``info`` at reset and after
every step) and returns a float. Units are SI and radians:

======================================  =============================================  ========
function                                what                                           unit
======================================  =============================================  ========
:func:`max_lateral_error`               Eq. 17, max_i |e_d,i|                          m
:func:`max_yaw_error`                   Eq. 18, max_i |e_theta,i|                      rad
:func:`rms_lateral_error`               Eq. 19, sqrt(1/N sum_i e_d,i^2)                m
:func:`rms_yaw_error`                   Eq. 20, sqrt(1/N sum_i e_theta,i^2)            rad
:func:`rms_rate`                        RMS of the finite-difference rate of a signal  unit/s
:func:`peak_lateral_acceleration`       max |v * d(heading)/dt| of the driven path     m/s^2
======================================  =============================================  ========

The paper calls Eqs. 19 and 20 "average" deviations but writes (and names) them as root mean
squares over the N samples; that is what is computed here.

An empty signal has no figure: every function raises ``ValueError`` on it (and on NaN), rather
than returning a number that could be mistaken for a measurement.

:data:`METRICS` names every figure of a run once: a run's results row holds each of them
(:func:`trace_metrics`), so a metric added there reaches results.json, results.csv and the sweeps.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Dict, Mapping, Tuple

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "max_abs",
    "rms",
    "max_lateral_error",
    "max_yaw_error",
    "rms_lateral_error",
    "rms_yaw_error",
    "rms_rate",
    "peak_lateral_acceleration",
    "settle_distance",
    "Metric",
    "METRICS",
    "METRIC_NAMES",
    "TIMING_METRICS",
    "trace_metrics",
]


def _signal(values: ArrayLike, name: str = "signal") -> np.ndarray:
    x = np.asarray(values, dtype=float).reshape(-1)
    if x.size == 0:
        raise ValueError(f"{name} is empty")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} has non-finite values")
    return x


def max_abs(values: ArrayLike) -> float:
    """max_i |x_i| (same unit as ``values``)."""
    return float(np.max(np.abs(_signal(values))))


def rms(values: ArrayLike) -> float:
    """sqrt(1/N * sum_i x_i^2) (same unit as ``values``)."""
    x = _signal(values)
    return float(np.sqrt(np.mean(x * x)))


def max_lateral_error(lateral_error_m: ArrayLike) -> float:
    """Eq. 17: the maximum absolute lateral deviation from the reference path (m)."""
    return max_abs(lateral_error_m)


def max_yaw_error(yaw_error_rad: ArrayLike) -> float:
    """Eq. 18: the maximum absolute yaw (heading) deviation from the reference path (rad)."""
    return max_abs(yaw_error_rad)


def rms_lateral_error(lateral_error_m: ArrayLike) -> float:
    """Eq. 19: the root-mean-square lateral deviation over the N samples (m)."""
    return rms(lateral_error_m)


def rms_yaw_error(yaw_error_rad: ArrayLike) -> float:
    """Eq. 20: the root-mean-square yaw deviation over the N samples (rad)."""
    return rms(yaw_error_rad)


def rms_rate(values: ArrayLike, time_s: ArrayLike) -> float:
    """RMS of the rate of change of ``values`` (unit/s), by first differences over ``time_s`` (s).

    For a steering-wheel angle in rad this is the RMS steering-wheel rate in rad/s. With fewer than
    two samples there is no rate and the result is 0.0.
    """
    x = _signal(values, "values")
    t = _signal(time_s, "time_s")
    if x.shape != t.shape:
        raise ValueError(f"values and time_s differ in length: {x.size} != {t.size}")
    if x.size < 2:
        return 0.0
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValueError("time_s must be strictly increasing")
    return rms(np.diff(x) / dt)


def peak_lateral_acceleration(heading_rad: ArrayLike, speed_mps: ArrayLike, time_s: ArrayLike) -> float:
    """max_i |v_i * yaw_rate_i| (m/s^2): the peak centripetal acceleration of the driven path.

    The yaw rate is the first difference of the unwrapped ``heading_rad`` over ``time_s`` and the
    speed the mean of the two samples it spans, so for a path of curvature kappa driven at speed v
    this is v^2 * |kappa|. With fewer than two samples the result is 0.0.
    """
    h = _signal(heading_rad, "heading_rad")
    v = _signal(speed_mps, "speed_mps")
    t = _signal(time_s, "time_s")
    if not (h.shape == v.shape == t.shape):
        raise ValueError(f"heading, speed and time differ in length: {h.size}, {v.size}, {t.size}")
    if h.size < 2:
        return 0.0
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValueError("time_s must be strictly increasing")
    yaw_rate = np.diff(np.unwrap(h)) / dt
    v_mid = 0.5 * (v[1:] + v[:-1])
    return float(np.max(np.abs(v_mid * yaw_rate)))


# --------------------------------------------------------------------------------------------------
# The metrics of a run: each defined once here; a results row holds every one of them
# --------------------------------------------------------------------------------------------------
Trace = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Metric:
    """One figure of a run, computed from its trace (the columns of ``eval.runner.TRACE_COLUMNS``).

    Attributes:
        name: the results field (a column of results.csv), its unit in the suffix.
        doc: one line, with the paper's equation where there is one.
        compute: ``compute(trace) -> float``.
        timing: a wall-clock measurement (differs between otherwise identical runs).
    """

    name: str
    doc: str
    compute: Callable[[Trace], float]
    timing: bool = False


def _mean_cycle(trace: Trace) -> float:
    cycle = np.asarray(trace["cycle_time_s"], dtype=float)
    cycle = cycle[np.isfinite(cycle)]
    return float(np.mean(cycle)) if cycle.size else float("nan")


def _arr(trace: Trace, name: str) -> np.ndarray:
    return np.asarray(trace[name], dtype=float)


#: The band a recovering run must stay within to count as settled (m).
SETTLE_BAND_M = 0.1


def settle_distance(lateral_error_m: ArrayLike, s_m: ArrayLike, band_m: float = SETTLE_BAND_M) -> float:
    """Arc length (m) driven from the start until |lateral error| stays within ``band_m`` for the rest
    of the run: 0 for a run that never leaves the band, NaN for one that does not settle before it ends
    or settles behind its start (a car that turned round and follows the path backwards)."""
    e = np.abs(_signal(lateral_error_m, "lateral_error_m"))
    s = _signal(s_m, "s_m")
    outside = np.flatnonzero(e > band_m)
    if not outside.size:
        return 0.0
    last = outside[-1]
    gained = float(s[last + 1] - s[0]) if last + 1 < e.size else float("nan")
    return gained if gained >= 0.0 else float("nan")


#: Every metric of a run, in the order of the results' columns.
METRICS: Tuple[Metric, ...] = (
    Metric("max_lateral_m", "Eq. 17, max |lateral error| (m)", lambda t: max_lateral_error(t["lateral_error"])),
    Metric("rms_lateral_m", "Eq. 19, RMS lateral error (m)", lambda t: rms_lateral_error(t["lateral_error"])),
    Metric("max_yaw_rad", "Eq. 18, max |yaw error| (rad)", lambda t: max_yaw_error(t["yaw_error"])),
    Metric("rms_yaw_rad", "Eq. 20, RMS yaw error (rad)", lambda t: rms_yaw_error(t["yaw_error"])),
    Metric("rms_steering_rate_rad_s", "RMS rate of the steering-wheel command as applied (rad/s)",
           lambda t: rms_rate(t["steering_wheel_command"], t["time"])),
    Metric("peak_lateral_accel_mps2", "peak v * yaw rate of the driven path (m/s^2)",
           lambda t: peak_lateral_acceleration(t["heading"], t["speed"], t["time"])),
    Metric("mean_cycle_time_s", "mean wall time of one controller cycle (s)", _mean_cycle, timing=True),
    Metric("steps", "control cycles driven", lambda t: int(_arr(t, "time").size - 1)),
    Metric("duration_s", "simulated time driven (s)", lambda t: float(_arr(t, "time")[-1] - _arr(t, "time")[0])),
    Metric("distance_m", "length of the driven rear-axle path (m)",
           lambda t: float(np.sum(np.hypot(np.diff(_arr(t, "x")), np.diff(_arr(t, "y")))))),
    Metric("progress_m", "arc length gained along the reference (m)",
           lambda t: float(_arr(t, "s")[-1] - _arr(t, "s")[0])),
    Metric("settle_distance_m", f"arc length driven until |lateral error| stays within {SETTLE_BAND_M:g} m "
                                "(NaN: it never does)", lambda t: settle_distance(t["lateral_error"], t["s"])),
)
METRIC_NAMES: Tuple[str, ...] = tuple(m.name for m in METRICS)
#: The metrics that are wall-clock measurements.
TIMING_METRICS: Tuple[str, ...] = tuple(m.name for m in METRICS if m.timing)


def trace_metrics(trace: Trace) -> Dict[str, float]:
    """Every metric of :data:`METRICS` for one run's trace, in order.

    The trace needs ``time``, ``s``, ``x``, ``y``, ``heading``, ``lateral_error``, ``yaw_error``,
    ``steering_wheel_command``, ``speed`` and ``cycle_time_s``.
    """
    return {m.name: m.compute(trace) for m in METRICS}
