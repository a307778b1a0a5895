"""The physical limit: the best lateral tracking any controller could reach in this plant.

``python -m eval bound --track T ... --speeds KPH ... [--objective rms|max] [--set key=value ...]``

An offline optimal-control problem over the whole track, at the env's own simulation rate, with
full knowledge of the road and of the env's speed behaviour, solved with CasADi and IPOPT, and then
**replayed** through the real env (``gym.make("envs:lane-following-v0")``) and measured with
:mod:`eval.metrics`. The replay's figures are the bound; the replay must agree with the optimizer's
own prediction to :data:`AGREEMENT_TOL_M` (1 mm) of lateral error at every sample, or the result is
an error, not a bound.

The plant, step k -> k+1 (dt = 1 / simulation_frequency), exactly as the env steps it
----------------------------------------------------------------------------------------
Sought: the steering-wheel commands u_j (rad), one per simulation step
(``policy_frequency == simulation_frequency`` is required).

1. Action clip: |u_j| <= K delta_max (the action's full scale; ``VehicleParams.max_steering_wheel_angle_rad``).
2. Delay line (:mod:`envs.actuator`): the servo target of step k is r_k = u_{k-D}, D = comm_delay_s / dt;
   r_k = 0 for k < D (the line is filled with the reset angle 0).
3. Servo: d theta/dt = clip((r - theta)/tau, -omega, omega), solved exactly over the step
   (:func:`envs.actuator.servo_step`). With e = r_k - theta_k, knee c = tau omega, a = exp(-dt/tau)::

       theta_{k+1} = theta_k + g(e),
       g(e) = e (1 - a)                                        |e| <= c            (lag only)
            = sgn(e) (|e| - c exp(-(dt - (|e| - c)/omega)/tau)) c < |e| <= c + omega dt
            = sgn(e) omega dt                                  |e| > c + omega dt  (rate-saturated)

   g is odd, monotone and C1 (its slope is 1 - a at the first knee and 0 at the second), so it is
   written piecewise, exactly (``casadi.if_else``), rather than smoothed. (tau = 0: g = clip(e, +-omega dt).)
   The front-wheel angle is delta = theta / K; the wheel clip at delta_max never binds because the
   command clip (1) keeps |theta| <= K delta_max.
4. Speeds: v_k is taken from the replay (see below), ds_k = (v_k + v_{k+1}) / 2 dt.
5. Kinematic bicycle about the rear axle (:mod:`envs.dynamics`, Eq. 2 of the paper), an exact arc
   per step at the curvature of the mean front-wheel angle::

       kappa_k = tan((delta_k + delta_{k+1}) / 2) / L,   dphi = kappa_k ds_k,
       x_{k+1} = x_k + ds_k sinc(dphi/2) cos(h_k + dphi/2),
       y_{k+1} = y_k + ds_k sinc(dphi/2) sin(h_k + dphi/2),   h_{k+1} = h_k + dphi.

   sinc is its Taylor polynomial to a^10 (exact to rounding for |a| <= 0.3; checked).
6. Lateral error as the env measures it (``ReferencePath.project``): to the env's own path, at the
   foot point s_k of the reference trajectory, with the path point P, the env's (interpolated)
   heading phi and curvature kappa_r there, n and t its normal and tangent::

       lat_k = n . (p_k - P(s_k)),  along_k = t . (p_k - P(s_k)),  e_k = lat_k - kappa_r along_k^2 / 2,

   the second-order distance to the path for a small along-track slip. At convergence (below) the
   foot points are the replay's own, along_k ~ 0, and e_k is the env's figure.

Objectives (samples k = 0..N, the reset sample included, as the metrics count them)
------------------------------------------------------------------------------------
* ``rms``: min 1/(N+1) sum_k (e_k / E)^2 + rho 1/M sum_j ((u_{j+1} - u_j) / (omega dt))^2,
  E = 1 cm, rho = :data:`RATE_REGULARIZATION` (a tiny steering-rate term: it fixes the commands
  whose effect is nil or flat, e.g. the last D, and keeps the Hessian regular).
* ``max``: the epigraph form min t + eps (rms term) + rho (rate term) s.t. -t <= e_k / E <= t,
  eps = :data:`MAX_OBJECTIVE_RMS_WEIGHT`. Started from the ``rms`` solution.

The variables are the servo errors eps_k = r_k - theta_k of the steps a command reaches
(k = D..N-1, so u_{k-D} = theta_k + eps_k; the last D commands cannot reach the wheels before the
end and are held), bounded by |eps_k| <= c + omega dt: beyond the second knee g is flat, so the
bound loses nothing and leaves IPOPT no flat directions; the command clip (1) is a linear
constraint on theta_k + eps_k. The states are variables too (multiple shooting), as deviations
from the reference trajectory in centimetres and centiradians, so IPOPT sees O(1) numbers and a
banded Jacobian. One step is a small CasADi function mapped over the N steps.

Why rounds: the speed and the foot points depend on the line driven
--------------------------------------------------------------------
The env sets each step's speed from the car's own projected position on the speed profile, and
the lateral error is measured at the foot point of the car's own position. Round 0 takes both from
a drive exactly on the path (:func:`on_path_reference`; a closed-loop controller's run can be
asked for instead), solves, replays the solution in the env, and the next round solves again with
the replay's speeds and foot points (IPOPT warm-started from the last round), until the replay and
the optimizer agree (:data:`CONVERGED_TOL_M`) with the same number of steps. Then the replay
reproduces the optimizer to well under 1 mm.

Results are cached in ``eval/bounds/`` (committed), one JSON file per (track geometry, speed, full
env config, objective, :data:`SOLVER_VERSION`), keyed by a content hash (:func:`bound_key`), so the
comparison reads them without solving and without casadi (:func:`lookup_bound`).

Errors: a bad argument is a ``ValueError`` (the CLI exits 2 before solving anything); a solver
failure, a replay that leaves the road or does not match, is a :class:`BoundError` (exit 1) and is
never written as a bound.
"""
from __future__ import annotations

import argparse
import base64
import hashlib
import json
import math
import os
import re
import sys
import time
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np

from envs.schema import Key
from eval import io, metrics

#: Bump when the formulation changes: cached bounds of another version are not used.
SOLVER_VERSION = "1"
OBJECTIVES: Tuple[str, ...] = ("rms", "max")
#: The committed cache of solved bounds.
BOUNDS_DIR = Path(__file__).resolve().parent / "bounds"

#: The replay must reproduce the optimizer's lateral error to this, at every sample (m).
AGREEMENT_TOL_M = 1e-3
#: Rounds stop once the replay reproduces the optimizer to this (m) with the same step count.
CONVERGED_TOL_M = 5e-5
#: Scale of the lateral error in the objective (m).
ERROR_SCALE_M = 0.01
#: Scale of the state deviations the NLP works in (m and rad).
STATE_SCALE = 0.01
#: Weight of the steering-rate regularization (rate in units of omega_max per step).
RATE_REGULARIZATION = 1e-5
#: Weight of the mean-square term beside the peak in the ``max`` objective.
MAX_OBJECTIVE_RMS_WEIGHT = 1e-2
#: Largest half-turn per step a / 2 the sinc polynomial is trusted for (rad).
SINC_MAX_ARG = 0.3
#: Config keys a bound cannot model (with what it needs).
_UNSUPPORTED = {"dynamics": "kinematic",
                # a plant drawn per episode is not one plant; its draws also move the redrawn road
                "randomize": None}
#: The solver's limits, with their bounds: solve-replay rounds, IPOPT iterations and IPOPT CPU seconds
#: per round, so that no setting makes a bound take unbounded time (at most 50 rounds of an hour each).
SOLVER_LIMITS: Dict[str, Key] = {k.name: k for k in (
    Key("max_rounds", 6, "solve-replay rounds at most", "int", 1, 50),
    Key("max_iter", 300, "IPOPT iterations per round", "int", 1, 100_000),
    Key("max_cpu_time_s", 120.0, "IPOPT CPU time per round (s)", "float", 1e-3, 3600.0),
)}


def check_solver_limits(max_rounds: int, max_iter: int, max_cpu_time_s: float,
                        names: Sequence[str] = tuple(SOLVER_LIMITS)) -> None:
    """``ValueError`` naming (by ``names``, e.g. the command line's flags) the limit that is not a
    number within :data:`SOLVER_LIMITS` (a bool, NaN, a non-integer count or a huge one included)."""
    for key, name, value in zip(SOLVER_LIMITS.values(), names, (max_rounds, max_iter, max_cpu_time_s)):
        replace(key, label=name).check(value)


class BoundError(RuntimeError):
    """The bound could not be computed (solver failure, replay off the road or not matching)."""


# --------------------------------------------------------------------------------------------------
# The plant and the replays
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Plant:
    """The constants of the env's plant (SI, rad at the steering wheel).

    Attributes:
        dt: simulation step (s); n_delay: D, the delay in steps; tau: servo lag (s);
        rate: omega_max (rad/s); ratio: K; wheelbase: L (m); max_command: K delta_max (rad).
    """

    dt: float
    n_delay: int
    tau: float
    rate: float
    ratio: float
    wheelbase: float
    max_command: float

    @classmethod
    def from_env(cls, base: Any) -> "Plant":
        from envs.actuator import delay_steps
        p = base.vehicle_params
        dt = 1.0 / float(base.config["simulation_frequency"])
        return cls(dt, delay_steps(p.comm_delay_s, dt), float(p.steer_time_constant_s),
                   float(p.max_steering_wheel_rate), float(p.steering_ratio), float(p.wheelbase_m),
                   float(p.max_steering_wheel_angle_rad))


@dataclass
class Trajectory:
    """One drive of the env, sampled at reset and after every step (arrays of shape (N+1,)).

    ``command[k]`` is the command sent at step k (shape (N,)); ``figures`` the
    :func:`eval.metrics.trace_metrics` of the drive; ``completed`` whether it reached the end.
    """

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    theta: np.ndarray
    speed: np.ndarray
    s: np.ndarray
    lateral_error: np.ndarray
    yaw_error: np.ndarray
    command: np.ndarray
    figures: Dict[str, float]
    completed: bool

    @property
    def n_steps(self) -> int:
        return int(self.x.size - 1)


def make_env(config: Mapping[str, Any]):
    """The real env for ``config`` (``gym.make``)."""
    import gymnasium as gym

    import envs
    return gym.make(envs.ENV_ID, config=dict(config))


_DRIVE_COLUMNS = ("x", "y", "heading", "steering_wheel_angle", "speed", "s", "lateral_error", "yaw_error",
                  "steering_wheel_command", "time")


def drive(config: Mapping[str, Any], controller: Any, seed: int = 0) -> Tuple[Trajectory, Any]:
    """Drive one episode of the env with ``controller`` (an ``agents.base.Controller``), through
    :func:`agents.rollout` as every run is driven.

    Returns the trajectory and the env's path (``env.unwrapped.path``). The figures are
    :func:`eval.metrics.trace_metrics` over the samples, as the comparison scores a run.
    """
    from agents import rollout

    env = make_env(config)
    try:
        infos: List[Mapping[str, Any]] = []
        episode = rollout(env, controller, seed=int(seed), on_step=lambda step: infos.append(step.info))
        infos.insert(0, episode.reset_info)
        path = env.unwrapped.path
    finally:
        env.close()
    a = {k: np.array([float(i[k]) for i in infos], dtype=float) for k in _DRIVE_COLUMNS}
    sent = a["steering_wheel_command"][1:]
    nan = np.full(a["time"].shape, np.nan)
    figures = metrics.trace_metrics({**a, "reward": nan, "cycle_time_s": nan})
    info = infos[-1]
    traj = Trajectory(a["x"], a["y"], a["heading"], a["steering_wheel_angle"], a["speed"], a["s"],
                      a["lateral_error"], a["yaw_error"], np.asarray(sent), figures, bool(info["completed"]))
    return traj, path


def on_path_reference(base: Any, info: Mapping[str, Any]) -> Trajectory:
    """A reference that drives exactly on the path, for round 0 (``base``: the env after reset,
    ``info`` its reset info: the start pose, which need not be on the path, is kept).

    Its speeds are the env's for a car on the path (``SpeedProfile.next_speed`` at the arc length
    driven), its pose the path's, its steering the path's feed-forward K atan(L kappa(s)) (Eq. 2
    inverted) and its commands that feed-forward D steps early. It is not a drive of the plant (it
    follows curvature steps the servo cannot), only the point the first round linearizes about.
    """
    prof, path, p = base.speed_profile, base.path, base.vehicle_params
    dt = 1.0 / float(base.config["simulation_frequency"])
    s, v = [max(0.0, float(info["s"]))], [float(info["speed"])]
    limit = 10 * max(1, int(base.time_limit_steps))
    while s[-1] < path.length and len(s) <= limit:
        v1 = prof.next_speed(v[-1], s[-1], dt)
        s.append(s[-1] + 0.5 * (v[-1] + v1) * dt)
        v.append(v1)
    sa, va = np.asarray(s), np.asarray(v)
    x, y, h, k = path.interpolate(sa)
    x[0], y[0], h[0] = float(info["x"]), float(info["y"]), float(info["heading"])
    theta = p.steering_ratio * np.asarray(p.curvature_to_front_wheel_angle(k), dtype=float)
    theta[0] = 0.0
    from envs.actuator import delay_steps
    n_delay = delay_steps(p.comm_delay_s, dt)
    command = np.r_[theta[n_delay:-1], np.full(min(n_delay, theta.size - 1), theta[-1])][:theta.size - 1]
    zeros = np.zeros_like(sa)
    return Trajectory(x, y, h, theta, va, sa, zeros, zeros, command, {}, True)


def replay(config: Mapping[str, Any], commands: Sequence[float], seed: int = 0) -> Trajectory:
    """Replay a command sequence through the real env (:class:`agents.replay.ReplayController`)."""
    from agents.replay import ReplayController
    return drive(config, ReplayController(commands), seed)[0]


# --------------------------------------------------------------------------------------------------
# The optimal-control problem (one round)
# --------------------------------------------------------------------------------------------------
@dataclass
class OcpSolution:
    """One IPOPT solve: the commands (shape (N,)), the predicted lateral error (N+1,), the status."""

    commands: np.ndarray
    lateral_error: np.ndarray
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    objective: float
    lam_x: Optional[np.ndarray] = None
    lam_g: Optional[np.ndarray] = None


def _servo_increment(err, plant: Plant):
    """g(e) of step 3 of the module docstring, for a CasADi expression ``err`` (elementwise)."""
    import casadi as ca
    dt, tau, rate = plant.dt, plant.tau, plant.rate
    if tau <= 0.0:
        return ca.fmin(ca.fmax(err, -rate * dt), rate * dt)
    knee = tau * rate
    a = math.exp(-dt / tau)
    mag = ca.fabs(err)
    m = ca.fmin(ca.fmax(mag, knee), knee + rate * dt)
    t_left = dt - (m - knee) / rate
    middle = ca.sign(err) * (m - knee * ca.exp(-t_left / tau))
    return ca.if_else(mag <= knee, err * (1.0 - a),
                      ca.if_else(mag <= knee + rate * dt, middle, ca.sign(err) * rate * dt))


def _sinc(a):
    """sin(a)/a as its Taylor polynomial to a^10 (no 0/0 at a = 0)."""
    a2 = a * a
    return 1.0 + a2 * (-1.0 / 6 + a2 * (1.0 / 120 + a2 * (-1.0 / 5040 + a2 * (1.0 / 362880 - a2 / 39916800))))


def _step_functions(plant: Plant):
    """The per-step CasADi functions of the NLP (scalar SX, mapped over the steps by :func:`_build_nlp`).

    ``step(z0, z1, err, prm) -> 4 residuals``: z = (xi, eta, zeta, theta), the pose deviations from
    the reference in units of :data:`STATE_SCALE` and the steering-wheel angle (rad); err = r - theta;
    prm = (dX, dY, dH, ds, H): the reference's displacement over the step, the step's distance and
    the reference heading at its start. ``lateral(z, q) -> e``: q = (ox, oy, cos phi, sin phi, kappa_r),
    the reference's offset from its foot point and the path's heading and curvature there.
    """
    import casadi as ca
    S = STATE_SCALE
    z0, z1 = ca.SX.sym("z0", 4), ca.SX.sym("z1", 4)
    err, prm = ca.SX.sym("err"), ca.SX.sym("prm", 5)
    d_x, d_y, d_h, ds, h_ref = (prm[i] for i in range(5))
    r_servo = z1[3] - (z0[3] + _servo_increment(err, plant))                  # step 3
    kappa = ca.tan(0.5 * (z0[3] + z1[3]) / plant.ratio) / plant.wheelbase      # step 5
    dphi = kappa * ds
    chord = ds * _sinc(0.5 * dphi)
    mid = h_ref + S * z0[2] + 0.5 * dphi
    r_x = (d_x - chord * ca.cos(mid)) / S + z1[0] - z0[0]
    r_y = (d_y - chord * ca.sin(mid)) / S + z1[1] - z0[1]
    r_h = (d_h - dphi) / S + z1[2] - z0[2]
    step = ca.Function("step", [z0, z1, err, prm], [ca.vertcat(r_servo, r_x, r_y, r_h)])
    z, q = ca.SX.sym("z", 4), ca.SX.sym("q", 5)
    ex, ey = q[0] + S * z[0], q[1] + S * z[1]                                   # step 6
    lat = -ex * q[3] + ey * q[2]
    along = ex * q[2] + ey * q[3]
    lateral = ca.Function("lateral", [z, q], [lat - 0.5 * q[4] * along * along])
    return step, lateral


def _build_nlp(plant: Plant, n_steps: int, objective: str, max_iter: int, max_cpu_time_s: float,
               print_level: int = 0, warm: bool = False):
    """The IPOPT solver of the NLP for ``n_steps`` steps; the reference enters as parameters, so one
    solver serves every round with the same step count. Returns (solver, n_commands, e_u function)."""
    import casadi as ca
    N, D = n_steps, plant.n_delay
    M = N - D
    step, lateral = _step_functions(plant)
    w = ca.MX.sym("w", 4 * N + M + (1 if objective == "max" else 0))
    p = ca.MX.sym("p", 4 + 5 * N + 5 * (N + 1))
    z_start = p[:4]
    prm = ca.reshape(p[4:4 + 5 * N], 5, N)
    q = ca.reshape(p[4 + 5 * N:], 5, N + 1)
    Z = ca.horzcat(z_start, ca.reshape(w[:4 * N], N, 4).T)     # (4, N+1): the states k = 0..N
    eps = w[4 * N:4 * N + M]
    theta0 = Z[3, :-1]                                          # theta_k, k = 0..N-1
    err = ca.horzcat(-theta0[:D], eps.T)                        # r_k - theta_k; r_k = 0 for k < D
    u = theta0[D:].T + eps                                      # the commands u_0..u_{M-1}
    residuals = step.map(N)(Z[:, :-1], Z[:, 1:], err, prm)
    e = lateral.map(N + 1)(Z, q).T                              # (N+1, 1)
    rms_term = ca.sumsqr(e / ERROR_SCALE_M) / (N + 1)
    rate_term = ca.sumsqr((u[1:] - u[:-1]) / (plant.rate * plant.dt)) / M
    g = [ca.vec(residuals), u]
    if objective == "rms":
        f = rms_term + RATE_REGULARIZATION * rate_term
    else:
        t = w[-1]
        f = t + MAX_OBJECTIVE_RMS_WEIGHT * rms_term + RATE_REGULARIZATION * rate_term
        g += [e / ERROR_SCALE_M - t, -e / ERROR_SCALE_M - t]
    opts = {"print_time": False,
            "ipopt": {"print_level": int(print_level), "sb": "yes", "max_iter": int(max_iter),
                      "max_cpu_time": float(max_cpu_time_s), "tol": 1e-9, "acceptable_tol": 1e-7,
                      "linear_solver": "mumps", "mu_strategy": "adaptive"}}
    if warm:  # a later round: start from the last round's primal-dual solution
        opts["ipopt"].update({"warm_start_init_point": "yes", "mu_init": 1e-6, "warm_start_bound_push": 1e-8,
                              "warm_start_mult_bound_push": 1e-8, "warm_start_slack_bound_push": 1e-8})
    solver = ca.nlpsol("bound", "ipopt", {"x": w, "p": p, "f": f, "g": ca.vertcat(*g)}, opts)
    return solver, M, ca.Function("e_u", [w, p], [e, u])


def _resize_blocks(vec: np.ndarray, old: Sequence[int], new: Sequence[int]) -> np.ndarray:
    """Cut or pad (with the block's last value) each consecutive block of ``vec`` from ``old`` to ``new``
    lengths: the last round's multipliers for a round whose step count moved by a few steps."""
    out, i = [], 0
    for n_old, n_new in zip(old, new):
        blk = vec[i:i + n_old]
        i += n_old
        out.append(blk[:n_new] if n_new <= n_old else np.r_[blk, np.full(n_new - n_old, blk[-1])])
    return np.concatenate(out)


def solve_ocp(plant: Plant, path: Any, ref: Trajectory, objective: str, init_commands: np.ndarray,
              max_iter: int = 300, max_cpu_time_s: float = 120.0, print_level: int = 0,
              warm: Optional[OcpSolution] = None, _cache: Optional[Dict[Any, Any]] = None) -> OcpSolution:
    """Solve the NLP of the module docstring about the reference drive ``ref`` (its speeds, foot points
    and, as the initial guess, its states), starting the commands from ``init_commands`` (shape (N,)).
    ``warm``: the last round's solution; with the same step count its multipliers warm-start IPOPT.
    ``_cache`` (a dict) keeps built solvers for later rounds with the same step count."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    N, D = ref.n_steps, plant.n_delay
    M = N - D
    if M < 2:
        raise BoundError(f"the track is too short: {N} steps, not more than the {D}-step delay")
    dt = plant.dt
    ds = 0.5 * (ref.speed[:-1] + ref.speed[1:]) * dt
    kappa_bound = math.tan(plant.max_command / plant.ratio) / plant.wheelbase
    if 0.5 * kappa_bound * float(np.max(np.abs(ds))) > SINC_MAX_ARG:
        raise BoundError("a step turns too far for the arc polynomial: lower speed or simulation step")
    use_warm = warm is not None and warm.lam_x is not None and abs(warm.commands.size - N) <= 50
    key = (plant, N, objective, max_iter, max_cpu_time_s, print_level, use_warm)
    cache = {} if _cache is None else _cache
    if key not in cache:
        for k in [k for k in cache if k[1] != N]:
            del cache[k]
        cache[key] = _build_nlp(plant, N, objective, max_iter, max_cpu_time_s, print_level, use_warm)
    solver, M, e_u = cache[key]

    px, py, ph, pk = path.interpolate(np.asarray(ref.s, dtype=float))
    prm = np.vstack([np.diff(ref.x), np.diff(ref.y), np.diff(ref.heading), ds, ref.heading[:-1]])
    q = np.vstack([ref.x - px, ref.y - py, np.cos(ph), np.sin(ph), pk])
    p = np.r_[0.0, 0.0, 0.0, ref.theta[0], prm.T.reshape(-1), q.T.reshape(-1)]
    # |eps| beyond the second knee moves the servo no further (g is flat there): excluding it loses
    # nothing and leaves IPOPT no flat directions. The command clip is a linear constraint on u.
    eps_max = plant.tau * plant.rate + plant.rate * dt
    u_init = np.clip(np.asarray(init_commands[:M], dtype=float), -plant.max_command, plant.max_command)
    z_init = np.r_[np.zeros(3 * N), ref.theta[1:]]
    w0 = np.r_[z_init, np.clip(u_init - ref.theta[D:N], -eps_max, eps_max)]
    lbw = np.r_[np.full(4 * N, -np.inf), np.full(M, -eps_max)]
    ubw = np.r_[np.full(4 * N, np.inf), np.full(M, eps_max)]
    lbg = np.r_[np.zeros(4 * N), np.full(M, -plant.max_command)]
    ubg = np.r_[np.zeros(4 * N), np.full(M, plant.max_command)]
    if objective == "max":
        w0 = np.r_[w0, float(np.max(np.abs(ref.lateral_error))) / ERROR_SCALE_M]
        lbw, ubw = np.r_[lbw, 0.0], np.r_[ubw, np.inf]
        lbg = np.r_[lbg, np.full(2 * (N + 1), -np.inf)]
        ubg = np.r_[ubg, np.zeros(2 * (N + 1))]
    t0 = time.perf_counter()
    extra = {}
    if use_warm:
        n_old = warm.commands.size
        t_blk = [1] if objective == "max" else []
        extra = {"lam_x0": _resize_blocks(warm.lam_x, [n_old] * 4 + [n_old - D] + t_blk, [N] * 4 + [M] + t_blk),
                 "lam_g0": _resize_blocks(warm.lam_g, [4 * n_old, n_old - D] + [n_old + 1] * (2 * len(t_blk)),
                                          [4 * N, M] + [N + 1] * (2 * len(t_blk)))}
    out = solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg, **extra)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    wopt = np.asarray(out["x"]).reshape(-1)
    e_opt, u_opt = (np.asarray(v).reshape(-1) for v in e_u(wopt, p))
    commands = np.r_[u_opt, np.full(D, u_opt[-1])]
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) and status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    return OcpSolution(commands, e_opt, status, success, int(stats.get("iter_count", -1)), wall,
                       float(out["f"]), np.asarray(out["lam_x"]).reshape(-1), np.asarray(out["lam_g"]).reshape(-1))


# --------------------------------------------------------------------------------------------------
# Rounds: solve, replay, re-solve with the replay's speeds and foot points
# --------------------------------------------------------------------------------------------------
@dataclass
class BoundResult:
    """A computed bound: the replay's figures and how it was obtained (see :meth:`to_dict`)."""

    key: str
    track_label: str
    speed_kph: float
    objective: str
    seed: int
    env_config: Dict[str, Any]
    figures: Dict[str, float]
    optimizer_figures: Dict[str, float]
    agreement_m: float
    rounds: List[Dict[str, Any]]
    commands: np.ndarray
    solve_time_s: float
    wall_time_s: float
    steps: int
    completed: bool
    track_fingerprint: str
    max_command_rad: float = math.nan
    extra: Dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> Dict[str, Any]:
        """The cache's JSON. The commands are stored as what the env applied: the float32 actions
        (command / max_command_rad), zlib-compressed and base64-encoded (:func:`bound_commands`)."""
        return {"key": self.key, "solver_version": SOLVER_VERSION, "track": self.track_label,
                "track_fingerprint": self.track_fingerprint, "speed_kph": self.speed_kph,
                "objective": self.objective, "seed": self.seed, "env_config": self.env_config,
                "figures": self.figures, "optimizer_figures": self.optimizer_figures,
                "agreement_m": self.agreement_m, "steps": self.steps, "completed": self.completed,
                "solve_time_s": self.solve_time_s, "wall_time_s": self.wall_time_s, "rounds": self.rounds,
                **self.extra,
                "max_command_rad": self.max_command_rad,
                "actions_float32_zlib_b64": encode_actions(self.commands, self.max_command_rad)}


def encode_actions(commands: np.ndarray, max_command_rad: float) -> str:
    """Commands (rad, shape (N,)) as the env's float32 actions, zlib-compressed, base64 text."""
    actions = np.clip(np.asarray(commands, dtype=np.float64) / max_command_rad, -1.0, 1.0).astype("<f4")
    return base64.b64encode(zlib.compress(actions.tobytes(), 9)).decode("ascii")


def bound_commands(result: Mapping[str, Any]) -> np.ndarray:
    """The optimal commands of a cached bound (rad at the steering wheel, shape (N,)), as the env
    applied them; replaying them (:func:`replay`) reproduces ``result["figures"]``."""
    raw = zlib.decompress(base64.b64decode(result["actions_float32_zlib_b64"]))
    return np.frombuffer(raw, dtype="<f4").astype(np.float64) * float(result["max_command_rad"])


def _log(msg: str, verbose: bool) -> None:
    if verbose:
        print(msg, file=sys.stderr, flush=True)


def compute_bound(track_label: str, track_spec: Any, speed_kph: float,
                  overrides: Optional[Mapping[str, Any]] = None, objective: str = "rms", seed: int = 0,
                  max_rounds: int = 6, max_iter: int = 300, max_cpu_time_s: float = 120.0,
                  start_controller: str = "path", start_commands: Optional[np.ndarray] = None,
                  verbose: bool = False) -> BoundResult:
    """Solve the bound for one track and speed limit (rounds of solve and replay, module docstring).

    Args:
        track_label, track_spec: as :func:`eval.plan.resolve_track` returns them.
        speed_kph: the speed limit (km/h). overrides: further env config keys.
        objective: ``"rms"`` or ``"max"``. seed: ``env.reset`` seed (it picks a redrawn road: ``"random"``, ``"corners"``).
        max_rounds: solve-replay rounds at most. max_iter, max_cpu_time_s: IPOPT limits per round
            (each within :data:`SOLVER_LIMITS`).
        start_controller: what round 0 linearizes about: ``"path"`` (:func:`on_path_reference`, the
            default) or the name of a closed-loop controller whose run is taken.
        start_commands: commands to start from instead (their replay starts round 0), shape (n,).

    Raises:
        ValueError: a bad argument or a config the bound cannot model.
        BoundError: IPOPT failed, the replay left the road or never matched the optimizer.
    """
    from agents import make_controller
    check_solver_limits(max_rounds, max_iter, max_cpu_time_s)
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(OBJECTIVES)}, got {objective!r}")
    config = full_env_config(track_spec, speed_kph, overrides)
    t_start = time.perf_counter()
    env = make_env(config)
    try:
        _, info0 = env.reset(seed=int(seed))
        plant = Plant.from_env(env.unwrapped)
        path = env.unwrapped.path
        on_path = on_path_reference(env.unwrapped, info0)
    finally:
        env.close()
    key = bound_key(track_spec, speed_kph, overrides, objective, seed)
    if start_commands is not None:
        ref = replay(config, start_commands, seed)
        init = np.asarray(start_commands, dtype=float)
        started = "the given commands"
    elif start_controller == "path":
        ref, init, started = on_path, on_path.command, "the on-path reference"
    else:
        ref, _ = drive(config, make_controller(start_controller), seed)
        init, started = ref.command, f"a run of {start_controller!r}"
    if not ref.completed:
        raise BoundError(f"{started} did not complete {track_label} at {speed_kph:g} km/h; no reference to start from")
    rounds: List[Dict[str, Any]] = []
    solvers: Dict[Any, Any] = {}
    last: Optional[OcpSolution] = None
    solve_time = 0.0
    best: Optional[Tuple[OcpSolution, Trajectory, float]] = None
    for r in range(int(max_rounds)):
        n = ref.n_steps
        init_r = np.r_[init, np.full(max(0, n - init.size), init[-1] if init.size else 0.0)][:n]
        sol = solve_ocp(plant, path, ref, objective, init_r, max_iter=max_iter, max_cpu_time_s=max_cpu_time_s,
                        warm=last, _cache=solvers)
        solve_time += sol.solve_time_s
        info: Dict[str, Any] = {"round": r, "status": sol.status, "iterations": sol.iterations,
                                "solve_time_s": round(sol.solve_time_s, 3), "steps": n}
        if not sol.success:
            rounds.append(info)
            _log(f"  round {r}: IPOPT {sol.status} after {sol.iterations} iterations, {sol.solve_time_s:.1f} s", verbose)
            raise BoundError(f"IPOPT did not solve the {objective!r} bound on {track_label} at {speed_kph:g} km/h "
                             f"(round {r}: {sol.status} after {sol.iterations} iterations, "
                             f"{sol.solve_time_s:.1f} s); no bound is reported")
        rep = replay(config, sol.commands, seed)
        same_steps = rep.n_steps == n
        m = min(rep.n_steps, n) + 1
        agreement = float(np.max(np.abs(rep.lateral_error[:m] - sol.lateral_error[:m])))
        info.update({"replay_steps": rep.n_steps, "agreement_m": agreement,
                     "speed_change_mps": float(np.max(np.abs(rep.speed[:m] - ref.speed[:m]))),
                     "optimizer_max_lateral_m": float(np.max(np.abs(sol.lateral_error))),
                     "replay_max_lateral_m": rep.figures["max_lateral_m"],
                     "replay_rms_lateral_m": rep.figures["rms_lateral_m"], "completed": rep.completed})
        rounds.append(info)
        _log(f"  round {r}: {sol.status}, {sol.iterations} it, {sol.solve_time_s:.1f} s; replay max "
             f"{rep.figures['max_lateral_m']:.5f} m rms {rep.figures['rms_lateral_m']:.6f} m, "
             f"agreement {agreement:.2e} m, steps {n}->{rep.n_steps}", verbose)
        if rep.completed and same_steps:
            best = (sol, rep, agreement)
            if agreement <= CONVERGED_TOL_M:
                break
        ref, init, last = rep, sol.commands, sol
    if best is None or best[2] > AGREEMENT_TOL_M or not best[1].completed:
        last = rounds[-1]
        raise BoundError(f"the replay of the {objective!r} solution on {track_label} at {speed_kph:g} km/h does not "
                         f"match the optimizer after {len(rounds)} rounds (agreement {last.get('agreement_m')} m, "
                         f"steps {last.get('steps')} -> {last.get('replay_steps')}); the model is wrong, no bound")
    sol, rep, agreement = best
    opt_figs = {"max_lateral_m": float(np.max(np.abs(sol.lateral_error))),
                "rms_lateral_m": float(np.sqrt(np.mean(sol.lateral_error ** 2)))}
    return BoundResult(key=key, track_label=track_label, speed_kph=float(speed_kph), objective=objective,
                       seed=int(seed), env_config=_jsonable_config({**config, "track": track_label}), figures=dict(rep.figures),
                       optimizer_figures=opt_figs, agreement_m=agreement, rounds=rounds,
                       commands=sol.commands, solve_time_s=solve_time,
                       wall_time_s=time.perf_counter() - t_start, steps=rep.n_steps, completed=rep.completed,
                       track_fingerprint=path_fingerprint(path), max_command_rad=plant.max_command)


# --------------------------------------------------------------------------------------------------
# The cache
# --------------------------------------------------------------------------------------------------
def full_env_config(track_spec: Any, speed_kph: float, overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """The env's full config for a run: its defaults, the overrides, the track and the speed limit."""
    from envs.lane_following import LaneFollowingEnv
    cfg = LaneFollowingEnv.default_config()
    cfg.update(dict(overrides or {}))
    cfg["track"] = track_spec
    cfg["speed_limit_kph"] = float(speed_kph)
    return cfg


def _jsonable_config(config: Mapping[str, Any]) -> Dict[str, Any]:
    out = {}
    for k, v in config.items():
        if k == "track":
            v = os.fspath(v) if isinstance(v, (str, os.PathLike)) else "<waypoint array>"
        elif isinstance(v, tuple):
            v = list(v)
        elif isinstance(v, np.generic):
            v = v.item()
        out[k] = v
    return out


def path_fingerprint(path: Any) -> str:
    """A hash of a :class:`ReferencePath`'s geometry (samples rounded to 10 um / 1 urad / 1e-6 1/m)."""
    h = hashlib.sha256()
    h.update(f"n={len(path.s)};loop={bool(path.loop)};".encode())
    for arr, q in ((path.s, 1e-5), (path.x, 1e-5), (path.y, 1e-5), (path.heading, 1e-6), (path.curvature, 1e-6)):
        h.update(np.round(np.asarray(arr, dtype=float) / q).astype(np.int64).tobytes())
    return h.hexdigest()[:32]


#: The env config keys that shape a redrawn road (and so its fingerprint in a bound's key).
ROAD_KEYS = ("random_min_radius_m", "random_max_radius_m", "random_bends", "random_survey_noise_m")


def _redrawn(track_spec: Any) -> bool:
    """Whether ``track_spec`` names a track the env redraws at each reset (``"random"``, ``"corners"``)."""
    from envs.tracks import available_tracks, track_entry
    return isinstance(track_spec, str) and track_spec in available_tracks() and track_entry(track_spec).redrawn


def _track_path(track_spec: Any, seed: int, config: Mapping[str, Any]):
    """The road a bound is solved on: for a redrawn track, the env's own road of reset ``seed`` under
    ``config`` (its radii, bends and survey noise), so that the key sees what the solve sees."""
    from envs.tracks import make_track
    if _redrawn(track_spec):
        # The env draws its road from its own seeded generator at reset.
        road_keys = {k: config[k] for k in ROAD_KEYS if k in config}
        env = make_env({**road_keys, "track": track_spec})
        try:
            env.reset(seed=int(seed))
            return env.unwrapped.path
        finally:
            env.close()
    return make_track(track_spec)


#: The env config keys that change what the car does with a given command sequence (the plant, the
#: speed profile, the episode's start and end); the others (reward, observation, rendering) do not
#: change a bound, so they are not part of its key.
PLANT_KEYS = ("speed_limit_kph", "initial_speed_kph", "max_lateral_accel_mps2", "max_accel_mps2", "max_decel_mps2",
              "simulation_frequency", "policy_frequency", "wheelbase_m", "steering_ratio",
              "max_front_wheel_angle_rad", "max_steering_wheel_rate", "steer_time_constant_s", "comm_delay_s",
              "dynamics", "position_noise_std", "heading_noise_std", "max_lateral_error_m",
              "initial_lateral_offset_m", "initial_yaw_offset_rad", "time_limit_factor", "random_min_radius_m",
              "random_max_radius_m")


def key_material(track_fingerprint: str, speed_kph: float, config: Mapping[str, Any], objective: str,
                 seed: Optional[int]) -> Dict[str, Any]:
    """What a cache key hashes: the track's geometry, the speed limit, the plant keys of the full
    config (:data:`PLANT_KEYS`), the objective, the seed of a redrawn (``"random"``, ``"corners"``) road, and the solver's version."""
    return {"solver_version": SOLVER_VERSION, "objective": objective, "speed_kph": float(speed_kph),
            "track": track_fingerprint, "seed": seed, "config": {k: config[k] for k in PLANT_KEYS if k in config}}


def bound_key(track_spec: Any, speed_kph: float, env_config: Optional[Mapping[str, Any]] = None,
              objective: str = "rms", seed: int = 0) -> str:
    """The cache key: sha256 of :func:`key_material` for the full env config (defaults merged with
    ``env_config``, which may be overrides or a full config; ``track`` and ``speed_limit_kph`` in it
    are ignored)."""
    overrides = {k: v for k, v in dict(env_config or {}).items() if k not in ("track", "speed_limit_kph")}
    config = _jsonable_config(full_env_config(track_spec, speed_kph, overrides))
    material = key_material(path_fingerprint(_track_path(track_spec, seed, config)), speed_kph, config, objective,
                            int(seed) if _redrawn(track_spec) else None)
    return hashlib.sha256(json.dumps(material, sort_keys=True, default=str).encode()).hexdigest()


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", str(text)).strip("-") or "track"


def cache_path(track_label: str, speed_kph: float, objective: str, key: str,
               directory: Optional[Path] = None) -> Path:
    """``<dir>/<track>_<speed>kph_<objective>_<key[:16]>.json``."""
    directory = BOUNDS_DIR if directory is None else Path(directory)
    return directory / f"{_slug(track_label)}_{f'{speed_kph:g}'.replace('.', 'p')}kph_{objective}_{key[:16]}.json"


def save_bound(result: BoundResult, directory: Optional[Path] = None) -> Path:
    """Write a bound atomically (temp file in the same folder, fsync, ``os.replace``)."""
    from eval.io import atomic_write

    path = cache_path(result.track_label, result.speed_kph, result.objective, result.key, directory)
    payload = json.dumps(result.to_dict(), indent=1, sort_keys=False) + "\n"
    return atomic_write(path, lambda fh: fh.write(payload))


def lookup_bound(track_label: str, track_spec: Any, speed_kph: float,
                 env_config: Optional[Mapping[str, Any]] = None, objective: str = "rms", seed: int = 0,
                 directory: Optional[Path] = None) -> Optional[Dict[str, Any]]:
    """The cached bound for this track, speed limit, env config and objective, or ``None``.

    Needs neither casadi nor a solve. ``track_label`` / ``track_spec`` as
    :func:`eval.plan.resolve_track` returns them; ``env_config`` the run's overrides (or its full
    config). The result is the JSON of :meth:`BoundResult.to_dict`: ``result["figures"]`` holds the
    replay's ``max_lateral_m``, ``rms_lateral_m``, ``max_yaw_rad``, ``rms_yaw_rad`` (Eqs. 17-20) and
    the comfort figures; :func:`bound_commands` decodes the optimal command sequence (rad).
    """
    given = dict(env_config or {})
    if any(k in given and given[k] != needed for k, needed in _UNSUPPORTED.items()):
        return None  # no bound is solved for such a plant (check_bound_config), so none is cached for it
    key = bound_key(track_spec, speed_kph, env_config, objective, seed)
    directory = BOUNDS_DIR if directory is None else Path(directory)
    for path in sorted(directory.glob(f"*_{key[:16]}.json")):
        try:
            data = io.read_json(path)
        except (OSError, ValueError):
            continue
        if not isinstance(data, dict):
            continue
        if data.get("key") == key and data.get("solver_version") == SOLVER_VERSION:
            return data
    return None


#: The fields :func:`annotate` adds to a results row: the ``rms`` bound's figures and the row's as multiples of them.
ROW_FIELDS = ("bound_max_lateral_m", "bound_rms_lateral_m", "max_lateral_x_bound", "rms_lateral_x_bound")


def annotate(row: Dict[str, Any], track_spec: Any, overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """``row`` with :data:`ROW_FIELDS` set from the cached ``rms`` bound of its track, speed and env
    config (``None`` where no bound is cached: nothing is solved here)."""
    b = lookup_bound(row["track"], track_spec, row["speed_kph"], overrides, "rms", seed=row.get("seed", 0))
    figs = (b or {}).get("figures", {})
    row["bound_max_lateral_m"] = figs.get("max_lateral_m")
    row["bound_rms_lateral_m"] = figs.get("rms_lateral_m")
    row["max_lateral_x_bound"] = bound_multiple(row["max_lateral_m"], b, "max_lateral_m")
    row["rms_lateral_x_bound"] = bound_multiple(row["rms_lateral_m"], b, "rms_lateral_m")
    return row


def bound_multiple(value: float, bound: Optional[Mapping[str, Any]], figure: str) -> Optional[float]:
    """``value / bound["figures"][figure]``, or ``None`` without a bound (or a zero one)."""
    if not bound:
        return None
    b = bound.get("figures", {}).get(figure)
    if b is None or not b > 0 or not math.isfinite(value):
        return None
    return float(value) / float(b)


# --------------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------------
def check_bound_config(overrides: Mapping[str, Any]) -> None:
    """``ValueError`` for a setting the bound does not model (names the key and what it needs)."""
    for key, needed in _UNSUPPORTED.items():
        if key in overrides and overrides[key] != needed:
            raise ValueError(f"the bound models {key}={needed!r} only; got --set {key}={overrides[key]!r}")
    sim = overrides.get("simulation_frequency")
    pol = overrides.get("policy_frequency")
    if (sim is not None or pol is not None) and sim != pol:
        from envs.lane_following import LaneFollowingEnv
        d = LaneFollowingEnv.default_config()
        if (sim if sim is not None else d["simulation_frequency"]) != (pol if pol is not None else d["policy_frequency"]):
            raise ValueError("the bound needs policy_frequency == simulation_frequency (one command per simulation step)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``bound`` subcommand's options; sets ``func``."""
    parser.description = ("The best lateral tracking any controller could reach: an offline optimal-control "
                          "solution (CasADi + IPOPT) replayed through the env. Results are cached in eval/bounds/.")
    parser.add_argument("--track", dest="tracks", nargs="+", action="extend", metavar="T",
                        help="track names (paper, double-lane-change, random, corners), circuit names or CSV paths; "
                             "default: paper")
    parser.add_argument("--speeds", nargs="+", metavar="KPH", help="speed limits in km/h; default: 10 15 20")
    parser.add_argument("--objective", choices=OBJECTIVES, default="rms",
                        help="rms: sum of squared lateral error; max: peak |lateral error| (epigraph); default: rms")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="env config override, value parsed as JSON when possible (repeatable)")
    parser.add_argument("--seed", type=int, default=0, help="env.reset seed (picks a redrawn road: random, corners); default 0")
    parser.add_argument("--max-rounds", type=int, default=6, metavar="R", help="solve-replay rounds at most; default 6")
    parser.add_argument("--max-iter", type=int, default=300, metavar="I", help="IPOPT iterations per round; default 300")
    parser.add_argument("--max-cpu-time", type=float, default=120.0, metavar="S",
                        help="IPOPT CPU time per round (s); default 120")
    parser.add_argument("--cache-dir", default=None, metavar="DIR", help="cache folder; default eval/bounds/")
    parser.add_argument("--force", action="store_true", help="solve even when a cached bound exists")
    parser.add_argument("--no-save", action="store_true", help="do not write the cache")
    parser.add_argument("--quiet", action="store_true", help="no per-round log")
    parser.add_argument("--multiples", metavar="RESULTS_JSON",
                        help="solve nothing: print each row of a comparison's results.json as a multiple of its "
                             "cached bound")
    parser.set_defaults(func=_main, _bound_parser=parser)


def _fmt_row(label: str, speed: float, res: Mapping[str, Any], cached: bool) -> str:
    f = res["figures"]
    rounds = res.get("rounds", [])
    return (f"| {label} | {speed:g} | {res['objective']} | {f['max_lateral_m']:.5f} | {f['rms_lateral_m']:.6f} | "
            f"{f['max_yaw_rad']:.4f} | {f['rms_yaw_rad']:.5f} | {res['agreement_m']:.1e} | {len(rounds)} | "
            f"{res['solve_time_s']:.1f} | {res['wall_time_s']:.1f} | {'yes' if cached else 'no'} |")


def multiples_table(results: Mapping[str, Any], objective: str = "rms", directory: Optional[Path] = None) -> str:
    """Markdown: every row of a comparison's ``results.json`` with its max and RMS lateral error as a
    multiple of the cached bound of its track, speed and env config (``–`` where none is cached)."""
    from eval.plan import resolve_track
    rows = list(results.get("rows", []))
    overrides = dict(results.get("meta", {}).get("overrides", {}) or {})
    bounds: Dict[Tuple[str, float], Optional[Dict[str, Any]]] = {}
    lines = [f"Lateral error as a multiple of the `{objective}` bound (`python -m eval bound`), "
             f"env overrides: {json.dumps(overrides) if overrides else 'none'}", "",
             "| track | speed limit (km/h) | controller | model seed | seed | max lateral (m) | bound max (m) | x bound | "
             "RMS lateral (m) | bound RMS (m) | x bound |", "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        key = (str(r["track"]), float(r["speed_kph"]))
        if key not in bounds:
            try:
                label, spec = resolve_track(key[0])
                bounds[key] = lookup_bound(label, spec, key[1], overrides, objective, int(r.get("seed", 0)), directory)
            except ValueError:
                bounds[key] = None
        b = bounds[key]

        def cell(v: Optional[float], digits: int) -> str:
            return "–" if v is None else f"{v:.{digits}f}"

        bmax = None if b is None else b["figures"]["max_lateral_m"]
        brms = None if b is None else b["figures"]["rms_lateral_m"]
        model_seed = "–" if r.get("model_seed") is None else r["model_seed"]
        if r["max_lateral_m"] is None or r["rms_lateral_m"] is None:  # a run without figures
            lines.append(f"| {key[0]} | {key[1]:g} | {r['controller']} | {model_seed} | {r.get('seed', 0)} | – | "
                         f"{cell(bmax, 5)} | – | – | {cell(brms, 6)} | – |")
            continue
        lines.append(f"| {key[0]} | {key[1]:g} | {r['controller']} | {model_seed} | {r.get('seed', 0)} | {r['max_lateral_m']:.4f} | "
                     f"{cell(bmax, 5)} | {cell(bound_multiple(r['max_lateral_m'], b, 'max_lateral_m'), 2)} | "
                     f"{r['rms_lateral_m']:.5f} | {cell(brms, 6)} | "
                     f"{cell(bound_multiple(r['rms_lateral_m'], b, 'rms_lateral_m'), 2)} |")
    return "\n".join(lines)


def _main(args: argparse.Namespace) -> int:
    from eval.plan import check_env_config, check_overrides, check_speeds, parse_overrides, resolve_track
    parser: argparse.ArgumentParser = args._bound_parser
    if args.multiples:
        from eval.outputs import check_results

        try:  # the fields the table reads
            results = check_results(io.read_json(args.multiples), Path(args.multiples),
                                    ("controller", "track", "speed_kph", "max_lateral_m", "rms_lateral_m"))
        except (OSError, ValueError) as exc:
            parser.error(f"--multiples {args.multiples!r}: not a readable results.json ({exc})")
        print(multiples_table(results, args.objective, Path(args.cache_dir) if args.cache_dir else None))
        return 0
    try:
        check_solver_limits(args.max_rounds, args.max_iter, args.max_cpu_time,
                            names=("--max-rounds", "--max-iter", "--max-cpu-time"))
        if args.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {args.seed}")
        if args.cache_dir is not None and os.path.exists(args.cache_dir) and not os.path.isdir(args.cache_dir):
            raise ValueError(f"--cache-dir {args.cache_dir!r} exists and is not a folder")
        tracks = [resolve_track(t) for t in (args.tracks or ["paper"])]
        speeds = list(dict.fromkeys(check_speeds(args.speeds or [10, 15, 20])))
        overrides = parse_overrides(args.overrides)
        check_overrides(overrides, tracks[0][1], speeds[0])
        for label, track in tracks:
            for speed in speeds:
                try:
                    check_env_config(track, speed, overrides)
                except (ValueError, TypeError) as exc:
                    raise ValueError(f"bad env config on {label} at {speed:g} km/h: {exc}") from None
        check_bound_config(overrides)
    except ValueError as exc:
        parser.error(str(exc))  # usage and message, exit status 2, nothing solved
    try:
        import casadi  # noqa: F401
    except ImportError:
        parser.error("the bound needs casadi: pip install -e '.[control]'")
    directory = Path(args.cache_dir) if args.cache_dir else BOUNDS_DIR
    print("| track | speed limit (km/h) | objective | max lateral (m) | RMS lateral (m) | max yaw (rad) | "
          "RMS yaw (rad) | replay vs optimizer (m) | rounds | IPOPT time (s) | wall time (s) | cached |")
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    failures = 0
    for label, spec in tracks:
        for speed in speeds:
            cached = None if args.force else lookup_bound(label, spec, speed, overrides, args.objective, args.seed, directory)
            if cached is not None:
                print(_fmt_row(label, speed, cached, True), flush=True)
                continue
            _log(f"{label} at {speed:g} km/h, objective {args.objective}:", not args.quiet)
            start = None
            if args.objective == "max":  # start from the rms bound (cached or solved now)
                rms = lookup_bound(label, spec, speed, overrides, "rms", args.seed, directory)
                if rms is None:
                    try:
                        rms_res = compute_bound(label, spec, speed, overrides, "rms", args.seed, args.max_rounds,
                                                args.max_iter, args.max_cpu_time, verbose=not args.quiet)
                    except BoundError as exc:
                        print(f"| {label} | {speed:g} | max | FAILED (its rms start failed: {exc}) |", flush=True)
                        failures += 1
                        continue
                    if not args.no_save:
                        save_bound(rms_res, directory)
                    rms = rms_res.to_dict()
                start = bound_commands(rms)
            try:
                res = compute_bound(label, spec, speed, overrides, args.objective, args.seed, args.max_rounds,
                                    args.max_iter, args.max_cpu_time, start_commands=start, verbose=not args.quiet)
            except BoundError as exc:
                print(f"| {label} | {speed:g} | {args.objective} | FAILED: {exc} |", flush=True)
                failures += 1
                continue
            if not args.no_save:
                save_bound(res, directory)
            print(_fmt_row(label, speed, res.to_dict(), False), flush=True)
    if failures:
        print(f"{failures} bound(s) failed; nothing was reported or cached for them", file=sys.stderr)
    return 1 if failures else 0
