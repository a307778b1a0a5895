"""The steering actuation chain: communication delay, then a rate-limited first-order servo.

How a steering command reaches the wheels on a car with a CAN-bus steering servo (paper,
Sections 3.3 and 3.6), stepped once per *simulation* step of length ``dt``:

1. **Delay line** (the paper's communication delay t1, Section 3.3): the steering-wheel command
   issued at time t becomes the servo's target at exactly t + ``comm_delay_s``. ``comm_delay_s``
   must be a whole number D of simulation steps; the line holds D commands.
2. **Servo** (the paper's steering-system response hysteresis, Section 3.6): the steering-wheel
   angle theta follows its target u with a first-order lag of time constant tau
   (``steer_time_constant_s``) and never faster than omega_max (``max_steering_wheel_rate``,
   rad/s at the steering wheel)::

       d theta / dt = clip((u - theta) / tau, -omega_max, +omega_max)

   integrated exactly over each step (a rate-limited straight segment, then the exponential).
   With tau = 0 the servo is a pure rate limiter.
3. The front-wheel angle is delta = theta / k (Eq. 6), clipped to +-delta_max.
"""
from __future__ import annotations

import math
from collections import deque
from typing import List

from envs.vehicle import VehicleParams


def delay_steps(comm_delay_s: float, dt: float) -> int:
    """The number of simulation steps in ``comm_delay_s``; ValueError if it is not a whole number."""
    n = comm_delay_s / dt
    steps = int(round(n))
    if abs(n - steps) > 1e-6:
        raise ValueError(f"comm_delay_s={comm_delay_s!r} must be a whole number of simulation steps "
                         f"(1/simulation_frequency = {dt!r} s)")
    return steps


def servo_step(theta: float, target: float, dt: float, tau: float, rate: float) -> float:
    """Exact solution of d theta/dt = clip((target - theta)/tau, -rate, rate) after ``dt`` seconds."""
    err = target - theta
    if err == 0.0:
        return theta
    sign = 1.0 if err > 0.0 else -1.0
    mag = abs(err)
    knee = tau * rate  # below this error the lag, not the rate limit, sets the speed
    t_left = dt
    if mag > knee:
        t_lin = (mag - knee) / rate
        if t_lin >= dt:
            return theta + sign * rate * dt
        mag = knee
        t_left = dt - t_lin
    if tau <= 0.0:
        return target
    return target - sign * mag * math.exp(-t_left / tau)


class SteeringActuator:
    """Delay line + rate-limited first-order servo + wheel-angle clip, per simulation step.

    Attributes:
        steering_wheel_angle: theta, the actual steering-wheel angle (rad).
        front_wheel_angle: delta = clip(theta / k, +-delta_max) (rad).
        target: the command the servo is following now (the one issued comm_delay_s ago).
    """

    def __init__(self, params: VehicleParams, dt: float) -> None:
        self.params = params
        self.dt = float(dt)
        self.n_delay = delay_steps(params.comm_delay_s, self.dt)
        self._tau = params.steer_time_constant_s
        self._rate = params.max_steering_wheel_rate
        self._k = params.steering_ratio
        self._dmax = params.max_front_wheel_angle_rad
        self._pipe: deque = deque()
        self.reset()

    def reset(self, steering_wheel_angle: float = 0.0) -> None:
        """Servo at ``steering_wheel_angle``, the delay line filled with that same command."""
        self.steering_wheel_angle = float(steering_wheel_angle)
        self.target = self.steering_wheel_angle
        self._pipe = deque([self.steering_wheel_angle] * self.n_delay)
        self.front_wheel_angle = self._wheel(self.steering_wheel_angle)

    def _wheel(self, theta: float) -> float:
        d = theta / self._k
        return self._dmax if d > self._dmax else (-self._dmax if d < -self._dmax else d)

    def step(self, command: float) -> float:
        """Feed this simulation step's command (rad at the steering wheel); advance by dt.

        Returns the front-wheel angle at the end of the step.
        """
        if self.n_delay:
            pipe = self._pipe
            pipe.append(command)
            self.target = pipe.popleft()
        else:
            self.target = command
        self.steering_wheel_angle = servo_step(self.steering_wheel_angle, self.target, self.dt, self._tau, self._rate)
        self.front_wheel_angle = self._wheel(self.steering_wheel_angle)
        return self.front_wheel_angle

    def predict(self, horizon_steps: int, hold: float) -> List[float]:
        """The steering-wheel angles (rad) of the next ``horizon_steps`` simulation steps, in order.

        The servo is fed the commands now in the delay line, then ``hold`` (the command issued
        last) for the steps beyond the delay. The actuator's state is not changed. This is what
        the servo will do if no new command arrives; it is exact over the first ``n_delay`` steps,
        whatever the controller sends next.
        """
        theta, tau, rate, dt = self.steering_wheel_angle, self._tau, self._rate, self.dt
        pipe = self._pipe
        n_pipe = len(pipe)
        out = []
        for k in range(horizon_steps):
            target = pipe[k] if k < n_pipe else hold
            theta = servo_step(theta, target, dt, tau, rate)
            out.append(theta)
        return out

    def wheel_angle(self, steering_wheel_angle: float) -> float:
        """The front-wheel angle delta = clip(theta / k, +-delta_max) (rad) of a steering-wheel angle."""
        return self._wheel(steering_wheel_angle)

    @property
    def pending(self) -> List[float]:
        """The commands in the delay line, oldest (next to reach the servo) first."""
        return list(self._pipe)
