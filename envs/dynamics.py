"""Vehicle motion models, stepped once per simulation step. The pose is always the rear axle's.

* :class:`KinematicBicycle` (default, the paper's model, Section 3.1): the rear axle moves along
  a circular arc of curvature kappa = tan(delta) / L (Eq. 2). Within a step the arc is integrated
  exactly (chord of length ``ds * sinc(dtheta/2)`` at the mid-heading), with the distance
  ``ds = (v0 + v1) / 2 * dt`` of a constant acceleration and the mean front-wheel angle of the step.
* :class:`DynamicBicycle` (``"dynamics": "dynamic"``, beyond the paper): a single-track model with
  linear tyres, mass and yaw inertia of a mid-size SUV (:class:`SUVParams`), RK4 with sub-steps
  short against the tyre time constants; below ``v_kinematic`` it falls back to the kinematic arc
  (linear tyre slip is singular at standstill). This is the slip the paper names as its
  kinematic model's limit.

Both return the rear-axle pose and expose ``yaw_rate`` and ``lateral_velocity`` (of the rear
axle, 0 for the kinematic model) for the observation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from envs.vehicle import VehicleParams


def _sinc(a: float) -> float:
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


def arc_step(x: float, y: float, heading: float, ds: float, kappa: float):
    """Exact rear-axle motion over arc length ``ds`` at constant curvature ``kappa`` (Eq. 2)."""
    dth = kappa * ds
    chord = ds * _sinc(0.5 * dth)
    mid = heading + 0.5 * dth
    return x + chord * math.cos(mid), y + chord * math.sin(mid), heading + dth


class KinematicBicycle:
    """Kinematic bicycle about the rear axle (paper, Section 3.1, Eq. 2)."""

    def __init__(self, params: VehicleParams) -> None:
        self.L = params.wheelbase_m
        self.x = self.y = self.heading = 0.0
        self.yaw_rate = 0.0
        self.lateral_velocity = 0.0

    def reset(self, x: float, y: float, heading: float) -> None:
        self.x, self.y, self.heading = float(x), float(y), float(heading)
        self.yaw_rate = 0.0
        self.lateral_velocity = 0.0

    def step(self, v0: float, v1: float, delta0: float, delta1: float, dt: float) -> None:
        """Advance by ``dt`` with speed going v0 -> v1 and front-wheel angle delta0 -> delta1."""
        ds = 0.5 * (v0 + v1) * dt
        kappa = math.tan(0.5 * (delta0 + delta1)) / self.L
        self.x, self.y, self.heading = arc_step(self.x, self.y, self.heading, ds, kappa)
        self.yaw_rate = v1 * math.tan(delta1) / self.L
        self.lateral_velocity = 0.0


@dataclass(frozen=True)
class SUVParams:
    """Mass properties and linear tyre cornering stiffnesses of a mid-size SUV (about a Wey VV6).

    Attributes:
        mass_kg: m.
        yaw_inertia_kgm2: Iz about the centre of gravity.
        cg_to_front_m: a, CG to front axle; CG to rear axle is b = L - a.
        cornering_stiffness_front: C_f per axle (N/rad).
        cornering_stiffness_rear: C_r per axle (N/rad).
        v_kinematic: below this speed (m/s) the kinematic arc is used.
    """

    mass_kg: float = 1850.0
    yaw_inertia_kgm2: float = 3300.0
    cg_to_front_m: float = 1.25
    cornering_stiffness_front: float = 110_000.0
    cornering_stiffness_rear: float = 120_000.0
    v_kinematic: float = 1.0


class DynamicBicycle:
    """Linear-tyre single-track model (states: CG position, yaw, lateral velocity vy, yaw rate r).

    Longitudinal speed vx is imposed by the speed profile. With slip angles
    alpha_f = delta - atan((vy + a r) / vx), alpha_r = -atan((vy - b r) / vx) and lateral forces
    F = C * alpha::

        m (dvy/dt + vx r) = F_f cos(delta) + F_r
        Iz dr/dt          = a F_f cos(delta) - b F_r
    """

    def __init__(self, params: VehicleParams, suv: SUVParams = SUVParams()) -> None:
        self.L = params.wheelbase_m
        self.p = suv
        self.a = suv.cg_to_front_m
        self.b = self.L - self.a
        if not 0.0 < self.a < self.L:
            raise ValueError("cg_to_front_m must lie between the axles")
        self.vy = self.r = 0.0
        self.xc = self.yc = self.psi = 0.0

    # rear-axle pose and rates
    @property
    def x(self) -> float:
        return self.xc - self.b * math.cos(self.psi)

    @property
    def y(self) -> float:
        return self.yc - self.b * math.sin(self.psi)

    @property
    def heading(self) -> float:
        return self.psi

    @property
    def yaw_rate(self) -> float:
        return self.r

    @property
    def lateral_velocity(self) -> float:
        return self.vy - self.b * self.r

    def reset(self, x: float, y: float, heading: float) -> None:
        self.psi = float(heading)
        self.xc = float(x) + self.b * math.cos(self.psi)
        self.yc = float(y) + self.b * math.sin(self.psi)
        self.vy = self.r = 0.0

    def _deriv(self, vx, delta, psi, vy, r):
        p = self.p
        af = delta - math.atan2(vy + self.a * r, vx)
        ar = -math.atan2(vy - self.b * r, vx)
        ff = p.cornering_stiffness_front * af * math.cos(delta)
        fr = p.cornering_stiffness_rear * ar
        c, s = math.cos(psi), math.sin(psi)
        return (vx * c - vy * s, vx * s + vy * c, r,
                (ff + fr) / p.mass_kg - vx * r, (self.a * ff - self.b * fr) / p.yaw_inertia_kgm2)

    def step(self, v0: float, v1: float, delta0: float, delta1: float, dt: float) -> None:
        p = self.p
        vmid = 0.5 * (v0 + v1)
        if vmid < p.v_kinematic:
            # kinematic arc about the rear axle; zero rear slip
            kappa = math.tan(0.5 * (delta0 + delta1)) / self.L
            x, y, h = arc_step(self.x, self.y, self.psi, vmid * dt, kappa)
            self.reset(x, y, h)
            self.r = v1 * math.tan(delta1) / self.L
            self.vy = self.b * self.r
            return
        # sub-steps well inside RK4's stability region for the tyre modes
        tau = min(p.mass_kg * vmid / (p.cornering_stiffness_front + p.cornering_stiffness_rear),
                  p.yaw_inertia_kgm2 * vmid / (p.cornering_stiffness_front * self.a ** 2
                                               + p.cornering_stiffness_rear * self.b ** 2))
        n = max(1, min(50, int(math.ceil(dt / (0.5 * tau)))))
        h = dt / n
        state = (self.xc, self.yc, self.psi, self.vy, self.r)
        for i in range(n):
            fa, fb = i / n, (i + 0.5) / n
            fc = (i + 1) / n
            va, vb, vc = v0 + (v1 - v0) * fa, v0 + (v1 - v0) * fb, v0 + (v1 - v0) * fc
            da, db, dc = (delta0 + (delta1 - delta0) * fa, delta0 + (delta1 - delta0) * fb,
                          delta0 + (delta1 - delta0) * fc)
            _, _, p0, y0, r0 = state
            k1 = self._deriv(va, da, p0, y0, r0)
            s2 = tuple(z + 0.5 * h * k for z, k in zip(state, k1))
            k2 = self._deriv(vb, db, s2[2], s2[3], s2[4])
            s3 = tuple(z + 0.5 * h * k for z, k in zip(state, k2))
            k3 = self._deriv(vb, db, s3[2], s3[3], s3[4])
            s4 = tuple(z + h * k for z, k in zip(state, k3))
            k4 = self._deriv(vc, dc, s4[2], s4[3], s4[4])
            state = tuple(z + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4) for z, a1, a2, a3, a4 in zip(state, k1, k2, k3, k4))
        self.xc, self.yc, self.psi, self.vy, self.r = state


def make_dynamics(kind: str, params: VehicleParams):
    """``"kinematic"`` -> :class:`KinematicBicycle`, ``"dynamic"`` -> :class:`DynamicBicycle`."""
    if kind == "kinematic":
        return KinematicBicycle(params)
    if kind == "dynamic":
        return DynamicBicycle(params)
    raise ValueError(f"dynamics must be 'kinematic' or 'dynamic', got {kind!r}")
