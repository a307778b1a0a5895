"""Closed loop: every controller drives the "paper" track at the paper's three speed limits
with the default 0.1 s communication delay and servo lag, without leaving the road."""
import gymnasium as gym
import numpy as np
import pytest

import envs
from agents import make_controller, rollout


def drive(name, speed_kph, track="paper"):
    env = gym.make(envs.ENV_ID, config={"track": track, "speed_limit_kph": speed_kph})
    assert env.unwrapped.config["comm_delay_s"] == 0.1
    ctrl = make_controller(name)
    lat = []
    episode = rollout(env, ctrl, seed=0, on_step=lambda step: lat.append(step.info["lateral_error"]))
    env.close()
    return episode.final_info, np.abs(lat).max(), ctrl


@pytest.mark.parametrize("speed_kph", [10, 15, 20])
@pytest.mark.parametrize("name", ["clothoid", "pure-pursuit", "stanley"])
def test_completes_paper_track(name, speed_kph):
    info, max_lat, ctrl = drive(name, speed_kph)
    assert info["completed"], f"{name} at {speed_kph} km/h stopped at s={info['s']:.1f} m"
    assert not info["off_road"]
    assert max_lat < 1.0  # the road is 2 m either side; 1 m would already be a bad miss
    if name == "clothoid":
        # The fallback branch is the exception, not the rule (Eq. 12 vs the preview interval).
        assert ctrl.fallback_count < 0.02 * ctrl.cycle_count


#: Every controller comes back within this distance (m of path) from the recovery scenarios.
RECOVERY_DISTANCE_M = 200.0


@pytest.mark.parametrize("name, scenario", [
    *[(n, sc) for n in ("clothoid", "pure-pursuit", "stanley", "mpc")
      for sc in ("recovery-5m", "recovery-10m", "recovery-45deg")],
])
def test_every_controller_recovers(name, scenario):
    """Started 5 m or 10 m beside a straight, or 45 degrees off its heading, the car comes back to
    within 0.1 m and stays (eval.metrics.settle_distance), in at most RECOVERY_DISTANCE_M."""
    from eval.plan import SCENARIOS
    from eval.runner import run_episode

    sc = SCENARIOS[scenario]
    result = run_episode(name, sc.track, 20.0, overrides=sc.config)
    row = result.row
    assert row["completed"], f"{name} did not complete {scenario}: {row['outcome']}"
    assert row["settle_distance_m"] <= RECOVERY_DISTANCE_M, (name, scenario, row["settle_distance_m"])
    if name in ("clothoid", "mpc"):  # the results row says how often the recovery arc fired
        assert row["recovery_cycles"] > 0 and row["fallback_cycles"] >= 0
    else:
        assert row["recovery_cycles"] is None and row["fallback_cycles"] is None


@pytest.mark.parametrize("name, scenario, seed", [
    *[("ppo", sc, k) for sc in ("recovery-5m", "recovery-10m", "recovery-45deg") for k in range(3)],
    *[("bc", sc, 0) for sc in ("recovery-5m", "recovery-10m", "recovery-45deg")],
    ("bc-ppo", "recovery-10m", 0), ("residual-ppo", "recovery-10m", 0),
])
def test_every_learned_agent_recovers(name, scenario, seed):
    """The same recovery scenarios for the shipped models. They trained from starts at most 1 m and
    0.4 rad off the path (train.ppo.TRAIN_ENV; bc never off it), never 5 m, 10 m or 45 degrees."""
    from eval.plan import SCENARIOS
    from eval.runner import run_episode

    sc = SCENARIOS[scenario]
    row = run_episode(name, sc.track, 20.0, overrides=sc.config, controller_kwargs={"seed": seed}).row
    assert row["completed"], f"{name} did not complete {scenario}: {row['outcome']}"
    assert row["settle_distance_m"] <= RECOVERY_DISTANCE_M, (name, scenario, row["settle_distance_m"])


def test_the_mpc_recovery_never_fires_near_the_path():
    info, max_lat, ctrl = drive("mpc", 20)
    assert ctrl.recovery_count == 0 and info["completed"]


def test_the_clothoid_recovery_never_fires_near_the_path():
    info, max_lat, ctrl = drive("clothoid", 15)
    assert ctrl.recovery_count == 0 and ctrl.fallback_count > 0  # Algorithm 1 as written, its fallback included
