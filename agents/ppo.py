"""The learned controller: a stable-baselines3 PPO policy trained by ``python -m train ppo``.

It reads the env's observation (not ``state``) and returns the steering-wheel angle of the policy's
action, so the comparison drives it through the same adapter as the classical controllers::

    ctrl = make_controller("ppo")                      # agents/models/ppo_lane_following.zip
    ctrl.reset(env.unwrapped.path, env.unwrapped.vehicle_params, dt=0.01)
    action = ctrl.action(info["state"], obs)           # = steering_wheel_to_action(act(...))

Importing this module is cheap: stable-baselines3 (and torch) load when a controller is built.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np

from agents.base import Controller
from envs.vehicle import VehicleState

#: The shipped model, inside the installed package (never looked up in the working directory).
DEFAULT_MODEL_PATH = Path(__file__).resolve().parent / "models" / "ppo_lane_following.zip"
TRAIN_COMMAND = "make train"
#: Loaded models by (resolved path, mtime, size): one load per process even when the comparison
#: builds a controller per run.
_MODELS: Dict[Tuple[str, float, int], Any] = {}


def _load(path: Path):
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime, st.st_size)
    if key not in _MODELS:
        from stable_baselines3 import PPO
        try:
            _MODELS[key] = PPO.load(str(path), device="cpu")
        except Exception as exc:  # a file that is not an SB3 PPO zip
            raise ValueError(f"cannot load the PPO model {str(path)!r}: {type(exc).__name__}: {exc}") from None
    return _MODELS[key]


class PPOController(Controller):
    """Steering from a trained SB3 PPO policy (deterministic: the Gaussian policy's mean).

    Args:
        model_path: the ``.zip`` written by ``python -m train ppo --out FILE`` (relative to the
            working directory); default: the model shipped in the package (:data:`DEFAULT_MODEL_PATH`).
        deterministic: act with the policy mean (``True``) or sample from the policy.

    Raises:
        ValueError: the model file does not exist (the message names it and the command that trains
            it) or does not load.
    """

    name = "ppo"

    def __init__(self, model_path: Optional[Union[str, os.PathLike]] = None, deterministic: bool = True) -> None:
        super().__init__()
        path = Path(DEFAULT_MODEL_PATH if model_path is None else model_path).expanduser()
        if not path.is_file():
            how = (f"`{TRAIN_COMMAND}`" if path == DEFAULT_MODEL_PATH
                   else f"`python -m train ppo --out {model_path}`")
            raise ValueError(f"PPO model file {str(path)!r} not found (FileNotFoundError); train it with {how}")
        self.model_path = path
        self.deterministic = bool(deterministic)
        self.model = _load(path)
        self.observation_shape = tuple(self.model.observation_space.shape)

    @classmethod
    def from_model(cls, model, deterministic: bool = True) -> "PPOController":
        """A controller driven by an SB3 model in memory (e.g. during training), not loaded from a file."""
        self = cls.__new__(cls)
        Controller.__init__(self)
        self.model_path = None
        self.deterministic = bool(deterministic)
        self.model = model
        self.observation_shape = tuple(model.observation_space.shape)
        return self

    @classmethod
    def ready(cls) -> bool:
        """Whether ``PPOController()`` can be built now: the shipped model file exists."""
        return Path(DEFAULT_MODEL_PATH).is_file()

    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        if observation is None:
            raise ValueError("PPOController needs the env observation: call act(state, observation) with the obs "
                             "returned by env.reset / env.step")
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape != self.observation_shape:
            raise ValueError(f"observation has shape {obs.shape}, the model {str(self.model_path)!r} expects "
                             f"{self.observation_shape}: the env config differs from the training env's "
                             f"(policy_frequency, comm_delay_s and preview_offsets_m set the observation)")
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        self.last_command = self.params.action_to_steering_wheel(action)
        return self.last_command
