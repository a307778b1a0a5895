"""Pure pursuit, the paper's classical baseline, exactly as its Eqs. 15 and 16 define it.

Reference: the paper in ``shared/paper/``, Section 4.1.3 (after Samuel et al., its Ref. [9]).

The preview (look-ahead) distance depends on speed only (Eq. 15), with the speed in km/h::

    l_d = 5 m                 v < 10 km/h
    l_d = 0.5 * v[km/h] m     10 <= v < 50 km/h
    l_d = 25 m                v >= 50 km/h

The look-ahead point is the point ahead on the reference path at distance ``l_d`` from the rear
axle; ``alpha`` is the angle between the vehicle's heading and the vector to it. The arc through
the rear axle, tangent to the heading, through that point gives the front-wheel angle (Eq. 16)::

    delta = atan(2 L sin(alpha) / l_d),     steering-wheel angle = k * delta   (Eq. 6)

No delay compensation and no tuning: this is the baseline the paper measured against.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from agents.base import Controller, check_state
from envs.path import ReferencePath
from envs.vehicle import VehicleState

MPS_TO_KPH = 3.6


def lookahead_distance(speed: float) -> float:
    """Preview distance l_d of Eq. 15 (m) for a speed in m/s."""
    speed_kph = speed * MPS_TO_KPH
    if speed_kph < 10.0:
        return 5.0
    if speed_kph < 50.0:
        return 0.5 * speed_kph
    return 25.0


def lookahead_point(path: ReferencePath, x: float, y: float, s_from: float, distance: float,
                    step: float = 0.1) -> tuple[float, float, float]:
    """The first point ahead of ``s_from`` on ``path`` at Euclidean distance ``distance`` from (x, y).

    Searches forward along the path (beyond its end it continues straight), refining the crossing
    by linear interpolation between samples ``step`` apart. Returns (x, y, s) of that point.
    """
    # Any point at distance d lies at least d - |offset| ahead along the path; search up to 3 d.
    s = s_from + np.arange(0.0, 3.0 * distance + 2.0 * step, step)
    px, py, _, _ = path.interpolate(s)
    dist = np.hypot(px - x, py - y)
    beyond = np.flatnonzero(dist >= distance)
    if not beyond.size:  # far off the path: aim at the farthest sample
        return float(px[-1]), float(py[-1]), float(s[-1])
    i = int(beyond[0])
    if i == 0:
        return float(px[0]), float(py[0]), float(s[0])
    w = (distance - dist[i - 1]) / (dist[i] - dist[i - 1])
    return (float(px[i - 1] + w * (px[i] - px[i - 1])), float(py[i - 1] + w * (py[i] - py[i - 1])),
            float(s[i - 1] + w * (s[i] - s[i - 1])))


class PurePursuitController(Controller):
    """Pure pursuit about the rear axle with the paper's speed-scheduled preview (Eqs. 15, 16).

    It has no parameters of its own: L and k come from the ``VehicleParams`` given to ``reset``.
    """

    name = "pure-pursuit"

    def __init__(self) -> None:
        super().__init__()
        self.last_lookahead = (math.nan, math.nan)

    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        check_state(state)  # a named ValueError for a non-finite field, called through action() or not
        if not self.has_path():
            return self.last_command
        path = self.path
        proj = self.project(state.x, state.y, state.heading)
        l_d = lookahead_distance(max(float(state.speed), 0.0))          # Eq. 15
        tx, ty, _ = lookahead_point(path, state.x, state.y, float(proj.s), l_d)
        self.last_lookahead = (tx, ty)
        alpha = math.atan2(ty - state.y, tx - state.x) - state.heading
        delta = math.atan(2.0 * self.params.wheelbase_m * math.sin(alpha) / l_d)  # Eq. 16
        self.last_command = self.params.front_wheel_to_steering_wheel(delta)     # Eq. 6
        return self.last_command

