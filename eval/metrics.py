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
"""
from __future__ import annotations

from typing import Dict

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
    "tracking_metrics",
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


def tracking_metrics(trace: Dict[str, np.ndarray]) -> Dict[str, float]:
    """All figures of one run from its trace columns (the names of ``eval.compare.TRACE_COLUMNS``).

    Needs ``time``, ``lateral_error``, ``yaw_error``, ``steering_wheel_command``, ``heading`` and
    ``speed``. Returns ``max_lateral_m``, ``rms_lateral_m``, ``max_yaw_rad``, ``rms_yaw_rad``
    (Eqs. 17-20), ``rms_steering_rate_rad_s`` (of the steering-wheel command as applied) and
    ``peak_lateral_accel_mps2``.
    """
    return {
        "max_lateral_m": max_lateral_error(trace["lateral_error"]),
        "rms_lateral_m": rms_lateral_error(trace["lateral_error"]),
        "max_yaw_rad": max_yaw_error(trace["yaw_error"]),
        "rms_yaw_rad": rms_yaw_error(trace["yaw_error"]),
        "rms_steering_rate_rad_s": rms_rate(trace["steering_wheel_command"], trace["time"]),
        "peak_lateral_accel_mps2": peak_lateral_acceleration(trace["heading"], trace["speed"], trace["time"]),
    }
