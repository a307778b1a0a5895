"""Clothoid-curve trajectory tracking controller (the paper's Algorithms 1 and 2).

Reference: "Clothoid-Curve-Based Trajectory Tracking Control for Autonomous Vehicles",
Appl. Sci. 13, 2733 (2023), full text in ``shared/paper/``. Each step below names the equation it
implements. One control cycle (Algorithm 1):

1. Fewer than two path points: hold the previous cycle's command.
2. Predict the pose after the communication delay t1 with the current speed and front-wheel
   angle, on the arc of constant curvature (Eqs. 8 and 9).
3. The path point nearest the predicted pose starts the preview interval; its end lies
   ``s_length`` ahead (Algorithm 2).
4. For candidate end points from far to near, fit the three-arc G2 clothoid from the predicted
   pose and curvature to the candidate's pose and curvature; check the first arc S[0] against the
   maximum curvature (Eq. 10), the maximum curvature rate (Eq. 11, from Eq. 7) and its length
   (Eq. 12). Scanning far to near as Algorithm 1 does, each valid curve becomes the candidate
   until the first invalid one after it: the control curve is the nearest end of the farthest
   run of valid candidates (invalid ones before that run are skipped). If none is valid the
   maximum curvature rate is used with the sign of S[0]'s. All candidates are solved in one
   batched :func:`clothoid.fit_g2` call.
   *Recovery* (beyond the paper, for a car far off its path or its heading): when no candidate is
   valid and the predicted pose is more than ``recovery_threshold`` off the path or
   ``recovery_yaw_threshold`` off its heading, the paper's fallback would swing the car across
   the path at the full steering rate. Instead the car steers on the arc through the path point
   ``recovery_reach`` times the lateral error (at least the interval) ahead, kappa = 2 sin(alpha)/d
   (the geometry of Eq. 16), within the steering limit. Near the path this never fires, and the
   controller is Algorithm 1 as written.
5. Preview the control curve's curvature t2 ahead, behind the servo lag (Eq. 13, or Eq. 14 as an
   option), and turn it into a front-wheel angle (Eq. 2) and a steering-wheel angle (x k, Eq. 6).
6. Smooth the steering-wheel targets with a moving average.

Frames: the paper writes Eq. 8 in a vehicle frame with y forward and x lateral; here the vehicle
frame is x forward, y left (the ISO convention the env uses). The geometry is the same.
"""
from __future__ import annotations

import math
import numbers
from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from agents.base import Controller, check_state, recovery_curvature
from clothoid import fit_g2
from envs.path import ReferencePath
from envs.vehicle import VehicleParams, VehicleState

#: At most this many candidates per scan, whatever the speed (bounds the cycle's time and memory).
MAX_CANDIDATES = 400
#: The longest moving average over steering-wheel targets (samples; 10 s at 100 Hz).
MAX_FILTER_WINDOW = 1000
#: Upper bounds of the parameters (a delay of 1e300 s overflows the prediction, Eqs. 8-9).
PARAM_MAX = {"t1": 5.0, "t2": 5.0, "s_init": 1000.0, "interval_time": 60.0, "max_interval_turn": 2.0 * math.pi,
             "candidate_spacing": 100.0, "lateral_accel": 100.0, "v_slow": 50.0, "experienced_value": 1000.0,
             "recovery_threshold": 1000.0, "recovery_reach": 1000.0, "recovery_yaw_threshold": 1000.0}


def predict_after_delay(x: float, y: float, heading: float, speed: float, kappa: float, t1: float):
    """Pose after ``t1`` seconds at constant speed and curvature (paper, Eqs. 8 and 9).

    Eq. 8, in the current vehicle frame (x forward, y left)::

        s = v t1,  r = 1/kappa = L / tan(delta),  dtheta = s / r = s kappa
        dx = r sin(dtheta),   dy = r (1 - cos(dtheta))

    written as ``dx = s sinc(dtheta)``, ``dy = s dtheta/2 sinc(dtheta/2)^2`` so that the
    straight-line limit kappa -> 0 (r -> inf) is exact rather than 0 * inf. Eq. 9 rotates it into
    the world frame by the current heading; the curvature is kept (kappa_g = kappa_v).

    Returns:
        (x_g, y_g, theta_g, kappa_g) in m, m, rad, 1/m.
    """
    s = speed * t1
    dtheta = s * kappa
    # np.sinc(u) = sin(pi u) / (pi u)
    dx = s * float(np.sinc(dtheta / math.pi))
    dy = s * 0.5 * dtheta * float(np.sinc(dtheta / (2.0 * math.pi))) ** 2
    c, sn = math.cos(heading), math.sin(heading)
    x_g = x + dx * c - dy * sn  # Eq. 9
    y_g = y + dx * sn + dy * c
    return x_g, y_g, heading + dtheta, kappa


def max_curvature(speed, params: VehicleParams, lateral_accel: float, v_slow: float = 0.1,
                  cap_at_steering_limit: bool = False):
    """Maximum curvature of the control curve (paper, Eq. 10), 1/m.

    ``tan(delta_max) / L`` below ``v_slow``, ``a_y / v^2`` at or above it, exactly as written.
    Above ``v_slow`` Eq. 10 lets ``a_y / v^2`` exceed the steering geometry at low speed (3 m/s^2
    at 3 m/s allows 0.33 1/m on a car that turns 0.18 1/m at full lock). With
    ``cap_at_steering_limit`` the result is also capped at ``tan(delta_max) / L``; that is not the
    paper's rule, and it makes the fallback fire through the tight turns (``docs/design.md``), so it
    is off by default.
    """
    geometric = params.max_curvature
    if speed < v_slow:
        return geometric
    kappa = lateral_accel / (speed * speed)
    return min(kappa, geometric) if cap_at_steering_limit else kappa


def max_curvature_rate(speed, front_wheel_angle, params: VehicleParams, v_slow: float = 0.1,
                       experienced_value: float = 0.5):
    """Maximum curvature rate with arc length of the control curve (paper, Eq. 11), 1/m^2.

    ``omega / (k L v cos^2 delta)`` above ``v_slow`` (Eq. 7: the steering-wheel rate limit omega
    mapped to d kappa / ds), the paper's experienced value 0.5 at or below it.
    """
    if speed <= v_slow:
        return experienced_value
    c = math.cos(front_wheel_angle)
    return params.max_steering_wheel_rate / (params.steering_ratio * params.wheelbase_m * speed * c * c)


def min_first_arc_length(speed: float) -> float:
    """Minimum length of S[0] (paper, Eq. 12), m: ``0.5 v`` above 2 m/s, 1 m at or below."""
    return 0.5 * speed if speed > 2.0 else 1.0


class MovingAverage:
    """Mean of the last ``window`` values (Algorithm 1's final smoothing step)."""

    def __init__(self, window: int) -> None:
        if isinstance(window, bool) or not isinstance(window, numbers.Integral) or not 1 <= window <= MAX_FILTER_WINDOW:
            raise ValueError(f"moving-average window (filter_window) must be an integer in [1, {MAX_FILTER_WINDOW}], "
                             f"got {window!r}")
        self.window = int(window)
        self._values: deque = deque(maxlen=self.window)

    def reset(self) -> None:
        self._values.clear()

    def __call__(self, value: float) -> float:
        self._values.append(float(value))
        return sum(self._values) / len(self._values)


@dataclass
class ClothoidCycle:
    """Diagnostics of the last control cycle (for plots, tests and tuning)."""

    predicted_pose: tuple = (math.nan,) * 4
    s_start: float = math.nan
    s_length: float = math.nan
    n_candidates: int = 0
    chosen_end_s: float = math.nan
    fallback: bool = False
    dkappa: float = math.nan
    kappa_preview: float = math.nan
    target_steering_wheel: float = math.nan
    recovery: bool = False


class ClothoidTrackingController(Controller):
    """The paper's clothoid-curve tracking controller (Algorithms 1 and 2).

    Args:
        t1: communication delay used for the pose prediction (s); ``None`` takes the vehicle's
            ``comm_delay_s`` at reset (0.1 s, the paper's measured t1).
        t2: steering-servo response time previewed on the control curve (s), Eq. 13. The paper
            tunes it to the servo; with the env's first-order lag plus its rate limit, a little more
            than the lag is used by default (``docs/design.md``).
        s_init: initial / minimum preview-interval length (m), Algorithm 2.
        interval_time: the interval grows with speed as ``interval_time * v`` (s), Algorithm 2.
        max_interval_turn: the interval is shortened so that the reference turns by at most this
            much over it (rad); a G2 fit across more than a right angle is a poor control curve.
        candidate_spacing: spacing of the candidate end points along the interval (m).
        filter_window: length of the moving average over steering-wheel targets (samples).
        lateral_accel: a_y of Eq. 10 (m/s^2).
        v_slow: the low-speed threshold of Eqs. 10 and 11 (m/s).
        experienced_value: the low-speed curvature-rate bound of Eq. 11 (1/m^2).
        preview: ``"curvature"`` (Eq. 13) or ``"steering_rate"`` (Eq. 14).
        cap_curvature_at_steering_limit: also cap Eq. 10 at ``tan(delta_max)/L`` (not the
            paper's rule; off by default, see :func:`max_curvature`).
        recovery_threshold, recovery_yaw_threshold: beyond the paper: when no candidate is valid
            and the predicted pose is more than this far off the path (m) or off its heading (rad),
            candidates are also sought further ahead (the recovery, see step 4) before the paper's
            fallback is used. Within both the controller is exactly Algorithm 1.
        recovery_reach: how far the recovery looks, in multiples of the lateral error.

    The vehicle constants (L, k, delta_max, omega) come from the ``VehicleParams`` given to
    :meth:`reset`, the same ones the env simulates.
    """

    name = "clothoid"

    def __init__(self, t1: Optional[float] = None, t2: float = 0.3, s_init: float = 8.0,
                 interval_time: float = 3.0, max_interval_turn: float = 0.5 * math.pi,
                 candidate_spacing: float = 0.5, filter_window: int = 5, lateral_accel: float = 3.0,
                 v_slow: float = 0.1, experienced_value: float = 0.5, preview: str = "curvature",
                 cap_curvature_at_steering_limit: bool = False, recovery_threshold: float = 0.25,
                 recovery_reach: float = 4.0, recovery_yaw_threshold: float = 0.15) -> None:
        super().__init__()
        for key, value in dict(t2=t2, s_init=s_init, interval_time=interval_time,
                               max_interval_turn=max_interval_turn, candidate_spacing=candidate_spacing,
                               lateral_accel=lateral_accel, v_slow=v_slow,
                               experienced_value=experienced_value).items():
            if (isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)) or value < 0
                    or value > PARAM_MAX[key]):
                raise ValueError(f"clothoid controller parameter {key} must be a finite number in "
                                 f"[0, {PARAM_MAX[key]:g}], got {value!r}")
        if t1 is not None and (isinstance(t1, bool) or not isinstance(t1, (int, float)) or not math.isfinite(t1)
                               or not 0 <= t1 <= PARAM_MAX["t1"]):
            raise ValueError(f"clothoid controller parameter t1 must be in [0, {PARAM_MAX['t1']:g}] s or None, "
                             f"got {t1!r}")
        if candidate_spacing <= 0 or lateral_accel <= 0:
            raise ValueError("candidate_spacing and lateral_accel must be > 0")
        if preview not in ("curvature", "steering_rate"):
            raise ValueError(f"preview must be 'curvature' (Eq. 13) or 'steering_rate' (Eq. 14), got {preview!r}")
        self.t1_param = t1
        self.t2 = float(t2)
        self.s_init = float(s_init)
        self.interval_time = float(interval_time)
        self.max_interval_turn = float(max_interval_turn)
        self.candidate_spacing = float(candidate_spacing)
        self.lateral_accel = float(lateral_accel)
        self.v_slow = float(v_slow)
        self.experienced_value = float(experienced_value)
        self.preview = preview
        self.cap_curvature_at_steering_limit = bool(cap_curvature_at_steering_limit)
        for key, value in dict(recovery_threshold=recovery_threshold, recovery_reach=recovery_reach,
                               recovery_yaw_threshold=recovery_yaw_threshold).items():
            if (isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value))
                    or not 0 < value <= PARAM_MAX[key]):
                raise ValueError(f"clothoid controller parameter {key} must be a finite number in "
                                 f"(0, {PARAM_MAX[key]:g}], got {value!r}")
        self.recovery_threshold = float(recovery_threshold)
        self.recovery_reach = float(recovery_reach)
        self.recovery_yaw_threshold = float(recovery_yaw_threshold)
        self.recovery_count = 0
        self._recovering = False
        self.filter = MovingAverage(filter_window)
        self.t1 = 0.1 if t1 is None else float(t1)
        self.cycle = ClothoidCycle()
        self.fallback_count = 0
        self.cycle_count = 0

    def reset(self, path: Optional[ReferencePath], params: VehicleParams, dt: float = 0.01, **kwargs) -> None:
        super().reset(path, params, dt, **kwargs)
        self.t1 = params.comm_delay_s if self.t1_param is None else self.t1_param
        self.filter.reset()
        self.cycle = ClothoidCycle()
        self.fallback_count = 0
        self.recovery_count = 0
        self._recovering = False
        self.cycle_count = 0
        if self.has_path():
            # Cumulative turn int_0^s |kappa| ds at the path samples (trapezoidal), for Algorithm 2.
            k = np.abs(path.curvature)
            self._turn = np.concatenate(([0.0], np.cumsum(0.5 * (k[1:] + k[:-1]) * np.diff(path.s))))

    # -- Algorithm 2 ------------------------------------------------------------------------------
    def interval_length(self, s_start: float, speed: float) -> float:
        """Length of the preview-point interval (Algorithm 2), m.

        Starts from ``s_init``, grows with speed (``interval_time * v``), is shortened where the
        reference turns by more than ``max_interval_turn`` over it (never below what Eq. 12 needs
        of a three-arc solution: about three first-arc lengths), and ends at the path's end; near
        the end it may reach onto the path's straight extension so that Eq. 12 can still be met.
        """
        path = self.path
        floor = 3.0 * min_first_arc_length(speed) + self.candidate_spacing
        s_length = max(self.s_init, self.interval_time * speed)
        # Curvature: the turn int |kappa| ds from s_start, from the path's cumulative turn.
        turn_start = float(np.interp(s_start, path.s, self._turn))
        if float(np.interp(s_start + s_length, path.s, self._turn)) - turn_start > self.max_interval_turn:
            s_cut = float(np.interp(turn_start + self.max_interval_turn, self._turn, path.s))
            s_length = max(s_cut - s_start, floor)
        # Length of the path ahead.
        return float(min(s_length, max(path.length - s_start, floor)))

    # -- Algorithm 1 ------------------------------------------------------------------------------
    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        check_state(state)  # a named ValueError for a non-finite field, called through action() or not
        params = self.params
        path = self.path
        # Step 1: no usable reference path -> the previous cycle's command.
        if not self.has_path():
            return self.last_command
        self.cycle_count += 1
        v = max(float(state.speed), 0.0)
        delta_v = float(state.front_wheel_angle)
        kappa_v = params.front_wheel_angle_to_curvature(delta_v)  # Eq. 2

        # Step 2: the pose after the communication delay t1 (Eqs. 8, 9).
        xg, yg, thg, kg = predict_after_delay(state.x, state.y, state.heading, v, kappa_v, self.t1)

        # Step 3: the preview interval (Algorithm 2), starting at the nearest path point.
        proj = self.project(xg, yg, thg)
        s_start = float(proj.s)
        s_length = self.interval_length(s_start, v)
        n = min(MAX_CANDIDATES, max(1, int(math.floor(s_length / self.candidate_spacing + 1e-9))))
        # Candidates ordered far -> near, as the paper scans them.
        s_cand = s_start + self.candidate_spacing * np.arange(n, 0, -1, dtype=float)

        # Step 4: one batched three-arc G2 fit for the whole interval, checked against Eqs. 10-12.
        pose = (xg, yg, thg, kg)
        kmax = max_curvature(v, params, self.lateral_accel, self.v_slow, self.cap_curvature_at_steering_limit)
        dkmax = max_curvature_rate(v, delta_v, params, self.v_slow, self.experienced_value)
        limits = (kmax, dkmax, min_first_arc_length(v))
        chosen, s0, solved = self._scan(pose, s_cand, limits)
        e_abs, yaw_abs = abs(proj.lateral_error), abs(proj.yaw_error)
        if self._recovering:  # stay until the car is back on the path
            self._recovering = e_abs > 0.2 * self.recovery_threshold or yaw_abs > 0.2 * self.recovery_yaw_threshold
        else:
            self._recovering = chosen is None and (e_abs > self.recovery_threshold
                                                   or yaw_abs > self.recovery_yaw_threshold)
        recovery = self._recovering
        if recovery:
            # Recovery (beyond the paper): this far off the path, or off its heading, no candidate can
            # be reached within Eqs. 10-12, and the paper's fallback (below) swings the car across the
            # path. Steer instead on the arc through the path point recovery_reach * |e| (at least the
            # interval) ahead: kappa = 2 sin(alpha) / d, Eq. 16's geometry, within the steering limit,
            # until the car is back within a fifth of the thresholds.
            reach = max(s_length, self.recovery_reach * abs(proj.lateral_error))
            kappa_r = recovery_curvature(path, xg, yg, thg, s_start + reach, params.max_curvature)
            dkappa = math.nan
            fallback = False
            chosen_s = s_start + reach
            self.recovery_count += 1
        elif chosen is not None:
            dkappa = float(s0.dkappa[chosen])
            fallback = False
            chosen_s = float(s_cand[chosen])
        else:
            # No valid curve: the maximum curvature rate with the sign of S[0]'s. The sign is taken
            # from the farthest candidate that solved: the nearest one (0.5 m ahead) turns this into
            # a high-gain bang-bang loop that the project's prototype found unstable.
            sign = float(np.sign(s0.dkappa[solved[0]])) if solved.size else 0.0
            dkappa = sign * dkmax
            fallback = True
            chosen_s = math.nan
            self.fallback_count += 1

        # Step 5: preview the curvature t2 ahead behind the servo lag.
        if recovery:
            kappa_preview = kappa_r
            target = params.front_wheel_to_steering_wheel(params.curvature_to_front_wheel_angle(kappa_r))
        elif self.preview == "curvature":
            kappa_preview = kappa_v + dkappa * v * self.t2             # Eq. 13
            delta = params.curvature_to_front_wheel_angle(kappa_preview)  # Eq. 2 inverted
            target = params.front_wheel_to_steering_wheel(delta)          # Eq. 6: angle = k delta
        else:
            omega = dkappa * params.steering_ratio * params.wheelbase_m * v * math.cos(delta_v) ** 2  # Eq. 14
            target = params.front_wheel_to_steering_wheel(delta_v) + omega * self.t2
            kappa_preview = params.front_wheel_angle_to_curvature(target / params.steering_ratio)
        # Step 6: moving average of the steering-wheel targets.
        command = self.filter(target)
        self.last_command = command
        self.cycle = ClothoidCycle((xg, yg, thg, kg), s_start, s_length, n, chosen_s, fallback, dkappa,
                                   kappa_preview, target, recovery)
        return command

    def _scan(self, pose, s_cand: np.ndarray, limits):
        """Step 4 on the candidates at arc lengths ``s_cand`` (far to near): the batched G2 fit from
        ``pose``, the checks of S[0] against Eqs. 10-12, and Algorithm 1's scan.

        Scanning far -> near, a valid S[0] becomes the candidate and the scan goes on; the first
        invalid one after a valid run ends it, and the candidate (the nearest valid end of that run)
        is the control curve. Invalid candidates before the first valid one are skipped.

        Returns ``(chosen index or None, S[0] of every candidate, indices of the solved ones)``.
        """
        xg, yg, thg, kg = pose
        kmax, dkmax, s0_min = limits
        n = s_cand.size
        cx, cy, cth, ck = self.path.interpolate(s_cand)
        g2 = fit_g2(xg, yg, thg, kg, cx, cy, cth, ck)  # the shared start broadcasts against the n end points
        s0 = g2.segments[0]
        ok = np.asarray(g2.ok)
        with np.errstate(invalid="ignore"):
            k_end0 = s0.kappa0 + s0.dkappa * s0.length
            valid = (ok
                     & (np.maximum(np.abs(s0.kappa0), np.abs(k_end0)) <= kmax)  # Eq. 10
                     & (np.abs(s0.dkappa) <= dkmax)                              # Eq. 11
                     & (s0.length > s0_min))                                     # Eq. 12
        idx_valid = np.flatnonzero(valid)
        if not idx_valid.size:
            return None, s0, np.flatnonzero(ok)
        first = idx_valid[0]
        after = np.flatnonzero(~valid[first:])
        return first + (after[0] - 1 if after.size else n - 1 - first), s0, np.flatnonzero(ok)

