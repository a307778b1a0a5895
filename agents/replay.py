"""Open-loop replay: send a fixed sequence of steering-wheel commands, one per control cycle.

The offline optimal-control bound (:mod:`eval.bound`) computes such a sequence; replaying it through
the env with this controller is how the bound is measured. It ignores the state: command ``i`` is
sent at cycle ``i`` (counted from :meth:`reset`); after the last one it holds the last command.

It is not in the controller registry (it has no sensible default sequence); build it directly, or
register it for a run with ``agents.base.register_controller("replay", ReplayController)``.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from agents.base import Controller
from envs.path import ReferencePath
from envs.vehicle import VehicleParams, VehicleState


class ReplayController(Controller):
    """Sends ``commands[i]`` (rad at the steering wheel) at control cycle ``i``.

    Args:
        commands: shape (M,), M >= 1, finite, rad at the steering wheel.

    Raises:
        ValueError: an empty, non-1-D or non-finite sequence.
    """

    name = "replay"

    def __init__(self, commands: Sequence[float]) -> None:
        super().__init__()
        u = np.asarray(commands, dtype=np.float64)
        if u.ndim != 1 or u.size == 0:
            raise ValueError(f"replay commands must be a non-empty 1-D sequence, got shape {u.shape}")
        if not np.all(np.isfinite(u)):
            raise ValueError("replay commands contain NaN or inf")
        self.commands = u.copy()
        self.commands.setflags(write=False)
        self._list = self.commands.tolist()
        self._i = 0

    def reset(self, path: Optional[ReferencePath], params: VehicleParams, dt: float = 0.01, *,
              speed_profile=None) -> None:
        super().reset(path, params, dt, speed_profile=speed_profile)
        self._i = 0

    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        i = self._i
        self._i += 1
        command = self._list[i] if i < len(self._list) else self._list[-1]
        self.last_command = command
        return command
