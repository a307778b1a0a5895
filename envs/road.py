"""highway-env road built from a :class:`ReferencePath`: one lane backed by the path.

:class:`PathLane` is a highway-env ``AbstractLane`` whose centre line is the reference path, so
any track (named, waypoints or CSV) gets highway-env lane coordinates (``local_coordinates``,
``position``, ``heading_at``, ``on_lane``...) and can be put in a ``RoadNetwork`` and rendered.
"""
from __future__ import annotations

import math

import numpy as np
from highway_env.road.lane import AbstractLane, LineType
from highway_env.road.road import Road, RoadNetwork

from envs.path import ReferencePath


class PathLane(AbstractLane):
    """A lane whose centre line is a :class:`ReferencePath` (longitudinal = s, lateral = left-positive offset)."""

    def __init__(self, path: ReferencePath, width: float = AbstractLane.DEFAULT_WIDTH,
                 line_types=(LineType.CONTINUOUS, LineType.CONTINUOUS), speed_limit: float = 20.0) -> None:
        self.path = path
        self.length = path.length
        self.width = float(width)
        self.line_types = list(line_types)
        self.forbidden = False
        self.priority = 0
        self.speed_limit = float(speed_limit)

    def position(self, longitudinal: float, lateral: float) -> np.ndarray:
        x, y, h, _ = self.path.interpolate(float(longitudinal))
        return np.array([x - lateral * math.sin(h), y + lateral * math.cos(h)])

    def heading_at(self, longitudinal: float) -> float:
        return self.path.interpolate(float(longitudinal))[2]

    def curvature_at(self, longitudinal: float) -> float:
        return self.path.interpolate(float(longitudinal))[3]

    def width_at(self, longitudinal: float) -> float:
        return self.width

    def local_coordinates(self, position) -> tuple[float, float]:
        pr = self.path.project(float(position[0]), float(position[1]))
        return pr.s, pr.lateral_error

    def to_config(self) -> dict:
        p = self.path
        return {"class_path": f"{type(self).__module__}.{type(self).__name__}",
                "config": {"s": p.s.tolist(), "x": p.x.tolist(), "y": p.y.tolist(), "heading": p.heading.tolist(),
                           "curvature": p.curvature.tolist(), "name": p.name, "width": self.width,
                           "line_types": self.line_types, "speed_limit": self.speed_limit}}

    @classmethod
    def from_config(cls, config: dict) -> "PathLane":
        path = ReferencePath.from_arrays(config["s"], config["x"], config["y"], config["heading"],
                                         config["curvature"], name=config.get("name", ""))
        return cls(path, config.get("width", AbstractLane.DEFAULT_WIDTH),
                   config.get("line_types", (LineType.CONTINUOUS, LineType.CONTINUOUS)), config.get("speed_limit", 20.0))


def make_road(path: ReferencePath, width: float, speed_limit: float = 20.0) -> Road:
    """A highway-env ``Road`` whose network holds one :class:`PathLane` from node "start" to "end"."""
    net = RoadNetwork()
    net.add_lane("start", "end", PathLane(path, width=width, speed_limit=speed_limit))
    return Road(network=net, vehicles=[], record_history=False)
