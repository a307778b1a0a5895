"""Stanley, the front-axle cross-track controller (beyond the paper; a second classical baseline).

Reference: Hoffmann, Tomlin, Montemerlo, Thrun, "Autonomous Automobile Trajectory Tracking for
Off-Road Driving", ACC 2007, Eq. (9)::

    delta = psi_e + atan(k_e * e / (k_soft + v))

``psi_e`` is the path heading minus the vehicle heading at the point nearest the front axle, ``e``
the front axle's cross-track error, signed so that the second term steers back towards the path.
``k_soft`` (m/s) keeps the law finite at standstill, as in the reference. delta is limited to the
steering stop; the steering-wheel angle is k * delta (paper, Eq. 6).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from agents.base import Controller, check_state
from envs.vehicle import VehicleState


class StanleyController(Controller):
    """Stanley lateral control about the front axle.

    Args:
        gain: k_e, cross-track gain (1/s): metres of error per m/s of speed that make 45 deg.
        softening: k_soft, added to the speed in the denominator (m/s).
    """

    name = "stanley"

    def __init__(self, gain: float = 1.0, softening: float = 1.0) -> None:
        super().__init__()
        for key, value in dict(gain=gain, softening=softening).items():
            if not (isinstance(value, (int, float)) and math.isfinite(value)) or value <= 0:
                raise ValueError(f"stanley parameter {key} must be a finite number > 0, got {value!r}")
        self.gain = float(gain)
        self.softening = float(softening)

    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        check_state(state)  # a named ValueError for a non-finite field, called through action() or not
        if not self.has_path():
            return self.last_command
        L = self.params.wheelbase_m
        fx = state.x + L * math.cos(state.heading)
        fy = state.y + L * math.sin(state.heading)
        proj = self.project(fx, fy, state.heading)
        psi_e = -float(proj.yaw_error)           # path heading - vehicle heading
        e = float(proj.lateral_error)            # left of the path positive -> steer right
        delta = psi_e + math.atan(-self.gain * e / (self.softening + max(float(state.speed), 0.0)))
        dmax = self.params.max_front_wheel_angle_rad
        delta = min(dmax, max(-dmax, delta))
        self.last_command = self.params.front_wheel_to_steering_wheel(delta)  # Eq. 6
        return self.last_command

