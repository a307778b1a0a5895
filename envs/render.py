"""Rendering through highway-env's ``EnvViewer``: road, reference path, driven trace, vehicle.

The road is the highway-env ``Road`` of the env (one :class:`envs.road.PathLane`). highway-env's
own lane drawing places stripes by projecting the window corner onto each lane, which for a
long, winding path can pick a far-away part, so the road surface, its edges and the reference
centre line are drawn here from the lane's path, only where visible; the vehicle is drawn by
highway-env's ``VehicleGraphics``. Unlike highway-env's own frames (y down the image), the frame
is drawn y-up, like a plan-view plot of the track: a right turn looks like a right turn.
Headless rendering needs ``SDL_VIDEODRIVER=offscreen`` (with ``dummy`` highway-env draws black
frames).
"""
from __future__ import annotations

import numpy as np
import pygame
from highway_env.envs.common.graphics import EnvViewer
from highway_env.vehicle.graphics import VehicleGraphics

GRASS = (70, 110, 60)
ROAD = (100, 100, 100)
EDGE = (255, 255, 255)
REFERENCE = (30, 120, 255)
TRACE = (255, 80, 40)


class PathViewer(EnvViewer):
    """highway-env's viewer, drawing a :class:`envs.lane_following.LaneFollowingEnv`."""

    def __init__(self, env, offscreen: bool = True) -> None:
        c = env.config
        cfg = {
            "offscreen_rendering": offscreen,
            "screen_width": c["screen_width"],
            "screen_height": c["screen_height"],
            "scaling": c["scaling"],
            "centering_position": list(c["centering_position"]),
            "render_agent": True,
            "real_time_rendering": False,
            "simulation_frequency": c["simulation_frequency"],
        }
        super().__init__(env, config=cfg)

    def window_position(self) -> np.ndarray:
        p = self.env.vehicle.position
        return np.array([p[0], -p[1]])  # screen world: y mirrored so the frame is y-up

    def _pix(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        surf = self.sim_surface
        return np.column_stack([((x - surf.origin[0]) * surf.scaling).astype(np.int64),
                                ((-y - surf.origin[1]) * surf.scaling).astype(np.int64)])

    def display(self) -> None:
        if not self.enabled:
            return
        env = self.env
        vehicle = env.vehicle  # synchronised highway-env Vehicle, drawn mirrored (y-up frame)
        true_pos, true_heading, true_action = vehicle.position, vehicle.heading, vehicle.action
        surf = self.sim_surface
        surf.move_display_window_to(self.window_position())
        surf.fill(GRASS)
        path = env.path
        half = 0.5 * env.road.network.graph["start"]["end"][0].width
        x, y, h = np.asarray(path.x), np.asarray(path.y), np.asarray(path.heading)
        nx, ny = -np.sin(h), np.cos(h)
        left = self._pix(x + half * nx, y + half * ny)
        right = self._pix(x - half * nx, y - half * ny)
        centre = self._pix(x, y)
        w, hgt = surf.get_width(), surf.get_height()
        margin = int(surf.pix(half)) + 5
        vis = ((centre[:, 0] > -margin) & (centre[:, 0] < w + margin)
               & (centre[:, 1] > -margin) & (centre[:, 1] < hgt + margin))
        # draw visible runs of the path as short convex quads strips
        idx = np.flatnonzero(vis)
        if idx.size:
            runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
            for run in runs:
                lo, hi = max(run[0] - 1, 0), min(run[-1] + 2, len(path))
                for a in range(lo, hi - 1, 8):
                    b = min(a + 9, hi)
                    if b - a < 2:
                        continue
                    poly = np.concatenate([left[a:b], right[a:b][::-1]])
                    pygame.draw.polygon(surf, ROAD, poly.tolist())
                lw = max(1, surf.pix(0.15))
                if hi - lo >= 2:
                    pygame.draw.lines(surf, EDGE, False, left[lo:hi].tolist(), lw)
                    pygame.draw.lines(surf, EDGE, False, right[lo:hi].tolist(), lw)
                    pygame.draw.lines(surf, REFERENCE, False, centre[lo:hi].tolist(), max(1, surf.pix(0.1)))
        trace = getattr(env, "_trace", None)
        if env.config["show_trajectory"] and trace and len(trace) >= 2:
            t = np.asarray(trace)
            pygame.draw.lines(surf, TRACE, False, self._pix(t[:, 0], t[:, 1]).tolist(), max(1, surf.pix(0.1)))
        vehicle.position = np.array([true_pos[0], -true_pos[1]])
        vehicle.heading = -true_heading
        vehicle.action = {"steering": -true_action["steering"], "acceleration": 0.0}
        try:
            VehicleGraphics.display(vehicle, surf, offscreen=self.offscreen)
        finally:
            vehicle.position, vehicle.heading, vehicle.action = true_pos, true_heading, true_action
        if not self.offscreen:
            self.screen.blit(surf, (0, 0))
            pygame.display.flip()

    def handle_events(self) -> None:
        for event in pygame.event.get():
            if event.type == pygame.QUIT:
                self.env.close()
            self.sim_surface.handle_event(event)
