"""The paper's Eqs. 17-20 and the comfort figures against values worked out by hand."""
import math

import numpy as np
import pytest

from eval import metrics


def test_table1_figures_by_hand():
    lateral = [0.0, 0.1, -0.3, 0.2]          # m
    yaw = [0.01, -0.02, 0.0, 0.02]           # rad
    assert metrics.max_lateral_error(lateral) == pytest.approx(0.3)                           # Eq. 17
    assert metrics.max_yaw_error(yaw) == pytest.approx(0.02)                                  # Eq. 18
    assert metrics.rms_lateral_error(lateral) == pytest.approx(math.sqrt(0.14 / 4))           # Eq. 19
    assert metrics.rms_yaw_error(yaw) == pytest.approx(math.sqrt(0.0009 / 4))                 # Eq. 20


def test_rms_of_a_constant_and_of_a_sine():
    assert metrics.rms([-2.0, 2.0, 2.0]) == pytest.approx(2.0)
    t = np.linspace(0.0, 1.0, 1000, endpoint=False)
    assert metrics.rms(3.0 * np.sin(2 * np.pi * t)) == pytest.approx(3.0 / math.sqrt(2), rel=1e-9)


def test_rms_rate_by_hand():
    # rates 10, -10, 0 rad/s over 0.1 s steps
    assert metrics.rms_rate([0.0, 1.0, 0.0, 0.0], [0.0, 0.1, 0.2, 0.3]) == pytest.approx(math.sqrt(200 / 3))
    # a ramp of 2 rad/s has RMS rate 2, whatever the sampling
    t = np.cumsum(np.r_[0.0, np.full(50, 0.01), np.full(50, 0.02)])
    assert metrics.rms_rate(2.0 * t, t) == pytest.approx(2.0)
    assert metrics.rms_rate([1.0], [0.0]) == 0.0


def test_peak_lateral_acceleration_on_a_circle():
    # radius 10 m at 5 m/s: v^2 / R = 2.5 m/s^2; heading wraps past pi and must be unwrapped.
    v, radius, dt = 5.0, 10.0, 0.01
    t = np.arange(0.0, 20.0, dt)
    heading = np.angle(np.exp(1j * (v / radius) * t))
    a = metrics.peak_lateral_acceleration(heading, np.full_like(t, v), t)
    assert a == pytest.approx(v * v / radius, rel=1e-9)
    # a straight line has none
    assert metrics.peak_lateral_acceleration(np.zeros(5), np.full(5, 3.0), np.arange(5.0)) == 0.0


def test_peak_lateral_acceleration_uses_the_mean_speed_of_each_step():
    # heading 0 -> 0.1 rad in 0.5 s at speeds 1 -> 3 m/s: |2 * 0.2| = 0.4 m/s^2
    assert metrics.peak_lateral_acceleration([0.0, 0.1], [1.0, 3.0], [0.0, 0.5]) == pytest.approx(0.4)


def test_trace_metrics_computes_every_registered_metric():
    trace = {"time": np.array([0.0, 0.01, 0.02]), "lateral_error": np.array([0.0, -0.2, 0.1]),
             "yaw_error": np.array([0.0, 0.05, 0.0]), "steering_wheel_command": np.array([0.0, 0.1, 0.1]),
             "heading": np.array([0.0, 0.0, 0.01]), "speed": np.array([2.0, 2.0, 2.0]),
             "s": np.array([0.0, 0.02, 0.04]), "x": np.array([0.0, 0.02, 0.04]), "y": np.zeros(3),
             "cycle_time_s": np.array([1e-4, 3e-4, np.nan])}
    m = metrics.trace_metrics(trace)
    assert list(m) == [metric.name for metric in metrics.METRICS]
    assert m["steps"] == 2 and m["mean_cycle_time_s"] == pytest.approx(2e-4)
    assert m["max_lateral_m"] == pytest.approx(0.2)
    assert m["max_yaw_rad"] == pytest.approx(0.05)
    assert m["rms_steering_rate_rad_s"] == pytest.approx(math.sqrt(50.0))
    assert m["peak_lateral_accel_mps2"] == pytest.approx(2.0)


@pytest.mark.parametrize("bad", [[], [0.0, float("nan")]])
def test_empty_or_nan_signal_is_an_error(bad):
    with pytest.raises(ValueError):
        metrics.max_lateral_error(bad)


def test_time_must_increase():
    with pytest.raises(ValueError, match="increasing"):
        metrics.rms_rate([0.0, 1.0], [0.0, 0.0])


def test_settle_distance_by_hand():
    s = np.arange(6.0)
    assert metrics.settle_distance([0.0, 0.05, -0.05, 0.0, 0.0, 0.0], s) == 0.0   # never leaves the band
    assert metrics.settle_distance([5.0, 2.0, 0.5, 0.05, 0.0, 0.0], s) == 3.0      # within 0.1 m from s = 3
    assert math.isnan(metrics.settle_distance([5.0, 2.0, 0.5, 0.05, 0.0, 0.3], s))  # leaves it again at the end
    # turned round: it settles 8 m behind its start, following the path backwards -- not a recovery
    assert math.isnan(metrics.settle_distance([10.0, 4.0, 0.5, 0.0, 0.0, 0.0], [0.0, 1.0, -2.0, -8.0, -9.0, -10.0]))
