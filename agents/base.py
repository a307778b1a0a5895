"""One interface for every lateral controller, and the adapter that drives the env with it.

A controller is reset with the reference path and the vehicle parameters, then maps the vehicle
state to a steering-wheel angle command (rad) once per control cycle::

    ctrl = make_controller("clothoid")
    episode = rollout(env, ctrl, seed=0)    # agents.rollout: the one episode loop

which resets the env, then ``ctrl.reset(path, vehicle_params, dt, speed_profile=...)``, and each
cycle calls ``ctrl.action(info["state"], obs)`` (= ``params.steering_wheel_to_action(act(...))``).
The learned controllers obey the same interface (they read ``observation``; the classical ones
read ``state``), so one loop scores all of them.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
import importlib
import math
from typing import TYPE_CHECKING, Any, Callable, Dict, Optional, Tuple, Union

import numpy as np

from envs.vehicle import VehicleParams, VehicleState

if TYPE_CHECKING:  # only for annotations: keeps ``import agents`` free of the path module
    from envs.path import ReferencePath
    from envs.speed_profile import SpeedProfile


class Controller(ABC):
    """Base class: ``reset`` once per episode, ``act`` once per control cycle."""

    #: Registry name, e.g. ``"clothoid"``.
    name: str = ""

    #: Env config keys whose values this controller supports, each with its closed range
    #: ``(lo, hi)`` in the key's unit (e.g. ``{"comm_delay_s": (0.0, 0.2)}``): a learned controller
    #: declares the range its model's observations were trained on. ``python -m eval sweep`` refuses
    #: (exit status 2, before any run) a value outside it for a run of this controller. Empty (the
    #: default): no key is limited.
    config_range: Dict[str, Tuple[float, float]] = {}

    def __init__(self) -> None:
        self.path: Optional[ReferencePath] = None
        self.params: VehicleParams = VehicleParams()
        self.dt: float = 0.01
        #: The env's planned speed along the path, when the caller passes it to :meth:`reset`.
        self.speed_profile: Optional[SpeedProfile] = None
        #: The command returned by the last :meth:`act` (rad at the steering wheel).
        self.last_command: float = 0.0
        #: The env's speed plan along the path, or None when it is not given (see :meth:`reset`).
        self.speed_profile: Optional[SpeedProfile] = None
        self._s_hint: Optional[float] = None

    def reset(self, path: Optional[ReferencePath], params: VehicleParams, dt: float = 0.01, *,
              speed_profile: Optional[SpeedProfile] = None) -> None:
        """Start an episode on ``path`` with vehicle ``params``; ``dt`` is the control period (s).

        A ``path`` of ``None`` (or one with fewer than two points) makes every controller hold its
        previous command (the paper's Algorithm 1, first step).

        ``speed_profile`` is the env's planned speed along the path (``env.unwrapped.speed_profile``,
        an :class:`envs.speed_profile.SpeedProfile`: ``profile(s)`` is v_ref in m/s at arc length
        ``s`` in m, ``profile.next_speed(v, s, dt)`` the env's speed update). It is stored as
        ``self.speed_profile``; ``None`` (the default) means the controller is not told the speed
        plan and must work from the measured speed alone. Only controllers that predict the speed
        ahead read it (``"mpc"``).
        """
        if dt <= 0:
            raise ValueError(f"control period dt must be > 0, got {dt!r}")
        self.path = path
        self.params = params
        self.dt = float(dt)
        self.speed_profile = speed_profile
        self.last_command = 0.0
        self._s_hint = None

    def has_path(self) -> bool:
        """Whether a usable reference path (two points or more) is set."""
        return self.path is not None and len(self.path.s) >= 2

    def project(self, x: float, y: float, heading: float):
        """Project a pose on the path, searching near the last projection (``ReferencePath.project``)."""
        proj = self.path.project(x, y, heading, s_hint=self._s_hint)
        self._s_hint = proj.s
        return proj

    @abstractmethod
    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        """The steering-wheel angle command (rad) for this cycle."""

    def action(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> np.ndarray:
        """The env action for this cycle: :meth:`act` through ``VehicleParams.steering_wheel_to_action``.

        Raises:
            ValueError: a state with a non-finite field (named), for every controller alike.
        """
        check_state(state)
        return self.params.steering_wheel_to_action(self.act(state, observation))


def recovery_curvature(path: "ReferencePath", x: float, y: float, heading: float, s_target: float,
                       max_curvature: float) -> float:
    """The curvature (1/m) of the arc from the pose (x, y, heading) through the path point at arc
    length ``s_target``: kappa = 2 sin(alpha) / d (the pure-pursuit geometry of paper Eq. 16, alpha
    the target's bearing from the heading, d its distance), within +-``max_curvature``.

    The recovery of the controllers that lose their model far off the path (the clothoid
    controller when no G2 candidate is valid, the MPC beyond its linearisation): steering on it
    brings the car back from any offset or heading.
    """
    tx, ty, _, _ = path.interpolate(s_target)
    alpha = math.atan2(ty - y, tx - x) - heading
    kappa = 2.0 * math.sin(alpha) / max(math.hypot(tx - x, ty - y), 1e-6)
    return min(max_curvature, max(-max_curvature, kappa))


_STATE_FIELDS = ("x", "y", "heading", "speed", "front_wheel_angle", "steering_wheel_angle")


def check_state(state: VehicleState) -> None:
    """``ValueError`` naming the first field of ``state`` that is not a finite number."""
    for name in _STATE_FIELDS:
        v = getattr(state, name)
        try:
            ok = math.isfinite(v)
        except TypeError:
            ok = False
        if not ok:
            raise ValueError(f"VehicleState.{name} must be finite, got {v!r}")


#: name -> factory, or "module:attribute" of one (imported on first use, so that importing
#: ``agents`` stays cheap and a controller's dependencies load only when it is made).
_REGISTRY: Dict[str, Union[str, Callable[..., Controller]]] = {
    "clothoid": "agents.clothoid_tracking:ClothoidTrackingController",
    "pure-pursuit": "agents.pure_pursuit:PurePursuitController",
    "stanley": "agents.stanley:StanleyController",
    "mpc": "agents.mpc:MPCController",
    "ppo": "agents.learned:PPOController",
    "bc": "agents.learned:BCController",
    "bc-ppo": "agents.learned:BCPPOController",
    "residual-ppo": "agents.learned:ResidualPPOController",
    "sb3": "agents.learned:SB3ZipController",
}


def register_controller(name: str, factory: Union[str, Callable[..., Controller]]) -> None:
    """Make ``factory`` (a callable, or ``"module:attribute"``) available as ``make_controller(name)``."""
    _REGISTRY[name] = factory


def available_controllers() -> list[str]:
    """Names accepted by :func:`make_controller`, in registration order."""
    return list(_REGISTRY)


def _factory(name: str) -> Callable[..., Controller]:
    """The factory registered as ``name``, imported on first use (``KeyError`` if unknown)."""
    factory = _REGISTRY[name]
    if isinstance(factory, str):
        module, attr = factory.split(":")
        factory = getattr(importlib.import_module(module), attr)
        _REGISTRY[name] = factory
    return factory


def controller_factory(name: str) -> Callable[..., Controller]:
    """The factory (usually the class) registered as ``name``; ``ValueError`` listing the known names."""
    try:
        return _factory(name)
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known controllers: {', '.join(available_controllers())}") from None


def ready_controllers() -> list[str]:
    """The names whose factories can be built with default arguments right now, in registration order.

    A factory may have a ``ready()`` (class)method saying so (``"ppo"`` is ready only when its default
    model file exists); one without is always ready. Importing a factory's module must stay cheap.
    """
    names = []
    for name in list(_REGISTRY):
        ready = getattr(_factory(name), "ready", None)
        if ready is None or ready():
            names.append(name)
    return names


def make_controller(name: str, **kwargs: Any) -> Controller:
    """Build a controller by name with keyword parameters.

    Raises:
        ValueError: for an unknown name (the message lists the known ones) or an unknown parameter.
    """
    try:
        factory = _factory(name)
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known controllers: {', '.join(available_controllers())}") from None
    try:
        return factory(**kwargs)
    except TypeError as exc:
        raise ValueError(f"bad parameters for controller {name!r}: {exc}") from None
