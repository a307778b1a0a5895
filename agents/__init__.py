"""Lateral controllers: the paper's clothoid tracking controller, pure pursuit, Stanley and PPO.

``make_controller(name, **params)`` builds one; ``available_controllers()`` lists the names and
``ready_controllers()`` those that can be built with defaults now (``"ppo"`` needs a trained model).
``rollout(env, controller, seed)`` drives one episode (the project's one episode loop).
"""
from agents.base import (Controller, available_controllers, make_controller, ready_controllers,
                         register_controller)
from agents.rollout import Episode, Step, reset_controller, rollout

__all__ = ["Controller", "Episode", "Step", "available_controllers", "make_controller", "ready_controllers",
           "register_controller", "reset_controller", "rollout"]
