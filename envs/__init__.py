"""Lane-following environment with actuation delay, servo lag and rate limits, on highway-env.

Importing this package registers :data:`ENV_ID` (``"lane-following-v0"``) with Gymnasium, so both
``gym.make("envs:lane-following-v0")`` and ``import envs; gym.make(envs.ENV_ID)`` work. The env
module itself (and highway-env) is imported only when the env is made; ``envs.path``,
``envs.tracks`` and ``envs.vehicle`` need only numpy (and scipy, lazily, for waypoint fitting).
"""
from gymnasium.envs.registration import register, registry

from envs.headless import headless
from envs.path import Projection, ReferencePath
from envs.tracks import available_tracks, make_track, register_track
from envs.vehicle import VehicleParams, VehicleState

#: The Gymnasium id of the env, registered on import.
ENV_ID = "lane-following-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="envs.lane_following:LaneFollowingEnv")

__all__ = ["ENV_ID", "Projection", "ReferencePath", "VehicleParams", "VehicleState", "available_tracks", "headless",
           "make_track", "register_track"]
