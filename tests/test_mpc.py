"""The delay-compensated MPC (agents/mpc.py): it drives, it predicts the delay exactly, it falls back."""
import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env)
from agents import make_controller
from agents.mpc import MPCController
from eval.runner import run_episode

# A short road: 12 m straight, a left arc of radius 12 m over 60 degrees, 12 m straight (~37 m).
_phi = np.linspace(0.0, math.pi / 3, 40)
SHORT = np.vstack([np.c_[np.linspace(0.0, 12.0, 25)[:-1], np.zeros(24)],
                   np.c_[12.0 + 12.0 * np.sin(_phi), 12.0 * (1.0 - np.cos(_phi))][:-1],
                   np.c_[12.0 + 12.0 * math.sin(math.pi / 3) + 0.5 * np.arange(25) * math.cos(math.pi / 3),
                         12.0 * (1.0 - math.cos(math.pi / 3)) + 0.5 * np.arange(25) * math.sin(math.pi / 3)]])


def _env(track=SHORT, speed_kph=15.0, **config):
    return gym.make("envs:lane-following-v0", config={"track": track, "speed_limit_kph": speed_kph, **config})


def drive(ctrl, env, profile=True, max_steps=None):
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    ctrl.reset(base.path, base.vehicle_params, dt=1.0 / base.config["policy_frequency"],
               speed_profile=base.speed_profile if profile else None)
    infos = [info]
    done = False
    while not done and (max_steps is None or len(infos) <= max_steps):
        obs, _, terminated, truncated, info = env.step(ctrl.action(info["state"], obs))
        infos.append(info)
        done = terminated or truncated
    return infos


def test_registered_and_delay_parameter_follows_vehicle():
    ctrl = make_controller("mpc")
    assert isinstance(ctrl, MPCController)
    env = _env(comm_delay_s=0.05)
    drive(ctrl, env, max_steps=2)
    assert ctrl.t1 == 0.05 and ctrl._n_delay == 5
    wrong = make_controller("mpc", t1=0.2)
    drive(wrong, env, max_steps=2)
    assert wrong.t1 == 0.2 and wrong._n_delay == 20
    for bad in (dict(horizon_s=0.0), dict(t1=-0.1), dict(q_yaw=float("nan")), dict(max_iter=0),
                dict(fine_steps=1.5)):
        with pytest.raises(ValueError):
            make_controller("mpc", **bad)
    # every parameter has an upper bound, so that no value makes a cycle's QP unbounded
    for bad, says in ((dict(horizon_s=400.0), r"horizon_s must be a finite number in \[0, 10\]"),
                      (dict(fine_steps=20_000), r"fine_steps must be an integer in \[0, 1,000\]"),
                      (dict(max_iter=10 ** 12), "max_iter must be an integer in"), (dict(t1=1e300), "t1 must be")):
        with pytest.raises(ValueError, match=says):
            make_controller("mpc", **bad)
    fine = make_controller("mpc", coarse_step_s=0.001, horizon_s=5.0)  # each bound holds; together 500 steps...
    with pytest.raises(ValueError, match="make 5,000 model steps at a 0.001 s control period, over MAX_MODEL_STEPS"):
        drive(fine, _env(simulation_frequency=1000, policy_frequency=1000), max_steps=1)  # ...or 5,000 at 1 kHz


def test_delay_prediction_is_exact():
    """Step 1: the pose the MPC predicts at the end of the delay is the one the env reaches."""
    env = _env()
    ctrl = make_controller("mpc")
    infos = []
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    ctrl.reset(base.path, base.vehicle_params, dt=0.01, speed_profile=base.speed_profile)
    predicted = []
    for _ in range(400):
        action = ctrl.action(info["state"], obs)
        predicted.append(ctrl.cycle.delayed_pose)
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        if terminated or truncated:
            break
    D = ctrl._n_delay
    err = [math.hypot(p[0] - i["x"], p[1] - i["y"]) for p, i in zip(predicted, infos[D - 1:])]
    assert len(err) > 300
    assert max(err) < 1e-9


def test_completes_paper_at_10_kph_and_beats_pure_pursuit():
    mpc = run_episode("mpc", "paper", 10.0).row
    pp = run_episode("pure-pursuit", "paper", 10.0).row
    assert mpc["completed"]
    assert mpc["max_lateral_m"] < pp["max_lateral_m"]
    assert mpc["rms_lateral_m"] < pp["rms_lateral_m"]
    # and by a wide margin: the MPC is within 5 cm everywhere on the paper track at 10 km/h
    assert mpc["max_lateral_m"] < 0.05


def test_works_without_the_speed_profile():
    env = _env(speed_kph=20.0)
    ctrl = make_controller("mpc")
    infos = drive(ctrl, env, profile=False)
    assert infos[-1]["completed"]
    assert ctrl._profile is None
    assert max(abs(i["lateral_error"]) for i in infos) < 0.1


def test_fallback_is_counted_and_uses_the_shifted_plan(monkeypatch):
    """Step 5: a failed solve (here every third one) falls back to the last plan, shifted."""
    env = _env()
    ctrl = make_controller("mpc")
    real = MPCController._solve
    calls = {"n": 0}

    def flaky(self, solver):
        calls["n"] += 1
        return None if calls["n"] % 3 == 0 else real(self, solver)

    monkeypatch.setattr(MPCController, "_solve", flaky)
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    ctrl.reset(base.path, base.vehicle_params, dt=0.01, speed_profile=base.speed_profile)
    failed = 0
    done = False
    while not done:
        plan_before = None if ctrl._plan_eps is None else ctrl._nominal(0.0, 0.0, 0.0).copy()
        action = ctrl.action(info["state"], obs)
        if ctrl.cycle.fallback:
            failed += 1
            assert ctrl.cycle.status.startswith("fallback")
            # the command is the previous plan's lead, one period later, on the delayed angle
            lo, hi = -ctrl._knee, ctrl._knee
            expected = ctrl.cycle.theta0 + float(np.clip(plan_before[0], lo, hi))
            assert ctrl.cycle.command == pytest.approx(
                base.vehicle_params.action_to_steering_wheel(base.vehicle_params.steering_wheel_to_action(expected)))
        obs, _, terminated, truncated, info = env.step(action)
        assert math.isfinite(info["lateral_error"])
        done = terminated or truncated
    assert failed > 100
    assert ctrl.fallback_count == failed
    assert info["completed"]


def test_iteration_limit_forces_fallbacks():
    """OSQP stopped after one iteration rarely has a solution: those cycles fall back, counted."""
    env = _env()
    ctrl = make_controller("mpc", max_iter=1)
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    ctrl.reset(base.path, base.vehicle_params, dt=0.01, speed_profile=base.speed_profile)
    statuses = []
    for _ in range(50):
        obs, _, _, _, info = env.step(ctrl.action(info["state"], obs))
        statuses.append(ctrl.cycle.status)
        assert math.isfinite(info["steering_wheel_command"])
    fell_back = [st for st in statuses if st.startswith("fallback")]
    assert len(fell_back) >= 10
    assert ctrl.fallback_count == len(fell_back) and ctrl.cycle_count == 50
    assert all(("maximum iterations" in st or "time limit" in st) for st in fell_back)


def test_deterministic():
    """No wall-clock limit and no timer-driven rho updates: the same run gives the same commands."""
    runs = []
    for _ in range(2):
        infos = drive(make_controller("mpc"), _env())
        runs.append([i["steering_wheel_command"] for i in infos])
    assert runs[0] == runs[1]
