"""Lane-following environment with actuation delay, servo lag and rate limits, on highway-env.

Importing this package registers ``lane-following-v0`` with Gymnasium, so both
``gym.make("envs:lane-following-v0")`` and ``import envs; gym.make("lane-following-v0")`` work.
The env module itself (and highway-env) is imported only when the env is made; ``envs.path``,
``envs.tracks`` and ``envs.vehicle`` need only numpy (and scipy, lazily, for waypoint fitting).
"""
from gymnasium.envs.registration import register, registry

from envs.path import Projection, ReferencePath
from envs.tracks import TRACK_NAMES, make_track
from envs.vehicle import VehicleParams, VehicleState

ENV_ID = "lane-following-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="envs.lane_following:LaneFollowingEnv")

__all__ = ["ENV_ID", "Projection", "ReferencePath", "TRACK_NAMES", "VehicleParams", "VehicleState", "make_track"]
