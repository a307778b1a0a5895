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
from dataclasses import dataclass, field, fields, replace
from typing import Any, List, Mapping

import numpy as np

from envs.schema import Key

#: The longest communication delay the env accepts (s); the observation's fixed layout covers it.
MAX_COMM_DELAY_S = 0.5


def _param(default: float, doc: str, lo: float, hi: float, lo_open: bool = False, hi_open: bool = False):
    """A :class:`VehicleParams` field declared with its config :class:`envs.schema.Key` (doc and bounds)."""
    return field(default=default, metadata={"key": Key("", default, doc, "float", lo, hi, lo_open, hi_open)})


@dataclass(frozen=True)
class VehicleParams:
    """Geometry and steering-actuator constants of the Ackermann car (paper, Sections 3.1, 3.3, 3.6).

    Each field is also an env config key of the same name (:func:`vehicle_keys`), declared here
    once with its doc and bounds.

    Attributes:
        wheelbase_m: L, distance between the axles (m). kappa = tan(delta) / L (Eq. 2).
        steering_ratio: k, steering-wheel angle over front-wheel angle (Eq. 6).
        max_front_wheel_angle_rad: delta_max, the front-wheel angle limit (rad).
        max_steering_wheel_rate: omega_max, the servo's slew limit at the steering wheel (rad/s).
        steer_time_constant_s: first-order lag of the steering servo (s); the paper's t2 response
            hysteresis is tuned against it.
        comm_delay_s: communication delay t1 between the controller and the servo (s).
    """

    wheelbase_m: float = _param(2.7, "L, distance between the axles (m)", 0.0, 20.0, lo_open=True)
    steering_ratio: float = _param(15.0, "k, steering-wheel angle / front-wheel angle (Eq. 6)", 0.0, 100.0,
                                   lo_open=True)
    max_front_wheel_angle_rad: float = _param(0.45, "delta_max, the front-wheel angle limit (rad)", 0.0,
                                              math.pi / 2, lo_open=True, hi_open=True)
    max_steering_wheel_rate: float = _param(6.0, "omega_max, servo rate limit at the steering wheel (rad/s)",
                                            0.0, 1e4, lo_open=True)
    steer_time_constant_s: float = _param(0.2, "tau, servo first-order lag (s) (paper 3.6)", 0.0, 5.0)
    comm_delay_s: float = _param(0.1, "t1, communication delay (s), a whole number of simulation steps "
                                      "(paper 3.3)", 0.0, MAX_COMM_DELAY_S)

    def __post_init__(self) -> None:
        for f in fields(self):
            key = replace(f.metadata["key"], name=f.name, label=f"VehicleParams.{f.name}")
            object.__setattr__(self, f.name, key.check(getattr(self, f.name)))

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

    def front_wheel_to_steering_wheel(self, delta):
        """The steering-wheel angle k * delta (rad) of a front-wheel angle (Eq. 6)."""
        return self.steering_ratio * delta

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
        return cls(**{k: v for k, v in config.items() if k in names})

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def vehicle_keys() -> List[Key]:
    """The env config keys of :class:`VehicleParams`' fields, with their defaults, docs and bounds."""
    return [replace(f.metadata["key"], name=f.name) for f in fields(VehicleParams)]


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

