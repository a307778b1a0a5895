"""The config of ``lane-following-v0``: every key declared once, with default, type, bounds and doc.

:data:`ENV_CONFIG` is the one source of :attr:`LaneFollowingEnv.CONFIG_DOC`,
:meth:`LaneFollowingEnv.default_config` and the env's validation. The vehicle's keys
(``wheelbase_m`` ... ``comm_delay_s``) are declared on :class:`envs.vehicle.VehicleParams`.
``python -m envs.config`` prints the table in Markdown (``docs/env.md`` holds it).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Dict

import numpy as np

from envs.actuator import delay_steps
from envs.schema import Key, Schema
from envs.tracks import (MAX_ARC_RADIUS_M, MAX_SURVEY_NOISE_M, MIN_ARC_RADIUS_M, RANDOM_MAX_RADIUS_M, RANDOM_MIN_RADIUS_M,
                         SURVEY_SPACING_M)
from envs.vehicle import vehicle_keys

#: The speed limits the env accepts (km/h): below the lower one a lap takes hours of steps.
MIN_SPEED_KPH = 2.0
MAX_SPEED_KPH = 150.0
MAX_FREQUENCY_HZ = 1000
#: The most physics steps an episode's time limit may allow (about 10 minutes on this project's machine;
#: the longest episode of the comparison, Zandvoort at 10 km/h, is allowed about 230,000): a speed profile
#: that hardly moves, or a very long track, gets a ``ValueError`` at reset, not an episode without end.
MAX_EPISODE_PHYSICS_STEPS = 10_000_000


#: The config keys ``randomize`` may draw per episode: the plant's actuation, the speed limit, and the
#: start's offset from the path (for learning to recover).
PLANT_KEYS = ("comm_delay_s", "steer_time_constant_s", "max_steering_wheel_rate", "speed_limit_kph")
START_KEYS = ("initial_lateral_offset_m", "initial_yaw_offset_rad")
RANDOMIZABLE_KEYS = PLANT_KEYS + START_KEYS


def _check_randomize(c: Dict[str, Any]) -> None:
    """Normalize ``c["randomize"]`` to ``{key: (lo, hi)}`` of floats, each bound valid for its key."""
    keys = ENV_CONFIG.keys
    spec = c["randomize"]
    if spec is None:
        return
    if not isinstance(spec, dict):
        raise ValueError(f"config['randomize'] must be None or a dict {{key: (lo, hi)}}, got {type(spec).__name__}")
    out = {}
    for name, rng in spec.items():
        if name not in RANDOMIZABLE_KEYS:
            raise ValueError(f"config['randomize'] cannot draw {name!r}; it draws {', '.join(RANDOMIZABLE_KEYS)}")
        if not isinstance(rng, (list, tuple, np.ndarray)) or len(rng) != 2:  # a set has no order, a dict no pair
            raise ValueError(f"config['randomize'][{name!r}] must be a pair (lo, hi), got {rng!r}")
        key = replace(keys[name], label=f"config['randomize'][{name!r}]")
        lo, hi = key.check(rng[0]), key.check(rng[1])
        if not lo <= hi:
            raise ValueError(f"config['randomize'][{name!r}] = {rng!r}: lo must not exceed hi")
        if name == "initial_lateral_offset_m" and max(abs(lo), abs(hi)) >= c["max_lateral_error_m"]:
            raise ValueError(f"config['randomize'][{name!r}] = {rng!r} must lie inside max_lateral_error_m "
                             f"({c['max_lateral_error_m']!r}): the episode would start off the road")
        out[name] = (float(lo), float(hi))
    c["randomize"] = out


def _cross_checks(c: Dict[str, Any]) -> None:
    w = (c["reward_lateral_weight"] + c["reward_lateral_peak_weight"] + c["reward_yaw_weight"]
         + c["reward_steering_rate_weight"])
    if w > 1.0 + 1e-12:
        raise ValueError(f"config: reward_lateral_weight + reward_lateral_peak_weight + reward_yaw_weight + "
                         f"reward_steering_rate_weight = {w!r} must not exceed 1 (the reward stays in [-1, 1])")
    if 0.0 < c["reward_lateral_turn_scale_m"] < 1e-4:
        raise ValueError(f"config['reward_lateral_turn_scale_m'] ({c['reward_lateral_turn_scale_m']!r}) must be 0 "
                         f"(off) or at least 1e-4, as reward_lateral_scale_m")
    if not c["random_min_radius_m"] <= c["random_max_radius_m"]:
        raise ValueError(f"config['random_min_radius_m'] ({c['random_min_radius_m']!r}) must not exceed "
                         f"random_max_radius_m ({c['random_max_radius_m']!r})")
    if abs(c["initial_lateral_offset_m"]) >= c["max_lateral_error_m"]:
        raise ValueError(f"config['initial_lateral_offset_m'] ({c['initial_lateral_offset_m']!r}) must be smaller "
                         f"in size than max_lateral_error_m ({c['max_lateral_error_m']!r})")
    if c["simulation_frequency"] % c["policy_frequency"]:
        raise ValueError(f"config['policy_frequency'] ({c['policy_frequency']}) must divide "
                         f"simulation_frequency ({c['simulation_frequency']})")
    try:
        delay_steps(c["comm_delay_s"], 1.0 / c["simulation_frequency"])
    except ValueError as exc:
        raise ValueError(f"config['comm_delay_s']: {exc}") from None
    v0 = c["initial_speed_kph"]
    if v0 is not None and v0 > c["speed_limit_kph"]:
        raise ValueError(f"config['initial_speed_kph'] ({v0!r}) must not exceed speed_limit_kph "
                         f"({c['speed_limit_kph']!r}): the env starts at or below the limit")


ENV_CONFIG = Schema([
    Key("track", "paper", "track name (envs.tracks.available_tracks()), (N, 2) waypoint array or CSV path; "
                          "'random' and 'corners' are redrawn each reset", "any"),
    Key("speed_limit_kph", 15.0, "speed limit of the speed profile (km/h)", lo=MIN_SPEED_KPH, hi=MAX_SPEED_KPH),
    Key("initial_speed_kph", None, "speed at reset (km/h), at most the limit; None: the profile's speed at the start",
        lo=0.0, hi=MAX_SPEED_KPH, optional=True),
    Key("max_lateral_accel_mps2", 1.5, "comfort limit v^2 |kappa| of the speed profile (m/s^2)", lo=0.0, hi=20.0,
        lo_open=True),
    Key("max_accel_mps2", 1.0, "acceleration limit of the speed profile (m/s^2)", lo=0.0, hi=20.0, lo_open=True),
    Key("max_decel_mps2", 1.5, "braking limit of the speed profile (m/s^2)", lo=0.0, hi=20.0, lo_open=True),
    Key("simulation_frequency", 100, "physics steps per second (Hz)", "int", lo=1, hi=MAX_FREQUENCY_HZ),
    Key("policy_frequency", 100, "actions per second (Hz); divides simulation_frequency", "int", lo=1,
        hi=MAX_FREQUENCY_HZ),
    *vehicle_keys(),
    Key("dynamics", "kinematic", "'kinematic' (rear-axle bicycle, Eq. 2) or 'dynamic' (linear-tyre SUV bicycle)",
        "choice", choices=("kinematic", "dynamic")),
    Key("position_noise_std", 0.0, "std of the noise on the x, y the controllers see (info['state'] and the "
                                   "observation) (m)", lo=0.0, hi=10.0),
    Key("heading_noise_std", 0.0, "std of the noise on the heading the controllers see (rad)", lo=0.0, hi=math.pi),
    Key("max_lateral_error_m", 2.0, "|lateral error| that ends the episode (m); the drawn lane is twice as wide",
        lo=0.01, hi=1000.0),
    Key("initial_lateral_offset_m", 0.0, "start this far left of the path start (m)", lo=-1000.0, hi=1000.0),
    Key("initial_yaw_offset_rad", 0.0, "start with this heading error (rad)", lo=-math.pi, hi=math.pi),
    Key("reward_lateral_weight", 0.8, "w_lat, weight of the lateral-error term (weights sum to at most 1)",
        lo=0.0, hi=1.0),
    Key("reward_lateral_peak_weight", 0.0, "w_peak, weight of the quadratic lateral term min(1, (e / e_peak)^2), "
                                           "which charges decimetre errors as RMS does (0: off)", lo=0.0, hi=1.0),
    Key("reward_lateral_peak_scale_m", 0.3, "e_peak, the lateral error where the quadratic term reaches 1 (m)",
        lo=1e-3, hi=10.0),
    Key("reward_yaw_weight", 0.18, "w_yaw, weight of the yaw-error term", lo=0.0, hi=1.0),
    Key("reward_steering_rate_weight", 0.02, "w_rate, weight of the steering-rate term", lo=0.0, hi=1.0),
    Key("reward_lateral_scale_m", 0.001, "e0, the lateral error where the lateral term's log shape bends (m)",
        lo=1e-4, hi=10.0),
    Key("reward_lateral_turn_scale_m", 0.0, "e_turn, e0 in a turn at the car's limit: the lateral term bends at "
                                            "e0 * (e_turn / e0)^r, r = min(1, the largest absolute curvature within "
                                            "reward_turn_window_m / the car's max curvature), so at e0 on a "
                                            "straight and at e_turn at the limit (m); 0: off, e0 everywhere",
        lo=0.0, hi=10.0),
    Key("reward_turn_window_m", 3.0, "half-width of the arc-length window, around the car's station, whose "
                                     "largest absolute curvature sets r for reward_lateral_turn_scale_m (m)",
        lo=0.0, hi=100.0),
    Key("reward_yaw_scale_rad", 0.05, "psi0, the yaw error where the yaw term's log shape bends (rad)", lo=1e-4,
        hi=1.0),
    Key("reward_offroad_penalty", 1.0, "the reward is -this on the step that leaves the road", lo=0.0, hi=1.0),
    Key("preview_offsets_m", (1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0),
        "arc-length offsets (m) of the path preview in the observation", "floats", lo=0.0, hi=500.0,
        lo_open=True, length=32, increasing=True),
    Key("time_limit_factor", 1.5, "truncate after this factor times the profile's time for the whole path",
        lo=0.0, hi=20.0, lo_open=True),
    Key("random_min_radius_m", RANDOM_MIN_RADIUS_M, "smallest arc radius of the 'random' and 'corners' tracks "
                                                    "(m); the car's limit is wheelbase_m / "
                                                    "tan(max_front_wheel_angle_rad), about 5.6 m",
        lo=MIN_ARC_RADIUS_M, hi=MAX_ARC_RADIUS_M),
    Key("random_max_radius_m", RANDOM_MAX_RADIUS_M, "largest arc radius of the 'random' and 'corners' tracks (m)",
        lo=MIN_ARC_RADIUS_M, hi=MAX_ARC_RADIUS_M),
    Key("random_bends", True, "the 'random' track also draws S-bends (R 15-60 m) and lane changes; False: "
                              "straights and arcs only, as a circuit is made", "bool"),
    Key("random_survey_noise_m", 0.0, f"the 'random' and 'corners' tracks as surveyed: their centre line sampled every "
                                      f"{SURVEY_SPACING_M:g} m, each point moved by Gaussian noise of this std "
                                      "and smoothed by the waypoint spline, as a circuit's file is, so its "
                                      "curvature varies everywhere as a measured road's does (m); 0: the "
                                      "designed road, exactly", lo=0.0, hi=MAX_SURVEY_NOISE_M),
    Key("randomize", None, "domain randomization: {key: (lo, hi)} drawn uniformly at each reset, for keys "
                           f"in {RANDOMIZABLE_KEYS} (comm_delay_s rounded to whole simulation steps); None: off",
        "any", optional=True),
    Key("screen_width", 600, "render width (px)", "int", lo=16, hi=4096),
    Key("screen_height", 600, "render height (px)", "int", lo=16, hi=4096),
    Key("scaling", 8.0, "render scale (px/m)", lo=0.0, hi=100.0, lo_open=True),
    Key("centering_position", (0.5, 0.5), "where the vehicle sits in the frame, fractions of width and height",
        "fractions", length=2),
    Key("show_trajectory", True, "draw the driven rear-axle trace", "bool"),
], checks=[_cross_checks, _check_randomize])


if __name__ == "__main__":  # pragma: no cover - documentation helper
    print(ENV_CONFIG.markdown())
