"""``lane-following-v0``: follow a reference path while the steering reaches the wheels late.

See :class:`LaneFollowingEnv`. Physics lives in :mod:`envs.actuator` (delay line + servo),
:mod:`envs.dynamics` (bicycle models) and :mod:`envs.speed_profile`; the road and the rendering
are highway-env's (:mod:`envs.road`, :class:`highway_env.envs.common.graphics.EnvViewer`).
"""
from __future__ import annotations

import copy
import math
from typing import Any, Dict, List, Mapping, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from clothoid import wrap_angle
from envs.actuator import SteeringActuator
from envs.config import ENV_CONFIG, MAX_EPISODE_PHYSICS_STEPS, PLANT_KEYS
from envs.dynamics import make_dynamics
from envs.path import ReferencePath
from envs.speed_profile import SpeedProfile
from envs.tracks import available_tracks, make_track, track_entry
from envs.vehicle import MAX_COMM_DELAY_S, VehicleParams, VehicleState

KPH = 1.0 / 3.6  # m/s per km/h

#: Scales that bring the observation entries to about [-1, 1].
SPEED_SCALE_MPS = 10.0
LATERAL_SCALE_M = 0.2
YAW_SCALE_RAD = 0.5
YAW_RATE_SCALE = 1.0
LATERAL_VELOCITY_SCALE = 1.0
DELAY_SCALE_S = MAX_COMM_DELAY_S
TAU_SCALE_S = 0.5
RATE_WINDOW_S = 0.1
OBS_BOUND = 10.0
#: The times ahead (s) of the steering preview in the observation: the steering-wheel angle the
#: servo will reach if no new command arrives (:meth:`SteeringActuator.predict`). The same
#: entries for every ``comm_delay_s`` (up to MAX_COMM_DELAY_S) and every ``policy_frequency``.
STEER_PREVIEW_S = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
#: Observation entries before the path preview (the preview adds 4 per ``preview_offsets_m``).
N_FIXED_OBS = 2 + len(STEER_PREVIEW_S) + 3 + 5 + 3


def observation_names(preview_offsets_m) -> List[str]:
    """Names of the observation entries, in order, for the preview offsets ``preview_offsets_m`` (m)."""
    names = ["speed", "steering_wheel_angle"] + [f"steering_wheel_in_{t:g}s" for t in STEER_PREVIEW_S]
    names += ["comm_delay", "steer_time_constant", "steering_rate_limit"]
    names += ["lateral_error", "yaw_error", "curvature", "yaw_rate", "lateral_velocity"]
    names += ["lateral_error_after_delay", "yaw_error_after_delay", "curvature_after_delay"]
    for d in preview_offsets_m:
        names += [f"preview_{d:g}m_{q}" for q in ("x", "y", "heading", "curvature")]
    return names


def curvature_indices(n_obs: int) -> np.ndarray:
    """Indices of the path-curvature entries (each / kmax) in an observation of ``n_obs`` entries, shape
    ``(2 + n_preview,)`` of int: at the projection, after the delay, then each preview's, in that order
    (the entries :func:`observation_names` calls ``curvature``, ``curvature_after_delay`` and
    ``preview_*_curvature``).

    Raises:
        ValueError: ``n_obs`` is not ``N_FIXED_OBS + 4 * n_preview`` for some ``n_preview`` >= 0.
    """
    n_preview, rest = divmod(int(n_obs) - N_FIXED_OBS, 4)
    if n_preview < 0 or rest:
        raise ValueError(f"an observation of {n_obs} entries is not this env's: it has {N_FIXED_OBS} + 4 per "
                         f"preview offset")
    names = observation_names(range(1, n_preview + 1))
    return np.array([i for i, name in enumerate(names) if name.endswith("curvature") or name == "curvature_after_delay"])


class LaneFollowingEnv(gym.Env):
    """Lateral control of an Ackermann car on a reference path, with delayed, lagging steering.

    The car (rear-axle kinematic bicycle, paper Section 3.1, Eq. 2; or a linear-tyre dynamic
    bicycle with ``"dynamics": "dynamic"``) drives at a speed the env sets (a speed profile under
    ``speed_limit_kph`` that slows for curves, :mod:`envs.speed_profile`). The agent only steers.
    Each simulation step (``simulation_frequency``, 100 Hz) the steering command passes a
    communication delay of ``comm_delay_s`` (paper Section 3.3) and a servo with first-order lag
    ``steer_time_constant_s`` and rate limit ``max_steering_wheel_rate`` (Section 3.6), then the
    front-wheel angle is clipped to ``max_front_wheel_angle_rad`` (:mod:`envs.actuator`).

    **Action**: ``Box(-1, 1, (1,), float32)``: the steering-wheel angle target as a fraction of the
    maximum steering-wheel angle ``k * delta_max`` (use ``vehicle_params.steering_wheel_to_action``).
    Values outside [-1, 1] are clipped; a non-finite action raises ``ValueError``. It is held for
    ``simulation_frequency / policy_frequency`` simulation steps.

    **Observation**: ``Box(-10, 10, (n,), float32)`` with n = 23 + 4 * len(``preview_offsets_m``) (59
    by default), one fixed layout for every ``comm_delay_s`` (up to 0.5 s) and every
    ``policy_frequency``, so one policy can be run at any delay. Errors and preview are taken from
    the measured pose, the same noisy pose as ``info["state"]``, so learned and classical
    controllers see the same measurement. Entries (:meth:`observation_layout` names them;
    :meth:`observation_mirror` gives their signs under a left-right mirror of the road):

    ========  ==================================================================  ==============
    index     entry                                                               scale
    ========  ==================================================================  ==============
    0         speed v                                                             / 10 m/s
    1         actual steering-wheel angle theta                                   / (k dmax)
    2 .. 11   steering-wheel angle the servo reaches 0.05, 0.1, ... 0.5 s ahead     / (k dmax)
              if no new command arrives (the delay line, then the last command)
    12        comm_delay_s t1                                                     / 0.5 s
    13        steer_time_constant_s tau                                           / 0.5 s
    14        angle the servo can turn in 0.1 s, omega_max * 0.1 s                / (k dmax)
    15        lateral error e (left of the path positive)                         / 0.2 m
    16        yaw error (vehicle - path heading)                                  / 0.5 rad
    17        path curvature at the projection                                    / kmax
    18        yaw rate                                                            / 1 rad/s
    19        lateral velocity of the rear axle (0 when kinematic)                / 1 m/s
    20 .. 22  after the delay: lateral error, yaw error and path curvature of     / 0.2 m,
              the pose predicted t1 ahead (kinematic bicycle at constant speed     / 0.5 rad,
              on the steering the delay line makes certain)                       / kmax
    23+4j ..  preview j at s + ``preview_offsets_m[j]``: x, y in the vehicle      x/d, y/d,
    26+4j     frame, relative heading, curvature                                  /pi, /kmax
    ========  ==================================================================  ==============

    with kmax = tan(dmax) / L and d the preview offset; entries are clipped to +-10.

    **Reward** per policy step, dimensionless and in [-1, 1]: the weighted sum of named terms
    (:meth:`_rewards`, from the true, noise-free errors), each given in ``info["reward_terms"]``::

        r = 1 - w_lat * l(e / e0, e_max / e0) - w_yaw * l(yaw_error / psi0, pi / psi0)
              - w_rate * min(1, (delta_command / (omega_max * dt_policy))^2)
              - w_peak * min(1, (e / e_peak)^2)
        l(z, z_max) = min(1, log(1 + z^2) / log(1 + z_max^2))

    (terms ``alive``, ``lateral``, ``yaw``, ``steering_rate``, ``lateral_peak``; weights
    :attr:`reward_weights`, which sum to at most 1, so r is in [0, 1] on the road; w_peak is 0 by
    default, a quadratic charge on decimetre errors for experiments: docs/learning.md; with
    ``reward_lateral_turn_scale_m`` e_turn, 0 by default, e0 moves geometrically towards e_turn as
    the largest |curvature| within ``reward_turn_window_m`` of the car nears the car's limit, so a
    centimetre off the line costs less around near-limit turns, also for experiments), and r = -``reward_offroad_penalty`` on the
    step that leaves the road (term ``offroad``). The log shape keeps the reward sensitive to
    millimetre errors (``reward_lateral_scale_m``, e0 = 1 mm: a cut of a tenth earns about as much
    at 2 mm as at 20 cm) and bounded far off the line; delta_command is the change of the
    steering-wheel command since the last policy step, so a command changing as fast as the servo
    can follow costs the full w_rate. What the controllers earn: docs/learning.md.

    **Randomization** (``randomize``, for training): at each reset, each listed key is drawn
    uniformly from its range with the env's seeded generator; ``info["plant"]`` gives the plant's
    values. ``initial_lateral_offset_m`` and ``initial_yaw_offset_rad`` may be drawn too (the start
    off the path, for learning to come back).

    **Termination**: ``completed`` when the projection reaches the end of the path; off-road when
    |e| > ``max_lateral_error_m``, or when the car is more than that behind the path's start. **Truncation**: after ``time_limit_factor`` times the time the
    speed profile needs for the whole path.

    **Reset**: ``reset(seed=...)`` draws the road (``random`` track), the plant and the noise from
    the seed; the env takes no reset ``options`` (an empty dict or None), and any other gets a
    ``ValueError``: what an episode is is set by the config.

    **info** (each step and at reset): ``lateral_error``, ``yaw_error``, ``s``, ``speed``,
    ``steering_wheel_angle`` (actual), ``steering_wheel_command`` (as applied, after clipping),
    ``front_wheel_angle``, ``curvature``, ``completed``, ``off_road``, true ``x``, ``y``,
    ``heading`` (rear axle), ``time``, ``state``: a :class:`VehicleState` as the controllers
    see it (pose with ``position_noise_std`` / ``heading_noise_std`` noise, seeded by ``reset``),
    and after each step ``reward_terms``.

    **Config**: ``gym.make(ENV_ID, config={...})`` or keyword arguments
    (``gym.make(ENV_ID, speed_limit_kph=20)``). Every key is declared once in
    :data:`envs.config.ENV_CONFIG`; an unknown key or a value outside its bounds gets a
    ``ValueError`` naming it. The keys (generated from that declaration):


    ``env.unwrapped.path`` (this episode's :class:`ReferencePath`), ``.vehicle_params``,
    ``.config``, ``.speed_profile`` (:class:`envs.speed_profile.SpeedProfile`),
    ``.time_limit_steps`` (policy steps before truncation), ``.road`` (highway-env ``Road`` with
    one :class:`envs.road.PathLane`) and ``.vehicle`` (a highway-env ``Vehicle`` mirroring the
    car, synchronised when read). ``configure(config)`` changes the config (apply with ``reset``).
    """

    if __doc__:  # (None under python -OO)
        __doc__ += "\n".join("    " + line for line in ENV_CONFIG.markdown().splitlines()) + "\n"

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 100}

    #: Every config key and what it means, with its accepted values (from :data:`envs.config.ENV_CONFIG`).
    CONFIG_DOC: Dict[str, str] = ENV_CONFIG.docs()

    def __init__(self, config: Optional[Dict[str, Any]] = None, render_mode: Optional[str] = None,
                 **kwargs: Any) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        if config is not None and not isinstance(config, dict):
            raise ValueError(f"config must be a dict, got {type(config).__name__}")
        both = sorted(set(config or {}) & set(kwargs))
        if both:
            raise ValueError(f"config key(s) {both} given both in config and as keyword arguments")
        self.render_mode = render_mode
        self.config: Dict[str, Any] = self.default_config()
        self.viewer = None
        self.road = None
        self._hw_vehicle = None
        self.path: Optional[ReferencePath] = None
        self._needs_reset = True
        self._built = False
        self.configure({**(config or {}), **kwargs})
        self.reset()

    # ------------------------------------------------------------------------------------------
    # configuration
    # ------------------------------------------------------------------------------------------
    @classmethod
    def default_config(cls) -> Dict[str, Any]:
        """The documented defaults (see :attr:`CONFIG_DOC` for each key's meaning)."""
        return ENV_CONFIG.defaults()

    def configure(self, config: Dict[str, Any]) -> None:
        """Merge ``config`` into the current config, validate it and rebuild the env; ``reset()`` next.

        The rebuild starts a new car and servo, so :meth:`step` refuses to run until the next
        :meth:`reset`. A config that fails leaves the env's config as it was.

        Raises:
            ValueError: an unknown key (the message lists the valid ones) or a bad value (names the key).
        """
        if not isinstance(config, dict):
            raise ValueError(f"config must be a dict, got {type(config).__name__}")
        ENV_CONFIG.check_names(config)
        merged = dict(self.config)
        merged.update(copy.deepcopy({k: v for k, v in config.items() if k != "track"}))
        if "track" in config:
            track = config["track"]
            if isinstance(track, (np.ndarray, list, tuple)):  # the env's own read-only copy of waypoints, so that
                try:                                          # changing the caller's array does not move the road
                    track = np.array(track, copy=True)
                except ValueError as exc:  # a ragged list
                    raise ValueError(f"config['track']: the waypoints are not an (N, 2) array: {exc}") from None
                track.setflags(write=False)
            merged["track"] = track
        validated = ENV_CONFIG.validate(merged)  # a bad value fails here, with nothing changed
        previous, self.config = self.config, validated
        self._needs_reset = True
        try:
            self._build()
        except Exception:  # e.g. a track that does not load: rebuild the env of the config before
            self.config = previous
            if self._built:
                self._build()
            raise
        self._built = True

    def _build(self) -> None:
        c = self.config
        self._dt = 1.0 / c["simulation_frequency"]
        self._frames = c["simulation_frequency"] // c["policy_frequency"]
        self._dt_policy = self._dt * self._frames
        self.metadata = dict(self.metadata, render_fps=c["policy_frequency"])
        track = c["track"]
        entry = track_entry(track) if isinstance(track, str) and track in available_tracks() else None
        self._redrawn = entry if entry is not None and entry.redrawn else None  # e.g. "random"
        try:
            self._fixed_path = None if self._redrawn is not None else make_track(track)
        except ValueError as exc:
            raise ValueError(f"config['track']: {exc}") from None
        self._fixed_profile = None
        self._emax = float(c["max_lateral_error_m"])
        self._offsets = [float(d) for d in np.asarray(c["preview_offsets_m"], dtype=float).reshape(-1)]
        self._steer_preview_steps = [max(1, int(round(t / self._dt))) for t in STEER_PREVIEW_S]
        self._obs_dim = N_FIXED_OBS + 4 * len(self._offsets)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self._obs_dim,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        #: weight of each named reward term (see :meth:`_rewards`)
        self.reward_weights: Dict[str, float] = {
            "alive": 1.0, "lateral": -c["reward_lateral_weight"], "yaw": -c["reward_yaw_weight"],
            "steering_rate": -c["reward_steering_rate_weight"], "lateral_peak": -c["reward_lateral_peak_weight"]}
        self._peak_scale = float(c["reward_lateral_peak_scale_m"])
        e0, psi0 = float(c["reward_lateral_scale_m"]), float(c["reward_yaw_scale_rad"])
        self._reward_scales = (e0, math.log1p((self._emax / e0) ** 2), psi0, math.log1p((math.pi / psi0) ** 2))
        e_turn = float(c["reward_lateral_turn_scale_m"])
        self._turn_ratio = e_turn / e0 if e_turn > 0.0 else None  # e_turn / e0, or None: e0 everywhere
        self._turn_window = float(c["reward_turn_window_m"])
        self._turn_kappa = None  # per path sample, max |curvature| within the window (set per path by _rewards)
        self._turn_kappa_path = None
        self._pos_noise = float(c["position_noise_std"])
        self._head_noise = float(c["heading_noise_std"])
        self._set_plant({})
        if self.viewer is not None:
            self.close()

    def _set_plant(self, drawn: Dict[str, float]) -> None:
        """Build the vehicle, actuator and dynamics from the config with ``drawn`` values on top."""
        c = {**self.config, **drawn}
        try:
            self.vehicle_params = VehicleParams.from_config(c)
        except ValueError as exc:
            raise ValueError(f"config: {exc}") from None
        p = self.vehicle_params
        self.plant = {k: float(c[k]) for k in PLANT_KEYS}
        self._start_offset = (float(c["initial_lateral_offset_m"]), float(c["initial_yaw_offset_rad"]))
        self._v_limit = float(c["speed_limit_kph"]) * KPH
        self._swa_max = p.max_steering_wheel_angle_rad
        self._kmax = p.max_curvature
        self.actuator = SteeringActuator(p, self._dt)
        self.dynamics = make_dynamics(c["dynamics"], p)
        self._rate_ref = p.max_steering_wheel_rate * self._dt_policy
        self._plant_obs = [p.comm_delay_s / DELAY_SCALE_S, p.steer_time_constant_s / TAU_SCALE_S,
                           p.max_steering_wheel_rate * RATE_WINDOW_S / self._swa_max]

    def _draw_plant(self) -> None:
        """Draw this episode's ``randomize`` values (seeded by ``reset``) and rebuild the plant."""
        spec = self.config["randomize"]
        if not spec:
            return
        drawn = {}
        for name, (lo, hi) in spec.items():
            value = float(self.np_random.uniform(lo, hi)) if hi > lo else lo
            if name == "comm_delay_s":  # a whole number of simulation steps
                value = round(value / self._dt) * self._dt
            drawn[name] = value
        self._set_plant(drawn)
        if "speed_limit_kph" in drawn:
            self._fixed_profile = None

    @staticmethod
    def observation_shape(config: Dict[str, Any]) -> Tuple[int]:
        """The observation's shape under ``config`` (missing keys take their defaults), without building the env."""
        offsets = config.get("preview_offsets_m", ENV_CONFIG.keys["preview_offsets_m"].default)
        return (N_FIXED_OBS + 4 * int(np.asarray(offsets, dtype=float).size),)

    def observation_layout(self) -> list:
        """Names of the observation entries, in order (:func:`observation_names`)."""
        return observation_names(self._offsets)

    #: The observation entries that keep their sign when the road, the car and its steering are
    #: mirrored left-right (all others change sign: steering, errors, curvatures, lateral offsets).
    MIRROR_EVEN = ("speed", "comm_delay", "steer_time_constant", "steering_rate_limit")

    def observation_mirror(self) -> np.ndarray:
        """The observation's sign under a left-right mirror, shape (n,): +1 or -1 per entry.

        Mirroring the road (y -> -y), the car's pose and every steering angle maps the observation
        ``obs`` to ``observation_mirror() * obs``: speed, the plant's constants and the preview's
        forward distance keep their sign; steering angles, errors, curvatures, yaw rate, lateral
        velocity and the preview's lateral offset and heading change it. A policy that is odd under
        this map steers alike on a road and its mirror image, and not at all where the two coincide
        (a straight road, on the line, wheels straight).
        """
        return np.array([1.0 if (n in self.MIRROR_EVEN or n.endswith("m_x")) else -1.0
                         for n in self.observation_layout()])

    # ------------------------------------------------------------------------------------------
    # gymnasium API
    # ------------------------------------------------------------------------------------------
    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if options is not None and not (isinstance(options, Mapping) and len(options) == 0):
            # not silently ignored: a key here would change nothing
            raise ValueError(f"lane-following-v0 takes no reset options, got {options!r}; set env config keys "
                             "instead (gym.make('lane-following-v0', config={...}))")
        super().reset(seed=seed)
        c = self.config
        self._needs_reset = False
        self._draw_plant()
        if self._redrawn is not None:
            self.path = self._redrawn.build(int(self.np_random.integers(2 ** 31 - 1)),
                                            min_radius_m=c["random_min_radius_m"],
                                            max_radius_m=c["random_max_radius_m"], bends=c["random_bends"],
                                            survey_noise_m=c["random_survey_noise_m"])
            profile = None
        else:
            self.path = self._fixed_path
            profile = self._fixed_profile
        v0 = None if c["initial_speed_kph"] is None else float(c["initial_speed_kph"]) * KPH
        if profile is None:
            profile = SpeedProfile(self.path, self._v_limit, float(c["max_lateral_accel_mps2"]),
                                   float(c["max_accel_mps2"]), float(c["max_decel_mps2"]), v_initial=v0)
            if self._redrawn is None:
                self._fixed_profile = profile
        self.speed_profile = profile
        self.time_limit_steps = int(math.ceil(float(c["time_limit_factor"]) * profile.nominal_time() / self._dt_policy))
        if self.time_limit_steps * self._frames > MAX_EPISODE_PHYSICS_STEPS:
            self._needs_reset = True  # step() refuses to run an episode that was never set up
            raise ValueError(f"this episode's time limit is {self.time_limit_steps * self._frames:,} physics steps "
                             f"({self.time_limit_steps * self._dt_policy:,.0f} s), over MAX_EPISODE_PHYSICS_STEPS "
                             f"({MAX_EPISODE_PHYSICS_STEPS:,}): the {self.path.length:,.0f} m path at this speed "
                             f"profile (speed_limit_kph, max_accel_mps2, initial_speed_kph) and time_limit_factor "
                             f"would take that long")
        x0, y0, h0, _ = self.path.interpolate(0.0)
        off, yaw_off = self._start_offset
        self.dynamics.reset(x0 - off * math.sin(h0), y0 + off * math.cos(h0), h0 + yaw_off)
        self.actuator.reset(0.0)
        self.speed = profile.initial_speed
        self.time = 0.0
        self.steps = 0
        self._command = 0.0
        self._proj = self.path.project(self.dynamics.x, self.dynamics.y, self.dynamics.heading, s_hint=0.0)
        self._completed = False
        self._off_road = False
        self._noise = []
        self._noise_i = 0
        self.road = None
        self._hw_vehicle = None
        self._trace = [(self.dynamics.x, self.dynamics.y)] if self.render_mode is not None else None
        if self.render_mode == "human":
            self.render()
        self._measure()
        return self._observation(), self._info()

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step(): configure() rebuilt the env, or the last reset() failed")
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":  # refuse strings, bools, complex and objects rather than convert them
            raise ValueError(f"action must be a real number (a steering fraction), got {action!r} "
                             f"(dtype {raw.dtype})")
        a = raw.astype(np.float64).reshape(-1)
        if a.size != 1:
            raise ValueError(f"action must have one element (steering fraction), got shape {np.shape(action)}")
        frac = float(a[0])
        if not math.isfinite(frac):
            raise ValueError(f"action must be finite, got {action!r}")
        frac = 1.0 if frac > 1.0 else (-1.0 if frac < -1.0 else frac)
        cmd = frac * self._swa_max
        prev_cmd = self._command
        self._command = cmd

        act, dyn, prof, path = self.actuator, self.dynamics, self.speed_profile, self.path
        dt, emax, length = self._dt, self._emax, path.length
        proj = self._proj
        for _ in range(self._frames):
            d0 = act.front_wheel_angle
            d1 = act.step(cmd)
            v0 = self.speed
            v1 = prof.next_speed(v0, proj.s, dt)
            dyn.step(v0, v1, d0, d1, dt)
            self.speed = v1
            self.time += dt
            proj = path.project(dyn.x, dyn.y, dyn.heading, s_hint=proj.s)
            if proj.s >= length:
                self._completed = True
                break
            e = proj.lateral_error
            if e > emax or e < -emax or proj.s < -emax:  # or behind the path's start, where the projection
                self._off_road = True                      # extends its first tangent
                break
        self._proj = proj
        self.steps += 1
        if self._trace is not None:
            self._trace.append((dyn.x, dyn.y))

        terms = self._rewards(cmd - prev_cmd)
        reward = self._reward(terms)
        terminated = self._is_terminated()
        truncated = self._is_truncated()
        self._measure()
        obs = self._observation()
        info = self._info()
        info["reward_terms"] = terms
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------------------------------
    # reward and episode end
    # ------------------------------------------------------------------------------------------
    def _rewards(self, command_change: float) -> Dict[str, float]:
        """The reward's named terms, unweighted, from the true (noise-free) errors of this step.

        ``alive`` 1; ``lateral`` l(e / e0, e_max / e0) (with ``reward_lateral_turn_scale_m`` set, e0
        here is e0 * (e_turn / e0)^r, r the window's max |curvature| over the car's max, at most 1); ``yaw`` l(yaw_error / psi0, pi / psi0);
        ``steering_rate`` min(1, (command change / (omega_max dt_policy))^2); ``lateral_peak``
        min(1, (e / e_peak)^2), each in [0, 1];
        ``offroad`` 1 on the step that leaves the road (see the class docstring).
        """
        proj = self._proj
        e0, le, psi0, ly = self._reward_scales
        if self._turn_ratio is not None:  # e0 moves towards e_turn as the turn nears the car's limit
            path = self.path
            if self._turn_kappa_path is not path:  # once per path (a redrawn road, or after configure)
                self._turn_kappa = path.max_abs_curvature_within(self._turn_window)
                self._turn_kappa_path = path
            kappa = float(np.interp(proj.s, path.s, self._turn_kappa))
            e0 = e0 * self._turn_ratio ** min(1.0, kappa / self._kmax)
            le = math.log1p((self._emax / e0) ** 2)
        en = proj.lateral_error / e0
        yn = proj.yaw_error / psi0
        rn = command_change / self._rate_ref
        pn = proj.lateral_error / self._peak_scale
        return {"alive": 1.0, "lateral": min(1.0, math.log1p(en * en) / le), "yaw": min(1.0, math.log1p(yn * yn) / ly),
                "steering_rate": min(1.0, rn * rn), "lateral_peak": min(1.0, pn * pn),
                "offroad": 1.0 if self._off_road else 0.0}

    def _reward(self, terms: Dict[str, float]) -> float:
        """The weighted sum of the terms (:attr:`reward_weights`); -``reward_offroad_penalty`` off the road."""
        if terms["offroad"]:
            return -float(self.config["reward_offroad_penalty"])
        w = self.reward_weights
        return sum(w[name] * terms[name] for name in w)

    def _is_terminated(self) -> bool:
        """The end of the path was reached, or the car left the road."""
        return self._completed or self._off_road

    def _is_truncated(self) -> bool:
        """The time limit was hit before the episode ended otherwise."""
        return (not self._is_terminated()) and self.steps >= self.time_limit_steps

    # ------------------------------------------------------------------------------------------
    def _measure(self) -> None:
        """The pose every controller sees this step, learned or classical: the true one plus the
        configured noise (``info["state"]`` and the observation both use it), and its projection."""
        x, y, h = self._noisy_pose()
        self._measured = (x, y, h)
        dyn = self.dynamics
        if (x, y, h) == (dyn.x, dyn.y, dyn.heading):
            self._measured_proj = self._proj
        else:
            self._measured_proj = self.path.project(x, y, h, s_hint=self._proj.s)

    def _observation(self) -> np.ndarray:
        dyn, proj, path, act = self.dynamics, self._measured_proj, self.path, self.actuator
        x, y, h = self._measured
        swa, kmax = self._swa_max, self._kmax
        obs = [self.speed / SPEED_SCALE_MPS, act.steering_wheel_angle / swa]
        steps = self._steer_preview_steps
        n_delay = act.n_delay
        future = act.predict(max(steps[-1], n_delay), self._command)
        obs += [future[n - 1] / swa for n in steps]
        obs += self._plant_obs
        obs += [proj.lateral_error / LATERAL_SCALE_M, proj.yaw_error / YAW_SCALE_RAD, proj.curvature / kmax,
                dyn.yaw_rate / YAW_RATE_SCALE, dyn.lateral_velocity / LATERAL_VELOCITY_SCALE]
        # the pose t1 ahead: the kinematic bicycle at constant speed on the steering the delay line fixes
        px, py, ph = x, y, h
        if n_delay:
            v, dt, inv_l, wheel = self.speed, self._dt, 1.0 / self.vehicle_params.wheelbase_m, act.wheel_angle
            for theta in future[:n_delay]:
                px += v * math.cos(ph) * dt
                py += v * math.sin(ph) * dt
                ph += v * math.tan(wheel(theta)) * inv_l * dt
            ahead = path.project(px, py, ph, s_hint=proj.s)
        else:
            ahead = proj
        obs += [ahead.lateral_error / LATERAL_SCALE_M, ahead.yaw_error / YAW_SCALE_RAD, ahead.curvature / kmax]
        c, sn = math.cos(h), math.sin(h)
        s = proj.s
        interp = path.interpolate
        for d in self._offsets:
            qx, qy, qh, qk = interp(s + d)
            dx, dy = qx - x, qy - y
            obs += [(dx * c + dy * sn) / d, (dy * c - dx * sn) / d, wrap_angle(qh - h) / math.pi, qk / kmax]
        out = np.array(obs, dtype=np.float32)
        np.clip(out, -OBS_BOUND, OBS_BOUND, out=out)
        return out

    def _noisy_pose(self) -> Tuple[float, float, float]:
        dyn = self.dynamics
        x, y, h = dyn.x, dyn.y, dyn.heading
        if self._pos_noise > 0.0 or self._head_noise > 0.0:
            if self._noise_i >= len(self._noise):
                self._noise = self.np_random.standard_normal((512, 3)).tolist()
                self._noise_i = 0
            nx, ny, nh = self._noise[self._noise_i]
            self._noise_i += 1
            x += self._pos_noise * nx
            y += self._pos_noise * ny
            h += self._head_noise * nh
        return x, y, h

    def _info(self) -> Dict[str, Any]:
        proj, act, dyn = self._proj, self.actuator, self.dynamics
        nx, ny, nh = self._measured
        state = VehicleState(nx, ny, nh, self.speed, act.front_wheel_angle, act.steering_wheel_angle, self.time)
        return {
            "lateral_error": proj.lateral_error,
            "yaw_error": proj.yaw_error,
            "s": proj.s,
            "speed": self.speed,
            "steering_wheel_angle": act.steering_wheel_angle,
            "steering_wheel_command": self._command,
            "front_wheel_angle": act.front_wheel_angle,
            "curvature": proj.curvature,
            "completed": self._completed,
            "off_road": self._off_road,
            "x": dyn.x,
            "y": dyn.y,
            "heading": dyn.heading,
            "time": self.time,
            "state": state,
            "plant": dict(self.plant),
        }

    # ------------------------------------------------------------------------------------------
    # highway-env road, vehicle and rendering
    # ------------------------------------------------------------------------------------------
    def _ensure_road(self) -> None:
        if self.road is None or self.road.network.graph["start"]["end"][0].path is not self.path:
            from highway_env.vehicle.kinematics import Vehicle

            from envs.road import make_road

            self.road = make_road(self.path, width=2.0 * self._emax, speed_limit=self._v_limit)
            v = Vehicle(self.road, np.zeros(2), 0.0, 0.0)
            v.LENGTH, v.WIDTH = 4.7, 1.9  # mid-size SUV body
            from highway_env.vehicle.graphics import VehicleGraphics

            v.color = VehicleGraphics.EGO_COLOR
            self.road.vehicles.append(v)
            self._hw_vehicle = v

    @property
    def vehicle(self):
        """A highway-env ``Vehicle`` mirroring the car (body centre between the axles), synchronised on access."""
        self._ensure_road()
        v, dyn = self._hw_vehicle, self.dynamics
        half = 0.5 * self.vehicle_params.wheelbase_m
        v.position = np.array([dyn.x + half * math.cos(dyn.heading), dyn.y + half * math.sin(dyn.heading)])
        v.heading = dyn.heading
        v.speed = self.speed
        v.action = {"steering": self.actuator.front_wheel_angle, "acceleration": 0.0}
        return v

    def render(self):
        """An RGB frame (H, W, 3) uint8 for ``"rgb_array"``; draws to a window for ``"human"``."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' to gym.make")
            return None
        if self.viewer is None:
            from envs.render import PathViewer

            self.viewer = PathViewer(self, offscreen=self.render_mode == "rgb_array")
        self.viewer.display()
        if self.render_mode == "rgb_array":
            return self.viewer.get_image()
        return None

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = None
