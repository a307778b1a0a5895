"""Lateral controllers: the paper's clothoid tracking controller, pure pursuit, Stanley and PPO.

``make_controller(name, **params)`` builds one; ``available_controllers()`` lists the names and
``ready_controllers()`` those that can be built with defaults now (``"ppo"`` needs a trained model).
"""
from agents.base import (Controller, available_controllers, make_controller, ready_controllers,
                         register_controller)

__all__ = ["Controller", "available_controllers", "make_controller", "ready_controllers", "register_controller"]
