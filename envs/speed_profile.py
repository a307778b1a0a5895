"""The env's speed profile: the agent steers, the env drives the speed (as in the paper's field test).

Along the path the reference speed is

    v_ref(s) = min(v_limit, sqrt(a_lat_max / |kappa(s)|))

(comfortable lateral acceleration v^2 |kappa| <= a_lat_max), then made reachable with bounded
braking (a backward pass: v[i] <= sqrt(v[i+1]^2 + 2 a_dec ds)) and bounded acceleration from the
initial speed (a forward pass: v[i+1] <= sqrt(v[i]^2 + 2 a_acc ds)). The paper's Fig. 8 (second
row) shows the same shape: cruise at the limit, slow for the tight turns, accelerate out.

Each simulation step the vehicle's speed moves towards v_ref at its position, no faster than
the acceleration and braking limits (:meth:`SpeedProfile.next_speed`).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from envs.path import ReferencePath


class SpeedProfile:
    """Reference speed v_ref(s) on a path (m/s), sampled at the path's stations.

    Attributes:
        s, v: stations (m) and reference speeds (m/s), read-only arrays.
        v_limit, max_lateral_accel, max_accel, max_decel: the limits it respects (SI).
    """

    def __init__(self, path: ReferencePath, v_limit: float, max_lateral_accel: float, max_accel: float,
                 max_decel: float, v_initial: Optional[float] = None, v_min: float = 0.5) -> None:
        self.v_limit = float(v_limit)
        self.max_lateral_accel = float(max_lateral_accel)
        self.max_accel = float(max_accel)
        self.max_decel = float(max_decel)
        s = np.asarray(path.s)
        k = np.abs(np.asarray(path.curvature))
        with np.errstate(divide="ignore"):
            v = np.minimum(self.v_limit, np.sqrt(self.max_lateral_accel / np.maximum(k, 1e-12)))
        v = np.maximum(v, min(v_min, self.v_limit))
        ds = np.diff(s)
        for i in range(len(v) - 2, -1, -1):  # braking ahead of curves
            cap = math.sqrt(v[i + 1] ** 2 + 2.0 * self.max_decel * ds[i])
            if v[i] > cap:
                v[i] = cap
        v0 = v[0] if v_initial is None else min(float(v_initial), v[0])
        v[0] = v0
        for i in range(len(v) - 1):  # accelerating out of them (and from the start)
            cap = math.sqrt(v[i] ** 2 + 2.0 * self.max_accel * ds[i])
            if v[i + 1] > cap:
                v[i + 1] = cap
        self.s = s
        self.v = v
        self.v.setflags(write=False)
        self._sl = s.tolist()
        self._vl = v.tolist()
        self._ds = float(s[-1] / (len(s) - 1))
        self._uniform = path._uniform
        self._n = len(s)
        self._length = float(s[-1])

    @property
    def initial_speed(self) -> float:
        return float(self.v[0])

    def __call__(self, s: float) -> float:
        """v_ref at arc length ``s`` (linear between stations; held beyond the ends)."""
        if s <= 0.0:
            return self._vl[0]
        if s >= self._length:
            return self._vl[-1]
        if self._uniform:
            i = min(int(s / self._ds), self._n - 2)
        else:
            i = int(np.searchsorted(self.s, s, side="right")) - 1
        s0 = self._sl[i]
        u = (s - s0) / (self._sl[i + 1] - s0)
        return self._vl[i] + u * (self._vl[i + 1] - self._vl[i])

    def next_speed(self, v: float, s: float, dt: float) -> float:
        """Speed after ``dt`` from ``v`` at ``s``: towards v_ref just ahead, within the accel limits.

        "Just ahead" is the larger of one step's travel and one station, so a start from rest
        (v_ref = 0 at s = 0) gets going.
        """
        ahead = v * dt
        target = self(s + (ahead if ahead > self._ds else self._ds))
        lo, hi = v - self.max_decel * dt, v + self.max_accel * dt
        nv = hi if target > hi else (lo if target < lo else target)
        return nv if nv > 0.0 else 0.0

    def nominal_time(self) -> float:
        """Time to drive the whole path on the profile (s)."""
        v = np.maximum(self.v, 1e-3)
        return float(np.sum(np.diff(self.s) * 2.0 / (v[1:] + v[:-1])))
