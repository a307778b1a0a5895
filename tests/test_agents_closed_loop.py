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
