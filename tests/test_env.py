"""LaneFollowingEnv (envs/lane_following.py): API, actuation chain, kinematics, determinism, errors."""
import copy
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import envs  # noqa: F401  (registers lane-following-v0)
from envs.actuator import SteeringActuator, servo_step
from envs.lane_following import LaneFollowingEnv
from envs.vehicle import VehicleParams, VehicleState

STRAIGHT = np.array([[0.0, 0.0], [200.0, 0.0]])


def make(config=None, **kw):
    return gym.make("envs:lane-following-v0", config=config or {}, **kw)


def simple_tracker(env, info, lookahead=5.0):
    """A pure-pursuit-style steering command (for closed-loop tests only)."""
    u = env.unwrapped
    st, p = info["state"], u.vehicle_params
    x, y, _, _ = u.path.interpolate(info["s"] + lookahead)
    alpha = math.atan2(y - st.y, x - st.x) - st.heading
    delta = math.atan2(2.0 * p.wheelbase_m * math.sin(alpha), lookahead)
    return p.steering_wheel_to_action(p.steering_ratio * delta)


# ---------------------------------------------------------------------------------------------
def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    env = make({"track": STRAIGHT})
    check_env(env.unwrapped, skip_render_check=True)


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(LaneFollowingEnv({"track": STRAIGHT}), warn=True)


def test_spaces_info_and_unwrapped_attributes():
    env = make()
    obs, info = env.reset(seed=3)
    u = env.unwrapped
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert len(u.observation_layout()) == obs.shape[0] == 23 + 4 * 9
    assert u.path.name == "paper" and isinstance(u.vehicle_params, VehicleParams)
    assert u.config["speed_limit_kph"] == 15.0
    for key in ("lateral_error", "yaw_error", "s", "speed", "steering_wheel_angle", "steering_wheel_command",
                "curvature", "completed", "x", "y", "heading", "front_wheel_angle", "time"):
        assert key in info, key
    assert isinstance(info["state"], VehicleState)
    obs, r, term, trunc, info = env.step(np.array([0.3], np.float32))
    assert isinstance(r, float) and not term and not trunc
    assert info["steering_wheel_command"] == pytest.approx(0.3 * u.vehicle_params.max_steering_wheel_angle_rad)
    assert info["time"] == pytest.approx(0.01)
    # highway-env view of the same car and road
    v = u.vehicle
    lane = u.road.network.get_lane(("start", "end", 0))
    s, lat = lane.local_coordinates(np.array([info["x"], info["y"]]))
    assert s == pytest.approx(info["s"], abs=1e-6) and lat == pytest.approx(info["lateral_error"], abs=1e-6)
    for s0 in (20.0, 45.0, 120.0):
        assert lane.local_coordinates(lane.position(s0, 1.0)) == pytest.approx((s0, 1.0), abs=1e-6)
    assert lane.heading_at(20.0) == pytest.approx(0.0) and lane.width_at(0.0) == 4.0
    assert v.heading == pytest.approx(info["heading"])


def test_preview_and_error_entries():
    env = make({"track": STRAIGHT, "initial_lateral_offset_m": 0.5})
    obs, info = env.reset(seed=0)
    u = env.unwrapped
    layout = u.observation_layout()
    get = dict(zip(layout, obs.tolist()))
    assert get["lateral_error"] == pytest.approx(0.5 / 0.2)
    assert get["speed"] == pytest.approx(15 / 3.6 / 10.0, rel=1e-6)
    for d in u.config["preview_offsets_m"]:
        assert get[f"preview_{d:g}m_x"] == pytest.approx(1.0, abs=1e-6)
        assert get[f"preview_{d:g}m_y"] == pytest.approx(-0.5 / d, rel=1e-5)
        assert get[f"preview_{d:g}m_heading"] == 0.0 and get[f"preview_{d:g}m_curvature"] == 0.0
    # approaching the first 0.168 1/m turn (starts at s = 40 m) the far preview points see it
    env = make()
    _, info = env.reset(seed=0)
    while info["s"] < 37.0:
        obs, _, _, _, info = env.step(simple_tracker(env, info))
    get = dict(zip(layout, obs.tolist()))
    kmax = env.unwrapped.vehicle_params.max_curvature
    assert get["preview_1m_curvature"] == 0.0
    assert get["preview_6m_curvature"] == pytest.approx(-0.168 / kmax)
    assert get["preview_20m_heading"] < -0.2  # the path ahead turns right


def test_import_envs_is_light():
    import subprocess
    import sys
    code = "import sys, envs, envs.path, envs.tracks; print('highway_env' in sys.modules, 'scipy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=__file__.rsplit("/tests/", 1)[0]).stdout.split()
    assert out == ["False", "False"]


def test_action_clipping_and_non_finite():
    env = make({"track": STRAIGHT})
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([7.0]))
    assert info["steering_wheel_command"] == pytest.approx(env.unwrapped.vehicle_params.max_steering_wheel_angle_rad)
    for bad in (np.array([np.nan]), np.array([np.inf], np.float32)):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)


def test_reset_options_are_refused_not_ignored():
    env = make({"track": STRAIGHT})
    a, _ = env.reset(seed=3, options=None)
    b, _ = env.reset(seed=3, options={})  # what SB3's vector envs pass
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match=r"takes no reset options, got \{'speed_limit_kph': 20\}"):
        env.reset(seed=3, options={"speed_limit_kph": 20})
    for bad in (0, [], "", False, np.zeros(2)):  # falsy, but not an empty mapping
        with pytest.raises(ValueError, match="takes no reset options"):
            env.reset(seed=3, options=bad)



@pytest.mark.parametrize("bad", ["0.5", np.array(["0.5"]), np.array([0.5 + 0.1j]), np.array([0.5 + 0j]), 0.5j,
                                 np.array([True]), [None], np.array([0.5], dtype=object)])
def test_string_bool_complex_and_object_actions_are_refused(bad):
    """Issue 13: complex actions were cut to their real part with only a ComplexWarning, and "0.5"
    was parsed; now each is a ValueError before numpy converts it, and the env state is unchanged."""
    import warnings

    env = make({"track": STRAIGHT})
    env.reset(seed=0)
    before = env.unwrapped.dynamics.x
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning on the way to the error
        with pytest.raises(ValueError, match="action must be a real number"):
            env.step(bad)
    assert env.unwrapped.dynamics.x == before
    env.step(np.array([0.5], np.float32))  # a real action still steps

# ---------------------------------------------------------------------------------------------
def _servo_reference(t, target, tau, rate):
    """Closed-form response from 0 of d theta/dt = clip((target - theta)/tau, +-rate)."""
    knee = tau * rate
    t_lin = max(0.0, (abs(target) - knee) / rate)
    sign = math.copysign(1.0, target)
    if t <= t_lin:
        return sign * rate * t
    err0 = min(abs(target), knee)
    return target - sign * err0 * math.exp(-(t - t_lin) / tau)


@pytest.mark.parametrize("fraction", [0.5, -0.08])  # rate-limited large step, lag-only small step
def test_step_command_delay_rate_limit_and_lag(fraction):
    env = make({"track": STRAIGHT})
    env.reset(seed=0)
    p = env.unwrapped.vehicle_params
    target = fraction * p.max_steering_wheel_angle_rad
    dt = 0.01
    angles = [env.step(np.array([fraction], np.float32))[4]["steering_wheel_angle"] for _ in range(250)]
    times = dt * np.arange(1, 251)
    n_delay = round(p.comm_delay_s / dt)
    # nothing reaches the wheel before exactly comm_delay_s ...
    assert all(a == 0.0 for a in angles[:n_delay])
    assert angles[n_delay] != 0.0
    # ... then it rises no faster than the rate limit ...
    rates = np.abs(np.diff(np.concatenate([[0.0], angles]))) / dt
    assert np.all(rates <= p.max_steering_wheel_rate * (1 + 1e-9))
    if abs(target) > p.steer_time_constant_s * p.max_steering_wheel_rate:
        assert np.max(rates) == pytest.approx(p.max_steering_wheel_rate)
    # ... and settles with the first-order lag: the exact rate-limited lag response, delayed
    ref = [_servo_reference(t - p.comm_delay_s, target, p.steer_time_constant_s, p.max_steering_wheel_rate)
           if t > p.comm_delay_s else 0.0 for t in times]
    assert np.allclose(angles, ref, atol=1e-9)
    assert angles[-1] == pytest.approx(target, rel=2e-3)
    if abs(target) < p.steer_time_constant_s * p.max_steering_wheel_rate:  # pure lag: 63 % after tau
        k = n_delay + round(p.steer_time_constant_s / dt) - 1
        assert angles[k] == pytest.approx(target * (1 - math.exp(-1)), rel=1e-6)


def test_actuator_unit_and_servo_exactness():
    p = VehicleParams()
    act = SteeringActuator(p, 0.01)
    assert act.n_delay == 10
    for k in range(10):
        act.step(1.0 + k)
    assert act.pending == [1.0 + k for k in range(10)]
    # exact servo step against a fine Euler integration
    th, fine = 0.3, 0.3
    for _ in range(20):
        th = servo_step(th, 2.0, 0.01, 0.2, 6.0)
        for _ in range(1000):
            fine += 1e-5 * max(-6.0, min(6.0, (2.0 - fine) / 0.2))
    assert th == pytest.approx(fine, abs=1e-4)
    # rate limiter alone (tau = 0) stops at the target
    assert servo_step(0.0, 0.05, 0.01, 0.0, 6.0) == 0.05
    assert servo_step(0.0, 1.0, 0.01, 0.0, 6.0) == pytest.approx(0.06)
    # the front wheel is clipped to delta_max
    act2 = SteeringActuator(VehicleParams(comm_delay_s=0.0, steer_time_constant_s=0.0, max_steering_wheel_rate=1e4), 0.01)
    assert act2.step(100.0) == pytest.approx(p.max_front_wheel_angle_rad)


# ---------------------------------------------------------------------------------------------
def _fit_circle(x, y):
    A = np.column_stack([x, y, np.ones_like(x)])
    b = x ** 2 + y ** 2
    cx2, cy2, c = np.linalg.lstsq(A, b, rcond=None)[0]
    cx, cy = cx2 / 2, cy2 / 2
    return cx, cy, math.sqrt(c + cx ** 2 + cy ** 2)


@pytest.mark.parametrize("delta", [0.2, -0.35])
def test_constant_delta_drives_circle(delta):
    env = make({"track": STRAIGHT, "max_lateral_error_m": 500.0})
    env.reset(seed=0)
    p = env.unwrapped.vehicle_params
    action = p.steering_wheel_to_action(p.steering_ratio * delta)
    xs, ys = [], []
    for k in range(900):
        _, _, term, trunc, info = env.step(action)
        assert not (term or trunc)
        if k >= 500:  # past the delay and the servo settling (at delta to 1e-7)
            assert info["front_wheel_angle"] == pytest.approx(delta, abs=1e-7)
            xs.append(info["x"]), ys.append(info["y"])
    cx, cy, r = _fit_circle(np.array(xs), np.array(ys))
    radius = p.wheelbase_m / math.tan(abs(delta))
    assert r == pytest.approx(radius, rel=1e-6)
    assert np.allclose(np.hypot(np.array(xs) - cx, np.array(ys) - cy), radius, rtol=1e-6)


def test_dynamic_model_understeers_but_close():
    env = make({"track": STRAIGHT, "max_lateral_error_m": 500.0, "dynamics": "dynamic", "speed_limit_kph": 20})
    env.reset(seed=0)
    p = env.unwrapped.vehicle_params
    delta = 0.15
    action = p.steering_wheel_to_action(p.steering_ratio * delta)
    xs, ys = [], []
    for k in range(1000):
        info = env.step(action)[4]
        if k >= 300:
            xs.append(info["x"]), ys.append(info["y"])
    _, _, r = _fit_circle(np.array(xs), np.array(ys))
    kin = p.wheelbase_m / math.tan(delta)
    assert kin < r < 1.2 * kin


def test_zero_command_on_straight_keeps_zero_error():
    env = make({"track": np.array([[0.0, 0.0], [30.0, 0.0]])})
    _, info = env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        n += 1
        assert info["lateral_error"] == 0.0 and info["yaw_error"] == 0.0
        if term or trunc:
            break
    assert info["completed"] and not trunc
    assert n == pytest.approx(30.0 / (15 / 3.6) / 0.01, abs=2)


def _trace(config, seed, actions):
    env = make(config)
    obs, info = env.reset(seed=seed)
    rows = [np.concatenate([obs, [info["state"].x, info["state"].y, info["state"].heading]])]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        rows.append(np.concatenate([obs, [r, info["x"], info["y"], info["state"].x, info["state"].heading]]))
        if term or trunc:
            break
    return rows


def test_same_seed_same_trace():
    cfg = {"track": "random", "position_noise_std": 0.02, "heading_noise_std": 0.01}
    acts = [np.array([0.3 * math.sin(0.05 * k)], np.float32) for k in range(300)]
    a, b, c = _trace(cfg, 11, acts), _trace(cfg, 11, acts), _trace(cfg, 12, acts)
    assert len(a) == len(b) and all(np.array_equal(u, v) for u, v in zip(a, b))
    assert not all(np.array_equal(u, v) for u, v in zip(a, c))


def test_measurement_noise_std():
    env = make({"track": STRAIGHT, "position_noise_std": 0.05, "heading_noise_std": 0.01})
    _, info = env.reset(seed=1)
    dx, dh = [], []
    for _ in range(1500):
        info = env.step(np.zeros(1))[4]
        dx.append(info["state"].x - info["x"]), dh.append(info["state"].heading - info["heading"])
    assert np.std(dx) == pytest.approx(0.05, rel=0.1) and np.std(dh) == pytest.approx(0.01, rel=0.1)


def test_observation_sees_the_measured_pose():
    # Learned and classical controllers get the same measurement: the observation's errors are those
    # of info["state"] (noisy), while info's errors and the reward are the truth.
    env = make({"track": STRAIGHT, "position_noise_std": 0.05, "heading_noise_std": 0.01})
    obs, info = env.reset(seed=3)
    u = env.unwrapped
    layout = u.observation_layout()
    i_lat, i_yaw = layout.index("lateral_error"), layout.index("yaw_error")
    emax = 0.2  # the observation's lateral scale (m)
    for _ in range(20):
        obs, _, _, _, info = env.step(np.zeros(1, np.float32))
        st = info["state"]
        proj = u.path.project(st.x, st.y, st.heading, s_hint=info["s"])
        assert obs[i_lat] * emax == pytest.approx(proj.lateral_error, abs=1e-6)
        assert obs[i_yaw] * 0.5 == pytest.approx(proj.yaw_error, abs=1e-6)
        assert abs(obs[i_lat] * emax - info["lateral_error"]) > 0.0


def test_steering_preview_is_what_the_servo_will_do():
    """The preview entries are the steering-wheel angles the actuator reaches if the last command is held."""
    env = make({"track": STRAIGHT, "policy_frequency": 50})
    env.reset(seed=0)
    u = env.unwrapped
    layout = u.observation_layout()
    idx = [layout.index(f"steering_wheel_in_{t:g}s") for t in (0.05, 0.1, 0.2, 0.5)]
    swa = u.vehicle_params.max_steering_wheel_angle_rad
    for k in range(8):
        obs, _, _, _, info = env.step(np.array([0.1 * k], np.float32))
    assert info["time"] == pytest.approx(0.16)
    twin = copy.deepcopy(u.actuator)  # the same actuator, fed the held command
    thetas = [twin.step(u._command) and twin.steering_wheel_angle for _ in range(50)]
    for i, n in zip(idx, (5, 10, 20, 50)):
        assert obs[i] == pytest.approx(thetas[n - 1] / swa, abs=1e-6)


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.1, 0.2, 0.3, 0.5])
@pytest.mark.parametrize("policy_frequency", [10, 20, 50, 100])
def test_observation_shape_is_the_same_for_every_delay_and_policy_frequency(delay, policy_frequency):
    env = make({"comm_delay_s": delay, "policy_frequency": policy_frequency})
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    assert obs.shape == env.observation_space.shape == (59,)
    assert len(u.observation_layout()) == 59
    get = dict(zip(u.observation_layout(), obs.tolist()))
    assert get["comm_delay"] == pytest.approx(delay / 0.5)
    obs, *_ = env.step(np.array([0.2], np.float32))
    assert obs.shape == (59,) and np.all(np.isfinite(obs))


def test_the_delay_bound_covers_the_observation():
    from envs.vehicle import MAX_COMM_DELAY_S

    assert MAX_COMM_DELAY_S >= 0.3
    with pytest.raises(ValueError, match="comm_delay_s"):
        make({"comm_delay_s": MAX_COMM_DELAY_S + 0.01})


def test_errors_after_the_delay_lead_the_current_ones():
    """Steering hard left: the pose predicted t1 ahead is further left than the pose now."""
    env = make({"track": STRAIGHT, "comm_delay_s": 0.2})
    env.reset(seed=0)
    u = env.unwrapped
    layout = u.observation_layout()
    for _ in range(60):
        obs, _, _, _, info = env.step(np.array([0.5], np.float32))
    get = dict(zip(layout, obs.tolist()))
    assert get["lateral_error_after_delay"] > get["lateral_error"] > 0.0
    assert get["yaw_error_after_delay"] > get["yaw_error"] > 0.0


# ---------------------------------------------------------------------------------------------
def test_speed_profile_slows_for_turns_and_respects_limits():
    from envs.speed_profile import SpeedProfile
    from envs.tracks import make_track

    path = make_track("paper")
    v_lim, a_lat, a_acc, a_dec = 20 / 3.6, 1.5, 1.0, 1.5
    prof = SpeedProfile(path, v_lim, a_lat, a_acc, a_dec)
    v, k, s = np.asarray(prof.v), np.abs(np.asarray(path.curvature)), np.asarray(path.s)
    assert np.all(v <= v_lim + 1e-12) and prof.initial_speed == pytest.approx(v_lim)
    assert np.all(v ** 2 * k <= a_lat + 1e-9)
    turns = np.abs(k - 0.168) < 1e-9
    assert np.allclose(v[turns], math.sqrt(a_lat / 0.168))
    dv2 = np.diff(v ** 2) / (2 * np.diff(s))
    assert np.all(dv2 <= a_acc + 1e-9) and np.all(dv2 >= -a_dec - 1e-9)
    # in the env: the car really slows for the turns and never exceeds the limit or the accel bounds
    env = make({"speed_limit_kph": 20})
    _, info = env.reset(seed=0)
    speeds, curv = [], []
    while True:
        _, _, term, trunc, info = env.step(simple_tracker(env, info))
        speeds.append(info["speed"]), curv.append(abs(info["curvature"]))
        if term or trunc:
            break
    assert info["completed"]
    speeds, curv = np.array(speeds), np.array(curv)
    assert speeds.max() <= v_lim + 1e-12 and speeds.max() == pytest.approx(v_lim)
    assert speeds[curv > 0.16].max() < 0.6 * v_lim
    acc = np.diff(speeds) / 0.01
    assert acc.max() <= a_acc + 1e-9 and acc.min() >= -a_dec - 1e-9


def test_termination_off_road_and_truncation():
    env = make({"track": STRAIGHT})
    env.reset(seed=0)
    while True:
        _, r, term, trunc, info = env.step(np.ones(1, np.float32))
        if term or trunc:
            break
    assert term and info["off_road"] and not info["completed"] and abs(info["lateral_error"]) > 2.0
    assert r == -1.0  # the off-road reward
    env = make({"track": STRAIGHT, "time_limit_factor": 0.01})
    env.reset(seed=0)
    for _ in range(1000):
        _, _, term, trunc, _ = env.step(np.zeros(1))
        if term or trunc:
            break
    assert trunc and not term


def test_driving_backwards_from_the_start_leaves_the_road():
    """Behind the path's start the projection extends the first tangent, so the lateral error there is
    zero: a car started facing backwards is off the road once it is max_lateral_error_m behind the start."""
    env = make({"track": STRAIGHT, "initial_yaw_offset_rad": math.pi})
    env.reset(seed=0)
    for steps in range(1, 2000):
        _, r, term, trunc, info = env.step(np.zeros(1))
        if term or trunc:
            break
    assert term and info["off_road"] and r == -1.0 and not trunc
    assert env.unwrapped.dynamics.x < -2.0 and steps < 200


def test_the_env_keeps_its_own_copy_of_a_waypoint_array():
    pts = np.c_[np.linspace(0.0, 200.0, 50), np.zeros(50)]
    env = make({"track": pts})
    pts[:, 1] = np.linspace(0.0, 353.0, 50)  # the caller changes its array afterwards
    env.unwrapped.configure({"speed_limit_kph": 10.0})  # a rebuild
    env.reset(seed=0)
    assert np.abs(env.unwrapped.path.y).max() == 0.0
    with pytest.raises(ValueError, match=r"config\['track'\]: the waypoints are not an \(N, 2\) array"):
        make({"track": [[0.0, 0.0], [1.0]]})


def test_a_randomize_range_must_be_an_ordered_pair():
    for rng in ({0.05, 0.2}, {"a": 0.05, "b": 0.2}, "ab", 0.1):
        with pytest.raises(ValueError, match=r"config\['randomize'\]\['comm_delay_s'\] must be a pair \(lo, hi\)"):
            make({"randomize": {"comm_delay_s": rng}})
    assert make({"randomize": {"comm_delay_s": np.array([0.05, 0.2])}}).unwrapped.config["randomize"] == {
        "comm_delay_s": (0.05, 0.2)}


def test_an_episode_that_would_not_end_is_refused_at_reset():
    from envs.config import MAX_EPISODE_PHYSICS_STEPS

    with pytest.raises(ValueError, match="over MAX_EPISODE_PHYSICS_STEPS.*max_accel_mps2"):
        make({"max_accel_mps2": 1e-300, "initial_speed_kph": 0.0})
    env = make({"track": STRAIGHT})
    env.unwrapped.configure({"max_accel_mps2": 1e-300, "initial_speed_kph": 0.0})
    with pytest.raises(ValueError, match="over MAX_EPISODE_PHYSICS_STEPS"):
        env.reset(seed=0)
    with pytest.raises(RuntimeError, match="reset"):  # not an episode of the refused config
        env.step(np.zeros(1))
    env = make({"track": "Zandvoort", "speed_limit_kph": 10.0})  # the comparison's longest episode
    assert 100_000 < env.unwrapped.time_limit_steps < MAX_EPISODE_PHYSICS_STEPS / 10


def test_reward_penalises_error_and_steering_rate():
    env = make({"track": STRAIGHT})
    env.reset(seed=0)
    r0 = env.step(np.zeros(1))[1]
    assert r0 == pytest.approx(1.0)
    r1 = env.step(np.array([0.5], np.float32))[1]  # a jump the servo cannot follow in one step
    assert r1 == pytest.approx(1.0 - 0.02)          # the full steering-rate weight, no more
    # millimetres count (e0 = 1 mm): 1 mm costs about 0.036, 1 cm about 0.24, 10 cm about 0.48
    for e, cost in ((0.001, 0.036), (0.01, 0.24), (0.1, 0.48)):
        env = make({"track": STRAIGHT, "initial_lateral_offset_m": e})
        env.reset(seed=0)
        _, r, _, _, info = env.step(np.zeros(1))
        assert 1.0 - r == pytest.approx(cost, abs=0.005)


def test_reward_is_bounded_for_random_actions():
    env = make({"track": "paper"})
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    rewards = []
    for _ in range(3000):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        rewards.append(r)
        if term or trunc:
            env.reset()
    assert -1.0 <= min(rewards) and max(rewards) <= 1.0
    assert 0.1 < np.mean(rewards) < 1.0  # of order one, not -1000


def test_mean_step_reward_ranks_random_pure_pursuit_clothoid():
    from agents import make_controller, rollout

    def mean_reward(controller=None):
        env = make({"track": "paper", "speed_limit_kph": 15})
        if controller is not None:
            ep = rollout(env, make_controller(controller), seed=0)
            return ep.total_reward / ep.steps
        env.reset(seed=0)
        rng, total, n = np.random.default_rng(0), 0.0, 0
        while True:
            _, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
            total, n = total + r, n + 1
            if term or trunc:
                return total / n

    r_random, r_pp, r_clothoid = mean_reward(), mean_reward("pure-pursuit"), mean_reward("clothoid")
    assert r_random < r_pp < r_clothoid


def test_reward_weights_are_bounded():
    with pytest.raises(ValueError, match="must not exceed 1"):
        make({"reward_lateral_weight": 0.9, "reward_yaw_weight": 0.2})
    with pytest.raises(ValueError, match="reward_offroad_penalty"):
        make({"reward_offroad_penalty": 10.0})


def test_randomize_draws_the_plant_per_episode_and_is_seeded():
    cfg = {"track": "random", "randomize": {"comm_delay_s": (0.05, 0.2), "steer_time_constant_s": [0.1, 0.3],
                                            "speed_limit_kph": (8, 22)}}
    env = make(cfg)
    plants = [env.reset(seed=s)[1]["plant"] for s in range(5)]
    for p in plants:
        assert 0.05 - 1e-12 <= p["comm_delay_s"] <= 0.2 + 1e-12 and 0.1 <= p["steer_time_constant_s"] <= 0.3
        assert abs(p["comm_delay_s"] * 100 - round(p["comm_delay_s"] * 100)) < 1e-9  # whole simulation steps
        assert 8 <= p["speed_limit_kph"] <= 22
    assert len({p["comm_delay_s"] for p in plants}) > 1
    assert make(cfg).reset(seed=3)[1]["plant"] == plants[3]
    assert env.unwrapped.actuator.n_delay == round(plants[-1]["comm_delay_s"] * 100)
    for bad, match in (({"wheelbase_m": (1, 2)}, "cannot draw 'wheelbase_m'"),
                       ({"comm_delay_s": (0.2, 0.1)}, "lo must not exceed hi"),
                       ({"comm_delay_s": (0.0, 5.0)}, "comm_delay_s"),
                       ({"comm_delay_s": 0.1}, "pair")):
        with pytest.raises(ValueError, match=match):
            make({"randomize": bad})


def test_randomize_draws_the_start_offset_inside_the_road():
    cfg = {"track": "random", "randomize": {"initial_lateral_offset_m": (-1.0, 1.0),
                                            "initial_yaw_offset_rad": (-0.4, 0.4)}}
    env = make(cfg)
    starts = [env.reset(seed=s)[1] for s in range(6)]
    for info in starts:
        assert abs(info["lateral_error"]) <= 1.0 + 1e-9 and abs(info["yaw_error"]) <= 0.4 + 1e-9
    assert len({round(i["lateral_error"], 9) for i in starts}) == 6  # drawn per episode
    assert make(cfg).reset(seed=4)[1]["lateral_error"] == starts[4]["lateral_error"]  # seeded
    with pytest.raises(ValueError, match="inside max_lateral_error_m"):
        make({"randomize": {"initial_lateral_offset_m": (-2.0, 1.0)}})
    with pytest.raises(ValueError, match="initial_yaw_offset_rad"):
        make({"randomize": {"initial_yaw_offset_rad": (0.0, 4.0)}})


def test_initial_offset_and_random_track_redrawn():
    env = make({"track": "random", "initial_lateral_offset_m": 0.5, "initial_yaw_offset_rad": 0.1})
    _, i1 = env.reset(seed=1)
    p1 = env.unwrapped.path
    assert i1["lateral_error"] == pytest.approx(0.5) and i1["yaw_error"] == pytest.approx(0.1)
    env.reset()
    assert env.unwrapped.path is not p1


def test_random_track_radius_keys():
    env = make({"track": "random", "random_min_radius_m": 5.8, "random_max_radius_m": 6.5})
    kmax = []
    for seed in range(6):
        env.reset(seed=seed)
        kmax.append(np.max(np.abs(env.unwrapped.path.curvature)))
    assert max(kmax) <= 1 / 5.8 + 1e-9 and max(kmax) >= 1 / 6.5 - 1e-9
    with pytest.raises(ValueError, match="random_min_radius_m.*must not exceed random_max_radius_m"):
        make({"random_min_radius_m": 10.0, "random_max_radius_m": 9.0})


def test_corners_track_is_redrawn_from_the_radius_keys():
    env = make({"track": "corners", "random_min_radius_m": 5.8, "random_max_radius_m": 6.2})
    names = set()
    for seed in range(3):
        env.reset(seed=seed)
        path = env.unwrapped.path
        names.add(path.name)
        assert path.name.startswith("corners-") and 1 / 6.2 - 1e-9 <= np.max(np.abs(path.curvature)) <= 1 / 5.8 + 1e-9
    assert len(names) == 3
    env.reset(seed=1)
    again = make({"track": "corners", "random_min_radius_m": 5.8, "random_max_radius_m": 6.2})
    again.reset(seed=1)
    np.testing.assert_array_equal(env.unwrapped.path.x, again.unwrapped.path.x)


def test_random_track_without_bends_draws_straights_and_arcs_only():
    """``random_bends=False``: no S-bend (R 15-60 m) or lane change, so every curvature sample is 0 or
    one of the arcs' 1/R in [1/R_max, 1/R_min] (up to the path's joint smoothing); the default still
    draws them."""
    env = make({"track": "random", "random_min_radius_m": 100.0, "random_max_radius_m": 120.0, "random_bends": False})
    bent = make({"track": "random", "random_min_radius_m": 100.0, "random_max_radius_m": 120.0})
    kmax_bent = []
    for seed in range(6):
        env.reset(seed=seed)
        assert np.max(np.abs(env.unwrapped.path.curvature)) <= 1 / 100.0 + 1e-9
        bent.reset(seed=seed)
        kmax_bent.append(np.max(np.abs(bent.unwrapped.path.curvature)))
    assert max(kmax_bent) > 1 / 60.0  # with bends, some road of six has an S-bend or a lane change
    with pytest.raises(ValueError, match="random_bends"):
        make({"random_bends": "no"})


def test_random_track_as_surveyed():
    """``random_survey_noise_m``: the same designed road, sampled, moved by the noise and smoothed: within a
    few noise stds of it, with a curvature that varies on every arc where the designed one is constant;
    the same seed gives the same road, 0 the designed road itself, and a value out of bounds is refused."""
    from envs.tracks import MAX_SURVEY_NOISE_M, random_track

    cfg = {"track": "random", "random_min_radius_m": 150.0, "random_max_radius_m": 600.0, "random_bends": False}
    exact, surveyed, again = make(cfg), make({**cfg, "random_survey_noise_m": 0.02}), make({**cfg, "random_survey_noise_m": 0.02})
    for seed in range(3):
        exact.reset(seed=seed), surveyed.reset(seed=seed), again.reset(seed=seed)
        a, b = exact.unwrapped.path, surveyed.unwrapped.path
        assert b.name.endswith("-surveyed") and abs(b.length - a.length) < 0.5
        np.testing.assert_array_equal(b.curvature, again.unwrapped.path.curvature)
        off = np.hypot(b.x - np.interp(b.s, a.s, a.x), b.y - np.interp(b.s, a.s, a.y))
        assert 0.0 < np.max(off) < 0.1  # the road moved, by centimetres
        # on the designed road a station's curvature equals the one 2 m ahead almost everywhere (steady
        # arcs and straights); on the surveyed one almost nowhere
        def steady(p):
            k = np.interp(np.arange(0.0, p.length - 2.0, 0.25), p.s, p.curvature)
            k2 = np.interp(np.arange(2.0, p.length, 0.25), p.s, p.curvature)
            return np.mean(np.abs(k2 - k) < 1e-5)
        assert steady(a) > 0.8 and steady(b) < 0.2
    np.testing.assert_array_equal(random_track(7, survey_noise_m=0.0).curvature, random_track(7).curvature)
    for bad in (-0.01, MAX_SURVEY_NOISE_M * 1.5, float("nan")):
        with pytest.raises(ValueError, match="random_survey_noise_m"):
            make({"track": "random", "random_survey_noise_m": bad})
    with pytest.raises(ValueError, match="survey_noise_m"):
        random_track(1, survey_noise_m=1.0)


# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("config, key", [
    ({"speed_limit_kph": -5}, "speed_limit_kph"),
    ({"random_min_radius_m": 0}, "random_min_radius_m"),
    ({"speed_limit_kph": float("nan")}, "speed_limit_kph"),
    ({"simulation_frequency": 100.5}, "simulation_frequency"),
    ({"policy_frequency": 30}, "policy_frequency"),
    ({"comm_delay_s": 0.105}, "comm_delay_s"),
    ({"comm_delay_s": -0.1}, "comm_delay_s"),
    ({"dynamics": "magic"}, "dynamics"),
    ({"preview_offsets_m": [2.0, 1.0]}, "preview_offsets_m"),
    ({"preview_offsets_m": []}, "preview_offsets_m"),
    ({"wheelbase_m": 0}, "wheelbase_m"),
    ({"max_front_wheel_angle_rad": 2.0}, "max_front_wheel_angle_rad"),
    ({"position_noise_std": -1}, "position_noise_std"),
    ({"track": "nowhere"}, "track"),
    ({"track": np.array([[0.0, 0.0]])}, "track"),
    ({"centering_position": 3}, "centering_position"),
    ({"max_lateral_error_m": "2"}, "max_lateral_error_m"),
    ({"max_lateral_error_m": 1e-170}, "max_lateral_error_m"),  # the lateral term's log scale would be 0
])
def test_bad_config_values(config, key):
    with pytest.raises(ValueError, match=key):
        LaneFollowingEnv(config)


def test_unknown_config_key_lists_valid_keys():
    with pytest.raises(ValueError, match=r"unknown config key.*'speed_limit'.*valid keys: track, speed_limit_kph"):
        make({"speed_limit": 10})
    with pytest.raises(ValueError, match=r"unknown config key.*'speed_limit'"):
        gym.make("envs:lane-following-v0", speed_limit=10)


def test_config_doc_defaults_and_validation_come_from_one_declaration():
    from envs.config import ENV_CONFIG

    names = ENV_CONFIG.names()
    assert list(LaneFollowingEnv.default_config()) == list(LaneFollowingEnv.CONFIG_DOC) == names
    assert set(VehicleParams().to_dict()) <= set(names)  # the vehicle's keys, declared on VehicleParams
    assert LaneFollowingEnv.default_config()["comm_delay_s"] == VehicleParams().comm_delay_s
    for key in ENV_CONFIG:
        assert key.name in LaneFollowingEnv.__doc__  # the class docstring carries the generated table
        if key.kind in ("float", "int"):  # every number is bounded: just past either bound is refused
            for bad in (key.lo - 1.0, key.hi * 2.0 + 1.0):
                with pytest.raises(ValueError, match=key.name):
                    LaneFollowingEnv({key.name: int(bad) if key.kind == "int" else bad})


@pytest.mark.parametrize("config, key", [
    ({"comm_delay_s": 1e12}, "comm_delay_s"),               # was a 90 TiB allocation
    ({"simulation_frequency": 10 ** 7}, "simulation_frequency"),
    ({"scaling": 1e9}, "scaling"),                          # was 5 minutes inside pygame
    ({"speed_limit_kph": 1e12}, "speed_limit_kph"),
    ({"speed_limit_kph": 1e-3}, "speed_limit_kph"),
    ({"initial_speed_kph": 30.0, "speed_limit_kph": 20.0}, "initial_speed_kph"),
    ({"preview_offsets_m": [[1.0, 2.0], [3.0, 4.0]]}, "preview_offsets_m"),  # nested: not flattened
    ({"preview_offsets_m": "1,2"}, "preview_offsets_m"),
    ({"speed_limit_kph": 10 + 1j}, "speed_limit_kph"),
])
def test_unbounded_or_ambiguous_config_values_are_refused(config, key):
    with pytest.raises(ValueError, match=key):
        LaneFollowingEnv(config)


def test_validated_numbers_are_normalized():
    env = make({"policy_frequency": np.int64(50), "speed_limit_kph": np.float32(12.0),
                "preview_offsets_m": np.array([1.0, 5.0])})
    c = env.unwrapped.config
    assert type(c["policy_frequency"]) is int and type(c["speed_limit_kph"]) is float
    assert c["preview_offsets_m"] == (1.0, 5.0)
    env.reset(seed=0)
    env.step(np.zeros(1))


def test_keyword_arguments_configure_the_env():
    env = gym.make("envs:lane-following-v0", speed_limit_kph=20, track="double-lane-change")
    assert env.unwrapped.config["speed_limit_kph"] == 20.0
    assert env.unwrapped.path.name == "double-lane-change"
    with pytest.raises(ValueError, match="both in config and as keyword"):
        gym.make("envs:lane-following-v0", config={"speed_limit_kph": 10}, speed_limit_kph=20)


def test_reward_is_the_weighted_sum_of_named_terms():
    env = make({"track": "double-lane-change", "initial_lateral_offset_m": 0.5})
    env.reset(seed=0)
    u = env.unwrapped
    assert set(u.reward_weights) == {"alive", "lateral", "yaw", "steering_rate", "lateral_peak"}
    assert u.reward_weights["lateral_peak"] == 0.0  # off by default
    for a in (0.0, 0.3, -0.2):
        _, reward, _, _, info = env.step(np.array([a], np.float32))
        terms = info["reward_terms"]
        assert set(terms) == set(u.reward_weights) | {"offroad"}
        e0 = u.config["reward_lateral_scale_m"]
        z, zmax = info["lateral_error"] / e0, 2.0 / e0
        assert terms["lateral"] == pytest.approx(math.log1p(z * z) / math.log1p(zmax * zmax))
        assert reward == pytest.approx(sum(u.reward_weights[k] * terms[k] for k in u.reward_weights))


def test_the_quadratic_lateral_term_charges_decimetres_as_their_square():
    """``reward_lateral_peak_weight``: min(1, (e / e_peak)^2), weighted; 0 by default, when the reward is
    the log-shaped one alone, to the last bit."""
    def step(config, offset):
        env = make({"track": "straight", "initial_lateral_offset_m": offset, **config})
        env.reset(seed=0)
        _, reward, _, _, info = env.step(np.zeros(1, np.float32))
        return reward, info["reward_terms"]

    for offset in (0.003, 0.15, 0.3, 0.6):
        r, terms = step({}, offset)
        assert terms["lateral_peak"] == pytest.approx(min(1.0, (offset / 0.3) ** 2), rel=0.05)
        assert r == 1.0 - 0.8 * terms["lateral"] - 0.18 * terms["yaw"] - 0.02 * terms["steering_rate"]
        r2, _ = step({"reward_lateral_weight": 0.6, "reward_lateral_peak_weight": 0.2}, offset)
        assert r2 == pytest.approx(r + 0.2 * terms["lateral"] - 0.2 * terms["lateral_peak"])
    with pytest.raises(ValueError, match="reward_lateral_peak_weight"):
        make({"reward_lateral_peak_weight": 0.2})  # 0.8 + 0.2 + 0.18 + 0.02 > 1
    with pytest.raises(ValueError, match="reward_lateral_peak_scale_m"):
        make({"reward_lateral_peak_scale_m": 0.0})


def test_the_turn_scale_bends_the_lateral_term_later_near_the_limit():
    """``reward_lateral_turn_scale_m`` e_turn: the lateral term bends at e0 (e_turn / e0)^r, r the
    largest absolute curvature within ``reward_turn_window_m`` over the car's max, at most 1. Off (0,
    the default) and at e_turn = e0 the rewards are the plain ones to the last bit."""
    def run(config):
        env = make({"track": "paper", "speed_limit_kph": 15, "policy_frequency": 20, **config})
        _, info = env.reset(seed=0)
        out = []
        while info["s"] < 60.0:  # past paper's first 6 m turn (at 40-50 m)
            _, reward, term, trunc, info = env.step(simple_tracker(env, info, lookahead=3.0))
            assert not (term or trunc)
            out.append((reward, info["reward_terms"]["lateral"], info["s"], info["lateral_error"]))
        return env.unwrapped, out

    _, plain = run({})
    _, same = run({"reward_lateral_turn_scale_m": 0.001})
    assert same == plain
    u, turned = run({"reward_lateral_turn_scale_m": 0.01, "reward_turn_window_m": 2.0})
    k = u.path.max_abs_curvature_within(2.0)
    seen = set()
    for (_, lat0, s, e), (_, lat, s2, e2) in zip(plain, turned):
        r = min(1.0, float(np.interp(s2, u.path.s, k)) / u.vehicle_params.max_curvature)
        e0 = 0.001 * 10.0 ** r
        assert lat == pytest.approx(min(1.0, math.log1p((e2 / e0) ** 2) / math.log1p((2.0 / e0) ** 2)), rel=1e-12)
        seen.add(round(r, 1))
    assert {0.0, 0.9} <= seen  # a straight (e0) and the 6 m turn near the 5.6 m limit
    with pytest.raises(ValueError, match="reward_lateral_turn_scale_m"):
        make({"reward_lateral_turn_scale_m": 5e-5})
    with pytest.raises(ValueError, match="reward_turn_window_m"):
        make({"reward_turn_window_m": -1.0})


def test_the_windowed_curvature_maximum_is_the_brute_force_one():
    """``ReferencePath.max_abs_curvature_within``: per sample the max |k| within the window, wrapping a
    closed lap round, stopping at an open path's ends."""
    from envs.path import ReferencePath
    rng = np.random.default_rng(3)
    for n, loop in ((400, False), (400, True), (2, False), (2, True), (3, True)):
        s = np.cumsum(rng.uniform(0.05, 0.5, n))
        k = rng.normal(0.0, 0.1, n)
        path = ReferencePath.from_arrays(s, np.cos(s), np.sin(s), s, k, loop=loop)
        sp, kp, length = np.asarray(path.s), np.abs(k), path.length
        for w in (0.0, 0.3, 2.0, 17.0, length / 2, 1e3):
            d = np.abs(sp[:, None] - sp[None, :])
            if loop:
                d = np.minimum(d, length - d)
            brute = np.where(d <= w, kp[None, :], 0.0).max(axis=1)
            assert np.array_equal(path.max_abs_curvature_within(w), brute), (loop, w)
    with pytest.raises(ValueError, match="half_width_m"):
        path.max_abs_curvature_within(float("nan"))


def test_the_turn_scale_follows_each_redrawn_road_and_a_new_window():
    """The windowed curvature is the present path's: redrawn roads each get theirs, and so does a
    ``configure``."""
    env = make({"track": "random", "reward_lateral_turn_scale_m": 0.01})
    u = env.unwrapped
    for seed in (0, 1):
        env.reset(seed=seed)
        env.step(np.zeros(1, np.float32))
        assert np.array_equal(u._turn_kappa, u.path.max_abs_curvature_within(3.0))
    u.configure({"reward_turn_window_m": 10.0})
    env.reset(seed=1)
    env.step(np.zeros(1, np.float32))
    assert np.array_equal(u._turn_kappa, u.path.max_abs_curvature_within(10.0))


def test_configure_wants_a_reset_and_a_failed_one_changes_nothing():
    """``configure`` rebuilds the car, so a step before the next reset is refused, not driven from
    the origin; a config that fails (a bad value, or a track that does not load) leaves the config
    as it was, and the env resets and steps as before."""
    env = make({"track": "random"})
    u = env.unwrapped
    env.reset(seed=0)
    env.step(np.zeros(1, np.float32))
    u.configure({"reward_turn_window_m": 5.0})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))
    before = dict(u.config)
    for bad in ({"track": "no-such-track", "policy_frequency": 20}, {"policy_frequency": 0}):
        with pytest.raises(ValueError, match="track|policy_frequency"):
            u.configure(bad)
        assert u.config == before
    env.reset(seed=0)
    _, reward, *_ = env.step(np.zeros(1, np.float32))
    assert math.isfinite(reward) and u.config["policy_frequency"] == before["policy_frequency"]


def test_the_preview_goes_round_a_closed_lap(tmp_path):
    """Near the finish of a lap the observation's preview shows the start, as ReferencePath.interpolate does."""
    a = np.linspace(0.0, 2 * math.pi, 120, endpoint=False)
    f = tmp_path / "ring.csv"
    f.write_text("# x_m,y_m\n" + "\n".join(f"{20 * math.cos(t):.6f},{20 * math.sin(t):.6f}" for t in a))
    env = make({"track": str(f), "speed_limit_kph": 20, "max_lateral_accel_mps2": 3.0})
    obs, info = env.reset(seed=0)
    u = env.unwrapped
    path, layout = u.path, u.observation_layout()
    d = u.config["preview_offsets_m"][-1]
    while info["s"] < path.length - d / 2:
        obs, _, term, trunc, info = env.step(simple_tracker(env, info))
        assert not (term or trunc)
    px, py, _, _ = path.interpolate(info["s"] + d)  # beyond the end: round again
    assert math.hypot(px - path.x[0], py - path.y[0]) < d  # near the start, not on the tangent line
    x, y, h = info["state"].x, info["state"].y, info["state"].heading
    dx, dy = px - x, py - y
    i = layout.index(f"preview_{d:g}m_x")
    assert obs[i] == pytest.approx((dx * math.cos(h) + dy * math.sin(h)) / d, abs=1e-5)
    assert obs[i + 1] == pytest.approx((dy * math.cos(h) - dx * math.sin(h)) / d, abs=1e-5)


def test_vehicle_params_come_from_config():
    env = make({"wheelbase_m": 3.0, "steering_ratio": 16.0, "comm_delay_s": 0.05})
    u = env.unwrapped
    assert u.vehicle_params == VehicleParams(wheelbase_m=3.0, steering_ratio=16.0, comm_delay_s=0.05)
    assert u.actuator.n_delay == 5


# ---------------------------------------------------------------------------------------------
def test_rgb_array_frames_show_road_path_and_vehicle():
    env = make({"track": "double-lane-change"}, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.array([0.05], np.float32))
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    assert frame.mean() > 20  # not black
    colours = {tuple(c) for c in frame.reshape(-1, 3)[::7]}
    assert (100, 100, 100) in colours  # road
    from envs.render import REFERENCE
    from highway_env.vehicle.graphics import VehicleGraphics
    assert any(np.all(frame == REFERENCE, axis=-1).ravel())
    assert any(np.all(frame == VehicleGraphics.EGO_COLOR, axis=-1).ravel())
    env.close()
    with pytest.warns(UserWarning, match="render_mode"):
        assert make({"track": STRAIGHT}).unwrapped.render() is None


def test_make_vec_and_subproc_vec_env():
    vec = gym.make_vec("envs:lane-following-v0", num_envs=2, vectorization_mode="sync",
                       config={"track": STRAIGHT})
    obs, _ = vec.reset(seed=0)
    obs, r, term, trunc, info = vec.step(np.zeros((2, 1), np.float32))
    assert obs.shape == (2, 59) and r.shape == (2,)
    vec.close()

    from stable_baselines3.common.vec_env import SubprocVecEnv

    def factory():
        import gymnasium
        return gymnasium.make("envs:lane-following-v0", config={"track": "paper"})

    venv = SubprocVecEnv([factory, factory])
    try:
        venv.seed(0)
        obs = venv.reset()
        for _ in range(5):
            obs, rew, done, infos = venv.step(np.zeros((2, 1), np.float32))
        assert obs.shape == (2, 59) and np.all(np.isfinite(obs))
        assert infos[0]["s"] == pytest.approx(infos[1]["s"]) and infos[0]["s"] > 0.1
    finally:
        venv.close()


# ---------------------------------------------------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(cmds=st.lists(st.floats(-8.0, 8.0), min_size=1, max_size=60),
       delay=st.sampled_from([0.0, 0.03, 0.1]), tau=st.sampled_from([0.0, 0.05, 0.2]))
def test_actuator_properties(cmds, delay, tau):
    """Any command sequence: the delayed response is the undelayed one shifted by exactly D steps;
    the wheel never turns faster than the rate limit nor beyond delta_max."""
    p = VehicleParams(comm_delay_s=delay, steer_time_constant_s=tau)
    late, now = SteeringActuator(p, 0.01), SteeringActuator(VehicleParams(comm_delay_s=0.0, steer_time_constant_s=tau), 0.01)
    d = late.n_delay
    seq = cmds + [0.0] * d
    a = [(late.step(c), late.steering_wheel_angle)[1] for c in seq]
    b = [(now.step(c), now.steering_wheel_angle)[1] for c in cmds]
    assert a[:d] == [0.0] * d
    assert np.allclose(a[d:], b, atol=1e-12)
    assert np.all(np.abs(np.diff(np.concatenate([[0.0], a]))) <= p.max_steering_wheel_rate * 0.01 * (1 + 1e-9))
    assert abs(late.front_wheel_angle) <= p.max_front_wheel_angle_rad


def test_closed_lap_runs_start_to_end(tmp_path):
    a = np.linspace(0.0, 2 * math.pi, 120, endpoint=False)
    f = tmp_path / "ring.csv"
    f.write_text("# x_m,y_m\n" + "\n".join(f"{20 * math.cos(t):.6f},{20 * math.sin(t):.6f}" for t in a))
    env = make({"track": str(f), "speed_limit_kph": 20, "max_lateral_accel_mps2": 3.0})
    _, info = env.reset(seed=0)
    assert env.unwrapped.path.loop and info["s"] == pytest.approx(0.0, abs=1e-6)
    s_prev = 0.0
    while True:
        _, _, term, trunc, info = env.step(simple_tracker(env, info))
        assert 0.0 <= info["s"] - s_prev < 0.1  # no jump to the end of the lap, which lies on the start
        s_prev = info["s"]
        if term or trunc:
            break
    assert info["completed"] and info["s"] >= env.unwrapped.path.length - 1e-9
    assert abs(info["lateral_error"]) < 0.2


def test_observation_mirror_is_the_observation_of_the_mirrored_road():
    """Mirroring the road, the start and every action left-right maps each observation by
    ``observation_mirror()``: the map a mirror-odd policy (``train.ppo.mirror_policy``) relies on."""
    from envs.path import ReferencePath
    from envs.tracks import make_track

    p = make_track("paper")
    q = ReferencePath(p.s, p.x, -np.asarray(p.y), -np.asarray(p.heading), -np.asarray(p.curvature), name="mirrored")
    base = {"speed_limit_kph": 15.0, "comm_delay_s": 0.15}
    a = make({**base, "track": p, "initial_lateral_offset_m": 0.3, "initial_yaw_offset_rad": 0.05})
    b = make({**base, "track": q, "initial_lateral_offset_m": -0.3, "initial_yaw_offset_rad": -0.05})
    mirror = a.unwrapped.observation_mirror()
    assert mirror.shape == a.observation_space.shape and set(mirror.tolist()) == {-1.0, 1.0}
    names = a.unwrapped.observation_layout()
    assert {n for n, m in zip(names, mirror) if m > 0} == {"speed", "comm_delay", "steer_time_constant",
                                                            "steering_rate_limit"} | {n for n in names if n.endswith("m_x")}
    oa, _ = a.reset(seed=0)
    ob, _ = b.reset(seed=0)
    np.testing.assert_allclose(ob, mirror * oa, atol=1e-5)
    for t in range(400):  # through the first right turn, steering both ways
        u = 0.5 * math.sin(t / 9.0) - 0.2
        oa = a.step(np.array([u], np.float32))[0]
        ob = b.step(np.array([-u], np.float32))[0]
        np.testing.assert_allclose(ob, mirror * oa, atol=1e-4, err_msg=f"step {t}")
    assert np.abs(oa[15:23]).max() > 0.05  # the errors and curvatures were not all zero
