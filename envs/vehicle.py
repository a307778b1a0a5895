"""The one vehicle parameter set shared by the env and the controllers.

Every controller and the env read their vehicle constants from :class:`VehicleParams`, so a
change of wheelbase or steering ratio reaches all of them at once. It is also the one place that
turns a steering-wheel angle into the env's action (:meth:`VehicleParams.steering_wheel_to_action`).

Units are SI and radians. Angles named ``steering_wheel_*`` are at the steering wheel; ``delta`` /
``front_wheel_*`` is the front-wheel (road-wheel) angle; the two differ by the steering ratio
``k``: steering-wheel angle = k * delta (paper, Eq. 6).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Mapping

import numpy as np


@dataclass(frozen=True)
class VehicleParams:
    """Geometry and steering-actuator constants of the Ackermann car (paper, Sections 3.1, 3.3, 3.6).

    Attributes:
        wheelbase_m: L, distance between the axles (m). kappa = tan(delta) / L (Eq. 2).
        steering_ratio: k, steering-wheel angle over front-wheel angle (Eq. 6).
        max_front_wheel_angle_rad: delta_max, the front-wheel angle limit (rad).
        max_steering_wheel_rate: omega_max, the servo's slew limit at the steering wheel (rad/s).
        steer_time_constant_s: first-order lag of the steering servo (s); the paper's t2 response
            hysteresis is tuned against it.
        comm_delay_s: communication delay t1 between the controller and the servo (s).
    """

    wheelbase_m: float = 2.7
    steering_ratio: float = 15.0
    max_front_wheel_angle_rad: float = 0.45
    max_steering_wheel_rate: float = 6.0
    steer_time_constant_s: float = 0.2
    comm_delay_s: float = 0.1

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(value):
                raise ValueError(f"VehicleParams.{f.name} must be a finite number, got {value!r}")
        for name in ("wheelbase_m", "steering_ratio", "max_front_wheel_angle_rad", "max_steering_wheel_rate"):
            if getattr(self, name) <= 0:
                raise ValueError(f"VehicleParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("steer_time_constant_s", "comm_delay_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"VehicleParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.max_front_wheel_angle_rad < math.pi / 2:
            raise ValueError("VehicleParams.max_front_wheel_angle_rad must be below pi/2")

    # -- derived limits -------------------------------------------------------------------------
    @property
    def max_steering_wheel_angle_rad(self) -> float:
        """k * delta_max (rad at the steering wheel); the action's full scale."""
        return self.steering_ratio * self.max_front_wheel_angle_rad

    @property
    def max_curvature(self) -> float:
        """tan(delta_max) / L (1/m), the tightest turn the car can drive (Eqs. 2 and 10)."""
        return math.tan(self.max_front_wheel_angle_rad) / self.wheelbase_m

    # -- conversions ----------------------------------------------------------------------------
    def curvature_to_front_wheel_angle(self, kappa):
        """delta = atan(L * kappa) (inverse of Eq. 2). Works on floats and arrays."""
        return np.arctan(self.wheelbase_m * np.asarray(kappa, dtype=float)) if np.ndim(kappa) else math.atan(
            self.wheelbase_m * kappa)

    def front_wheel_angle_to_curvature(self, delta):
        """kappa = tan(delta) / L (Eq. 2)."""
        return np.tan(delta) / self.wheelbase_m if np.ndim(delta) else math.tan(delta) / self.wheelbase_m

    def steering_wheel_to_action(self, steering_wheel_angle: float) -> np.ndarray:
        """The env's action for a steering-wheel angle command (rad): shape (1,), float32, in [-1, 1].

        This is the only place that maps a steering-wheel angle to the action. Commands beyond the
        steering-wheel stop saturate at +-1 (the servo cannot turn further); a non-finite command
        raises ``ValueError``.
        """
        angle = float(steering_wheel_angle)
        if not math.isfinite(angle):
            raise ValueError(f"steering-wheel angle command must be finite, got {steering_wheel_angle!r}")
        frac = angle / self.max_steering_wheel_angle_rad
        return np.array([min(1.0, max(-1.0, frac))], dtype=np.float32)

    def action_to_steering_wheel(self, action) -> float:
        """Inverse of :meth:`steering_wheel_to_action`: the steering-wheel angle (rad) of an action."""
        return float(np.asarray(action, dtype=float).reshape(-1)[0]) * self.max_steering_wheel_angle_rad

    @classmethod
    def from_config(cls, config: Mapping[str, Any]) -> "VehicleParams":
        """Build from an env config dict: the keys named like the fields are taken, others ignored."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: float(v) for k, v in config.items() if k in names})

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class VehicleState:
    """What a controller sees each control cycle: the rear-axle pose and the steering state.

    Attributes:
        x, y: rear-axle position in the world frame (m).
        heading: yaw angle theta (rad, counter-clockwise from +x).
        speed: longitudinal speed v (m/s).
        front_wheel_angle: actual front-wheel angle delta at the wheels (rad).
        steering_wheel_angle: actual steering-wheel angle, k * delta (rad).
        time: simulation time (s).
    """

    x: float
    y: float
    heading: float
    speed: float
    front_wheel_angle: float
    steering_wheel_angle: float
    time: float = 0.0

