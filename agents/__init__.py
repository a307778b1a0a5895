"""Lateral controllers: the paper's clothoid tracking controller, pure pursuit and Stanley.

``make_controller(name, **params)`` builds one; ``available_controllers()`` lists the names.
"""
from agents.base import Controller, available_controllers, make_controller, register_controller

__all__ = ["Controller", "available_controllers", "make_controller", "register_controller"]
