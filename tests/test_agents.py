"""Unit tests of the controllers' equations (paper Eqs. 8-16) and of the controller interface."""
import functools
import math

import numpy as np
import pytest

from agents import available_controllers, make_controller
from agents.clothoid_tracking import (ClothoidTrackingController, MovingAverage, max_curvature,
                                      max_curvature_rate, min_first_arc_length, predict_after_delay)
from agents.pure_pursuit import PurePursuitController, lookahead_distance
from envs.path import ReferencePath
from envs.vehicle import VehicleParams, VehicleState

P = VehicleParams()


def _integrate_arc(x, y, th, v, kappa, t, n=20000):
    """Reference: the unicycle x' = v cos th, y' = v sin th, th' = v kappa with RK4 steps."""
    h = t / n

    def f(state):
        return np.array([v * math.cos(state[2]), v * math.sin(state[2]), v * kappa])

    s = np.array([x, y, th], dtype=float)
    for _ in range(n):
        k1 = f(s); k2 = f(s + h / 2 * k1); k3 = f(s + h / 2 * k2); k4 = f(s + h * k3)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


@pytest.mark.parametrize("kappa", [0.0, 1e-12, 0.05, -0.168, 0.3])
@pytest.mark.parametrize("heading", [0.0, 1.0, -2.5])
def test_delay_prediction_matches_exact_arc(kappa, heading):
    x, y, v, t1 = 3.0, -2.0, 5.0, 0.1
    xg, yg, thg, kg = predict_after_delay(x, y, heading, v, kappa, t1)
    ref = _integrate_arc(x, y, heading, v, kappa, t1, n=2000)
    assert xg == pytest.approx(ref[0], abs=1e-9)
    assert yg == pytest.approx(ref[1], abs=1e-9)
    assert thg == pytest.approx(ref[2], abs=1e-12)
    assert kg == kappa


def test_delay_prediction_straight_limit_is_exact():
    xg, yg, thg, _ = predict_after_delay(0.0, 0.0, 0.0, 4.0, 0.0, 0.25)
    assert (xg, yg, thg) == (1.0, 0.0, 0.0)


def test_max_curvature_eq10():
    geometric = math.tan(P.max_front_wheel_angle_rad) / P.wheelbase_m
    assert max_curvature(0.05, P, 3.0) == pytest.approx(geometric)           # below v_slow
    assert max_curvature(10.0, P, 3.0) == pytest.approx(3.0 / 100.0)          # a_y / v^2
    assert max_curvature(2.0, P, 3.0) == pytest.approx(0.75)                  # Eq. 10 as written
    assert max_curvature(2.0, P, 3.0, cap_at_steering_limit=True) == pytest.approx(geometric)


def test_max_curvature_rate_eq11():
    assert max_curvature_rate(0.05, 0.0, P) == 0.5                            # experienced value
    v, d = 5.0, 0.2
    expected = P.max_steering_wheel_rate / (P.steering_ratio * P.wheelbase_m * v * math.cos(d) ** 2)
    assert max_curvature_rate(v, d, P) == pytest.approx(expected)


def test_min_length_eq12():
    assert min_first_arc_length(1.5) == 1.0
    assert min_first_arc_length(2.0) == 1.0
    assert min_first_arc_length(5.0) == 2.5


def test_moving_average():
    ma = MovingAverage(3)
    assert [ma(v) for v in (3.0, 6.0, 9.0, 12.0)] == [3.0, 4.5, 6.0, 9.0]
    ma.reset()
    assert ma(1.0) == 1.0
    with pytest.raises(ValueError):
        MovingAverage(0)


@functools.lru_cache(maxsize=None)
def _circle_path(radius, n=300):
    t = np.linspace(0.0, 1.5 * math.pi, n)
    return ReferencePath.from_waypoints(np.c_[radius * np.sin(t), radius * (1 - np.cos(t))], name="circle")


def test_pure_pursuit_lookahead_eq15():
    assert lookahead_distance(9.9 / 3.6) == 5.0
    assert lookahead_distance(10.0 / 3.6) == pytest.approx(5.0)
    assert lookahead_distance(20.0 / 3.6) == pytest.approx(10.0)
    assert lookahead_distance(49.0 / 3.6) == pytest.approx(24.5)
    assert lookahead_distance(60.0 / 3.6) == 25.0


@pytest.mark.parametrize("speed_kph", [8.0, 15.0, 20.0])
def test_pure_pursuit_commands_the_circle_curvature(speed_kph):
    radius = 20.0
    path = _circle_path(radius)
    pp = PurePursuitController()
    pp.reset(path, P)
    # On the circle, tangent to it: the look-ahead chord gives alpha = asin(l_d / 2R) and Eq. 16
    # then gives delta = atan(L / R), the circle's curvature.
    x, y, th, _ = path.interpolate(30.0)
    cmd = pp.act(VehicleState(float(x), float(y), float(th), speed_kph / 3.6, 0.0, 0.0))
    kappa = math.tan(cmd / P.steering_ratio) / P.wheelbase_m
    assert kappa == pytest.approx(1.0 / radius, rel=5e-3)


@functools.lru_cache(maxsize=None)
def _straight_path(length=100.0):
    return ReferencePath.from_waypoints(np.c_[np.linspace(0, length, 201), np.zeros(201)], name="straight")


def test_clothoid_on_the_path_commands_zero():
    path = _straight_path()
    ctrl = make_controller("clothoid")
    ctrl.reset(path, P)
    for _ in range(10):
        cmd = ctrl.act(VehicleState(10.0, 0.0, 0.0, 4.0, 0.0, 0.0))
    assert abs(cmd) < 1e-6
    assert not ctrl.cycle.fallback


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_clothoid_steers_back_towards_the_path(side):
    path = _straight_path()
    ctrl = make_controller("clothoid", filter_window=1)
    ctrl.reset(path, P)
    cmd = ctrl.act(VehicleState(10.0, side * 0.5, 0.0, 4.0, 0.0, 0.0))
    assert np.sign(cmd) == -side
    assert not ctrl.cycle.fallback
    # The chosen end point is the nearest valid one: the next nearer candidate violates a constraint.
    assert ctrl.cycle.chosen_end_s > ctrl.cycle.s_start


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_clothoid_recovery_steers_on_the_arc_to_a_far_path_point(side):
    # The same case beyond the recovery threshold: the arc through the point 4 |e| ahead, not the fallback.
    path = _straight_path(300.0)
    ctrl = make_controller("clothoid", filter_window=1, s_init=4.0, interval_time=0.3)
    ctrl.reset(path, P)
    ctrl.act(VehicleState(10.0, side * 3.0, 0.0, 15.0, 0.0, 0.0))
    c = ctrl.cycle
    assert c.recovery and not c.fallback and ctrl.recovery_count == 1
    xg, yg = c.predicted_pose[:2]
    d = 12.0  # reach = 4 * 3 m
    alpha = math.atan2(-yg, d)
    assert c.kappa_preview == pytest.approx(max(-P.max_curvature, min(P.max_curvature, 2 * math.sin(alpha) / math.hypot(d, yg))))
    assert np.sign(c.target_steering_wheel) == -side


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_clothoid_fallback_uses_max_curvature_rate(side):
    # 3 m off a straight at 15 m/s with a 4.5 m interval: every S[0] is shorter than Eq. 12 asks
    # and turns faster than Eq. 11 allows.
    path = _straight_path(300.0)
    ctrl = make_controller("clothoid", filter_window=1, s_init=4.0, interval_time=0.3, recovery_threshold=5.0)
    ctrl.reset(path, P)
    v = 15.0
    ctrl.act(VehicleState(10.0, side * 3.0, 0.0, v, 0.0, 0.0))
    assert ctrl.cycle.fallback and not ctrl.cycle.recovery
    dkmax = max_curvature_rate(v, 0.0, P)
    assert ctrl.cycle.dkappa == pytest.approx(-side * dkmax)
    # Eq. 13 with kappa_v = 0
    expected = P.steering_ratio * math.atan(P.wheelbase_m * (-side * dkmax) * v * ctrl.t2)
    assert ctrl.cycle.target_steering_wheel == pytest.approx(expected)


def test_no_path_holds_previous_command():
    for name in ("clothoid", "pure-pursuit", "stanley"):
        ctrl = make_controller(name)
        ctrl.reset(_straight_path(), P)
        first = ctrl.act(VehicleState(10.0, 0.7, 0.1, 4.0, 0.0, 0.0))
        ctrl.path = None  # the planner sent no usable path
        assert ctrl.act(VehicleState(12.0, -0.7, -0.1, 4.0, 0.0, 0.0)) == first


def test_delay_parameter_follows_vehicle():
    ctrl = ClothoidTrackingController()
    ctrl.reset(_straight_path(), VehicleParams(comm_delay_s=0.25))
    assert ctrl.t1 == 0.25
    ctrl = ClothoidTrackingController(t1=0.05)
    ctrl.reset(_straight_path(), VehicleParams(comm_delay_s=0.25))
    assert ctrl.t1 == 0.05


def test_registry_and_bad_parameters():
    assert {"clothoid", "pure-pursuit", "stanley"} <= set(available_controllers())
    with pytest.raises(ValueError, match="known controllers: clothoid, pure-pursuit, stanley"):
        make_controller("lqr")
    with pytest.raises(ValueError, match="bad parameters"):
        make_controller("pure-pursuit", lookahead=3.0)
    with pytest.raises(ValueError, match="t2"):
        make_controller("clothoid", t2=float("nan"))
    for bad, says in ((dict(t1=1e300), r"t1 must be in \[0, 5\] s"), (dict(t2=True), "t2 must be a finite number"),
                      (dict(s_init=1e9), r"s_init must be a finite number in \[0, 1000\]"),
                      (dict(recovery_reach=1e9), r"recovery_reach must be a finite number in \(0, 1000\]")):
        with pytest.raises(ValueError, match=says):
            make_controller("clothoid", **bad)
    with pytest.raises(ValueError, match="preview"):
        make_controller("clothoid", preview="eq99")
    with pytest.raises(ValueError, match="gain"):
        make_controller("stanley", gain=-1.0)


def test_action_adapter_saturates_and_rejects_nan():
    ctrl = make_controller("pure-pursuit")
    ctrl.reset(_straight_path(), P)
    assert P.steering_wheel_to_action(1e3)[0] == 1.0
    assert P.steering_wheel_to_action(-1e3)[0] == -1.0
    assert P.action_to_steering_wheel(P.steering_wheel_to_action(1.0)) == pytest.approx(1.0, rel=1e-6)
    with pytest.raises(ValueError, match="finite"):
        P.steering_wheel_to_action(float("nan"))


# -- issue 13: named errors and bounded work -----------------------------------------------------
_GOOD_STATE = dict(x=10.0, y=0.5, heading=0.1, speed=4.0, front_wheel_angle=0.0, steering_wheel_angle=0.0)


@pytest.mark.parametrize("field, bad", [("heading", math.inf), ("heading", -math.inf), ("heading", math.nan),
                                        ("x", math.nan), ("speed", math.inf)])
@pytest.mark.parametrize("name", ["clothoid", "pure-pursuit", "stanley", "mpc"])
def test_a_non_finite_state_is_a_named_error_in_every_controller(name, field, bad):
    """An infinite heading gave "math domain error" in the clothoid, Stanley and MPC controllers."""
    ctrl = make_controller(name)
    ctrl.reset(_straight_path(), P)
    state = VehicleState(**{**_GOOD_STATE, field: bad})
    for call in (ctrl.act, ctrl.action):  # the controller itself and the env adapter alike
        with pytest.raises(ValueError, match=rf"VehicleState\.{field} must be finite"):
            call(state)


def test_the_clothoid_cycle_is_bounded_at_any_speed():
    """The preview interval grows as interval_time * v (it took 2.8 s and 270 MB a cycle at 3e4 m/s):
    the candidates are capped, and at the env's top speed the interval ends with the path."""
    from agents.clothoid_tracking import MAX_CANDIDATES
    from envs.config import MAX_SPEED_KPH

    path = _straight_path(300.0)
    ctrl = make_controller("clothoid")
    ctrl.reset(path, P)
    for v in (MAX_SPEED_KPH / 3.6, 1e4, 3e4):
        ctrl.act(VehicleState(**{**_GOOD_STATE, "speed": v}))
        assert 1 <= ctrl.cycle.n_candidates <= MAX_CANDIDATES
    v = MAX_SPEED_KPH / 3.6
    floor = 3.0 * min_first_arc_length(v) + ctrl.candidate_spacing  # what Eq. 12 needs of three arcs
    assert ctrl.interval_length(path.length - 20.0, v) <= max(20.0, floor)
    assert ctrl.interval_length(0.0, v) == pytest.approx(ctrl.interval_time * v)
