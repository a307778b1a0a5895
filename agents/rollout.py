"""The one episode loop: a controller drives an env from reset to the end of the episode.

Every part of the project that drives ``lane-following-v0`` with a controller (the comparison, the
expert demonstrations, DAgger, the training checks, the controller benchmark, the tests) calls
:func:`rollout`::

    obs, info = env.reset(seed=seed)
    controller.reset(path, vehicle_params, dt=1 / policy_frequency, speed_profile=...)
    until terminated or truncated:
        action = controller.action(info["state"], obs)      # timed: the controller's cycle
        applied = perturb(action, obs) if perturb else action
        obs, reward, terminated, truncated, info = env.step(applied)
        on_step(Step(...))

What a caller needs beyond the loop comes through two hooks: ``perturb`` changes the action the
env receives (noise injection, or a learner driving while the expert labels), and ``on_step``
sees every step (records a trace, collects demonstrations, times the cycle).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional

import numpy as np

from agents.base import Controller
from envs.vehicle import VehicleState


@dataclass
class Step:
    """One control cycle of a rollout.

    Attributes:
        index: 0 for the first step.
        observation: the observation the controller saw (before the step).
        state: the :class:`VehicleState` the controller saw (``info["state"]`` before the step).
        action: the controller's action, shape (1,).
        applied: the action the env received (``action`` unless ``perturb`` changed it).
        reward: the env's reward for the step.
        terminated, truncated: as returned by ``env.step``; ``truncated`` is also True on the last
            step of a rollout cut by ``max_steps``.
        info: the env's info after the step.
        next_observation: the observation after the step.
        cycle_time_s: wall time of ``controller.action`` (s).
        cycle_cpu_s: the CPU time this thread spent in ``controller.action`` (s); on a loaded
            machine the wall time also counts the time the thread was not running.
    """

    index: int
    observation: np.ndarray
    state: VehicleState
    action: np.ndarray
    applied: np.ndarray
    reward: float
    terminated: bool
    truncated: bool
    info: Dict[str, Any]
    next_observation: np.ndarray
    cycle_time_s: float
    cycle_cpu_s: float


@dataclass
class Episode:
    """What a rollout returns: how it began, how it ended, and its totals.

    Attributes:
        reset_observation, reset_info: what ``env.reset`` returned.
        final_observation, final_info: the observation and info after the last step.
        steps: number of steps; ``total_reward``: the sum of their rewards (the return).
        terminated, truncated: how the last step ended (``truncated`` includes a ``max_steps`` cut).
        completed: the env reported reaching the end of the path.
    """

    reset_observation: np.ndarray
    reset_info: Dict[str, Any]
    final_observation: np.ndarray
    final_info: Dict[str, Any]
    steps: int
    total_reward: float
    terminated: bool
    truncated: bool

    @property
    def completed(self) -> bool:
        return bool(self.final_info.get("completed", False))


def reset_controller(controller: Controller, env) -> None:
    """Reset ``controller`` on the env's current episode: its path, vehicle, control period and speed profile."""
    base = env.unwrapped
    controller.reset(base.path, base.vehicle_params, dt=1.0 / base.config["policy_frequency"],
                     speed_profile=base.speed_profile)


def rollout(env, controller: Controller, seed: Optional[int] = None, *,
            on_step: Optional[Callable[[Step], None]] = None,
            perturb: Optional[Callable[[np.ndarray, np.ndarray], Any]] = None,
            max_steps: Optional[int] = None, options: Optional[dict] = None) -> Episode:
    """Reset ``env`` (with ``seed``) and ``controller``, then drive one episode.

    Args:
        env: a ``lane-following-v0`` env (wrapped or not).
        controller: any :class:`agents.base.Controller`; it is reset on the episode's path.
        seed: passed to ``env.reset``.
        on_step: called after every step with its :class:`Step`.
        perturb: ``perturb(action, observation) -> applied``: the action the env receives.
        max_steps: cut the episode after this many steps (the last one is marked truncated).
        options: passed to ``env.reset``.

    Returns:
        The :class:`Episode`. Leaving the road ends it (``terminated`` and not ``completed``); it is
        not an error.
    """
    if max_steps is not None and int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1 or None, got {max_steps!r}")
    obs, info = env.reset(seed=seed, options=options)
    reset_obs, reset_info = obs, info
    reset_controller(controller, env)
    total, n = 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        state = info["state"]
        c0 = time.thread_time()
        t0 = time.perf_counter()
        action = controller.action(state, obs)
        cycle = time.perf_counter() - t0
        cycle_cpu = time.thread_time() - c0
        applied = action if perturb is None else perturb(action, obs)
        next_obs, reward, terminated, truncated, info = env.step(applied)
        n += 1
        if max_steps is not None and n >= int(max_steps) and not terminated:
            truncated = True
        total += float(reward)
        if on_step is not None:
            on_step(Step(n - 1, obs, state, action, applied, float(reward), bool(terminated), bool(truncated),
                         info, next_obs, cycle, cycle_cpu))
        obs = next_obs
    return Episode(reset_obs, reset_info, obs, info, n, total, bool(terminated), bool(truncated))
