"""Delay-compensated linear time-varying MPC for lateral control (OSQP).

The controller a practitioner would pick for a car whose steering reaches the wheels late, written
the way the field's open implementations are (Autoware's ``mpc_lateral_controller`` is the best
known: a kinematic bicycle with a first-order steering lag, the input delay compensated from a
buffer of the commands already sent, a QP per cycle). One control cycle:

1. **Delay compensation.** The commands sent during the last t1 (the assumed communication delay,
   ``t1``, default the vehicle's ``comm_delay_s``) are still in the pipe; they are this
   controller's own buffer. The measured pose and steering angle are stepped through them exactly
   as the env steps the plant: the servo by :func:`envs.actuator.servo_step`, the car by
   :func:`envs.dynamics.arc_step` at the curvature of the mean front-wheel angle, the speed by the
   env's speed profile (``SpeedProfile.next_speed``) when it is given to :meth:`reset`; without
   it, at the acceleration measured over the last control period, held (a constant-acceleration
   model; the speed never below 0).
   The predicted pose is projected on the path: (s_0, e_0, psi_0), theta_0. The plan starts there.

2. **Prediction model** (rear-axle kinematic bicycle in path coordinates, paper Eq. 2, with the
   servo as the env has it)::

       ds/dt     = v cos(psi) / (1 - kappa_r(s) e)
       de/dt     = v sin(psi)
       dpsi/dt   = v tan(theta / K) / L - kappa_r(s) ds/dt
       dtheta/dt = clip((w - theta) / tau, -omega, omega),   |w| <= K delta_max

   e: lateral error (left positive), psi: heading error, theta: steering-wheel angle, w: the command
   (the servo's target), K the steering ratio, L the wheelbase, kappa_r the path curvature. The
   servo line is the env's (:mod:`envs.actuator`), the command clip its action clip.

   The decision variable is the servo's lead eps = w - theta. Keeping |eps| <= tau omega keeps the
   servo out of its rate saturation, where it is the linear lag d theta/dt = eps / tau, exactly;
   over one control period dt (the env's step) theta then moves by (1 - a) eps, a = exp(-dt/tau)
   (the constraint costs only the last 2.5 % of slew within a 10 ms step). A model step of m
   control periods holds the *lead* eps_k, not the command: the command a replanning controller
   sends is theta + eps_k at each period, so theta moves by m (1 - a) eps_k, linearly, and the
   rate limit holds at every period. (Holding the command instead would have the model believe
   the servo is 10 % slower over a 50 ms step than the closed loop makes it.) Over n model steps
   h_k = m_k dt (``fine_steps`` single periods, then ``coarse_step_s`` steps to ``horizon_s``)::

       theta_{k+1} = theta_k + g_k eps_k,  g_k = m_k (1 - a)           (exact)
       thetabar_k  = theta_k + g_k eps_k / 2                           (mean angle over the step)
       d_k         = vbar_k h_k                                        (distance; vbar as in 1)
       sigma_k     = d_k cos(psi_k) / (1 - kappa_r(s_k) e_k)            (the path's arc length)
       s_{k+1}     = s_k + sigma_k
       dpsi_k      = d_k tan(thetabar_k / K) / L - (phi_r(s_{k+1}) - phi_r(s_k))
       psi_{k+1}   = psi_k + dpsi_k
       e_{k+1}     = e_k + d_k sin(psi_k + dpsi_k / 2)                 (midpoint heading)

   phi_r is the path's heading, so the path's turn over a step is exact even where its curvature
   steps inside the step (the ``paper`` track's turns): a curvature taken at the step's start
   would miss up to kappa d / 2 of heading there.

3. **Linearisation about the previous plan** (LTV, re-linearised every cycle): the previous
   cycle's leads, shifted by one control period, are rolled through the nonlinear model above
   from the delayed state; A_k, c_k, b_k are the Jacobians of (e, psi)_{k+1} by (e, psi)_k,
   theta_k and eps_k along that rollout. theta is linear in eps (no linearisation):
   theta = theta_0 + C eps, C_kj = g_j for j < k.

4. **QP** in eps (n variables), condensed (the states eliminated: G_{k+1} = A_k G_k + c_k C_k +
   b_k I_k, so (e, psi) = (e_bar, psi_bar) + G (eps - eps_bar))::

       min_eps  sum_k h_k [ (e_{k+1}/E)^2 + q_yaw (psi_{k+1}/Psi)^2 ] + T_f [ (e_n/E)^2 + q_yaw (psi_n/Psi)^2 ]
                + r sum_k h_k ((w_k - w_{k-1}) / (omega h_k))^2       (w_k = theta_k + eps_k, the
                                                                     step's first command; w_{-1}
                                                                     the last command sent)
       s.t.     |eps_k| <= tau omega                                  (the servo's rate limit, exact)
                |theta_bar_k + c_k eps_k| <= K delta_max, c_k = 1 + (m_k - 1)(1 - a)
                                                                     (the command clip, at the
                                                                     step's last command)

   E = 1 cm, Psi = 1 crad, theta_bar the rollout's angle. Every constraint bounds one variable, so
   OSQP's constraint matrix is the identity and its factorisation stays small; the command clip is
   taken about the rollout (exact for the command sent now, k = 0, where theta_bar_0 = theta_0).
   OSQP solves it, warm-started from the previous plan shifted one period, with at most
   ``max_iter`` iterations (and, if asked, ``time_limit_s`` seconds); rho adapts every 25
   iterations, not on OSQP's timer, so a run does not depend on the machine's load.

5. **Fallback.** If OSQP does not return a solution (status other than solved; a time or
   iteration limit included), the previous plan shifted one control period is used instead and
   ``fallback_count`` goes up. The command sent is theta_0 + eps_0 (the first model step is one
   control period), clipped to the action as the env clips it.

Cycle diagnostics are in :attr:`MPCController.cycle` (:class:`MPCCycle`). Units: SI and rad;
angles named ``command`` / ``theta`` are at the steering wheel.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from agents.base import Controller, check_state, recovery_curvature
from envs.actuator import servo_step
from envs.dynamics import arc_step
from envs.path import ReferencePath
from envs.vehicle import VehicleParams, VehicleState

#: Scales of the cost (m, rad): one centimetre of lateral error, one centiradian of heading error.
LATERAL_SCALE_M = 0.01
#: Upper bounds of the parameters (so that no value makes one cycle's QP unbounded in size or time).
PARAM_MAX = {"horizon_s": 10.0, "coarse_step_s": 1.0, "q_yaw": 1e6, "r_rate": 1e6, "terminal_s": 100.0,
             "time_limit_s": 10.0, "eps": 1.0, "recovery_threshold": 1000.0, "recovery_yaw_threshold": 1000.0,
             "recovery_reach": 1000.0, "t1": 5.0, "fine_steps": 1000, "max_iter": 100_000}
#: The most model steps in the horizon (fine_steps plus the coarse steps to horizon_s), checked at reset.
MAX_MODEL_STEPS = 1000
YAW_SCALE_RAD = 0.01


@dataclass
class MPCCycle:
    """Diagnostics of the last control cycle.

    Attributes:
        delayed_pose: (x, y, heading) predicted at the end of the delay (m, m, rad).
        s0, e0, psi0, theta0: the plan's start (m, m, rad, rad at the steering wheel).
        status: OSQP's status string (``"fallback: ..."`` when the fallback was taken).
        iterations: OSQP iterations. solve_time_s: OSQP's run time (s).
        fallback: whether the previous plan (shifted) was used.
        cost: the QP objective (NaN on a fallback).
        command: the command sent (rad at the steering wheel).
        predicted_max_lateral_m: max |e| of the plan over the horizon.
    """

    delayed_pose: tuple = (math.nan,) * 3
    s0: float = math.nan
    e0: float = math.nan
    psi0: float = math.nan
    theta0: float = math.nan
    status: str = ""
    iterations: int = 0
    solve_time_s: float = math.nan
    fallback: bool = False
    cost: float = math.nan
    command: float = math.nan
    predicted_max_lateral_m: float = math.nan


class MPCController(Controller):
    """Delay-compensated LTV MPC (module docstring, steps 1-5).

    Args:
        t1: the communication delay the controller assumes (s), rounded to whole control periods;
            ``None`` takes the vehicle's ``comm_delay_s`` at reset. A wrong value makes the model
            wrong on purpose (a sweep).
        horizon_s: prediction horizon after the delay (s).
        fine_steps: leading model steps one control period long (the near future, in full detail).
        coarse_step_s: length of the later model steps (s).
        q_yaw: weight of the heading error (per crad) against the lateral error (per cm).
        r_rate: weight of the command change (per omega_max of rate).
        terminal_s: terminal weight on (e, psi) at the horizon's end, in seconds of stage cost.
        use_speed_profile: predict the speed with the env's profile when :meth:`reset` gets one
            (``False``: as without a profile, the measured acceleration held).
        max_iter: OSQP iteration limit per cycle.
        time_limit_s: OSQP wall-clock limit per cycle (s); 0 (the default) for none. The iteration
            limit bounds the work deterministically (about 5 ms at most here); a time limit also
            bounds it against a loaded CPU, at the price of results that depend on the load.
        eps: OSQP's absolute and relative tolerance.

    Attributes:
        cycle: :class:`MPCCycle` of the last cycle. fallback_count: cycles that used the fallback.
        cycle_count: cycles run since reset. plan_times_s, plan_commands, plan_lateral_m: the last
        plan (knot times after the delay (n+1,), commands per model step (n,), predicted e (n+1,)).
    """

    name = "mpc"

    @classmethod
    def ready(cls) -> bool:
        """Whether OSQP is installed (the ``control`` extra): the default comparison runs "mpc" then."""
        import importlib.util
        return importlib.util.find_spec("osqp") is not None

    def __init__(self, t1: Optional[float] = None, horizon_s: float = 2.0, fine_steps: int = 10,
                 coarse_step_s: float = 0.05, q_yaw: float = 0.05, r_rate: float = 0.1,
                 terminal_s: float = 0.5, use_speed_profile: bool = True, max_iter: int = 1000,
                 time_limit_s: float = 0.0, eps: float = 1e-5, recovery_threshold: float = 2.0,
                 recovery_yaw_threshold: float = 1.0, recovery_reach: float = 4.0) -> None:
        super().__init__()
        if not self.ready():
            raise ImportError("the 'mpc' controller needs OSQP: pip install -e '.[control]'")
        for key, value in dict(horizon_s=horizon_s, coarse_step_s=coarse_step_s, q_yaw=q_yaw, r_rate=r_rate,
                               terminal_s=terminal_s, time_limit_s=time_limit_s, eps=eps,
                               recovery_threshold=recovery_threshold, recovery_yaw_threshold=recovery_yaw_threshold,
                               recovery_reach=recovery_reach).items():
            if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0
                    or value > PARAM_MAX[key]):
                raise ValueError(f"mpc parameter {key} must be a finite number in [0, {PARAM_MAX[key]:g}], got {value!r}")
        if horizon_s <= 0 or coarse_step_s <= 0 or eps <= 0:
            raise ValueError("mpc parameters horizon_s, coarse_step_s and eps must be > 0")
        for key, value, lo in (("fine_steps", fine_steps, 0), ("max_iter", max_iter, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= PARAM_MAX[key]:
                raise ValueError(f"mpc parameter {key} must be an integer in [{lo}, {PARAM_MAX[key]:,}], got {value!r}")
        if t1 is not None and (isinstance(t1, bool) or not isinstance(t1, (int, float)) or not math.isfinite(t1)
                               or not 0 <= t1 <= PARAM_MAX["t1"]):
            raise ValueError(f"mpc parameter t1 must be a finite number in [0, {PARAM_MAX['t1']:g}] or None, got {t1!r}")
        self.t1_param = t1
        self.horizon_s = float(horizon_s)
        self.fine_steps = int(fine_steps)
        self.coarse_step_s = float(coarse_step_s)
        self.q_yaw = float(q_yaw)
        self.r_rate = float(r_rate)
        self.terminal_s = float(terminal_s)
        self.use_speed_profile = bool(use_speed_profile)
        self.max_iter = int(max_iter)
        self.time_limit_s = float(time_limit_s)
        self.eps = float(eps)
        self.recovery_threshold = float(recovery_threshold)
        self.recovery_yaw_threshold = float(recovery_yaw_threshold)
        self.recovery_reach = float(recovery_reach)
        self.recovery_count = 0
        self._recovering = False
        self.t1 = 0.1 if t1 is None else float(t1)
        self.cycle = MPCCycle()
        self.fallback_count = 0
        self.cycle_count = 0
        self._solver = None

    # ------------------------------------------------------------------------------------------
    def reset(self, path: Optional[ReferencePath], params: VehicleParams, dt: float = 0.01, *,
              speed_profile=None) -> None:
        import osqp
        import scipy.sparse as sp

        super().reset(path, params, dt, speed_profile=speed_profile)
        self.t1 = params.comm_delay_s if self.t1_param is None else self.t1_param
        self.cycle = MPCCycle()
        self.fallback_count = 0
        self.cycle_count = 0
        self.recovery_count = 0
        self._recovering = False
        self._n_delay = int(round(self.t1 / self.dt))
        self._pipe: deque = deque([0.0] * self._n_delay)  # the env's delay line starts full of zeros
        self._tau = tau = float(params.steer_time_constant_s)
        self._omega = float(params.max_steering_wheel_rate)
        self._K = float(params.steering_ratio)
        self._L = float(params.wheelbase_m)
        self._dmax = float(params.max_front_wheel_angle_rad)
        self._wmax = float(params.max_steering_wheel_angle_rad)
        self._profile = speed_profile if (self.use_speed_profile and speed_profile is not None) else None

        # Model steps h_k = m_k dt (step 2).
        m_coarse = max(1, int(round(self.coarse_step_s / self.dt)))
        n_coarse = max(1, int(math.ceil((self.horizon_s - self.fine_steps * self.dt) / (m_coarse * self.dt) - 1e-9)))
        if self.fine_steps + n_coarse > MAX_MODEL_STEPS:
            raise ValueError(f"mpc parameters fine_steps={self.fine_steps}, coarse_step_s={self.coarse_step_s:g} and "
                             f"horizon_s={self.horizon_s:g} make {self.fine_steps + n_coarse:,} model steps at a "
                             f"{self.dt:g} s control period, over MAX_MODEL_STEPS ({MAX_MODEL_STEPS:,})")
        m = np.r_[np.ones(self.fine_steps), np.full(n_coarse, m_coarse)]
        h = m * self.dt
        self._n = n = h.size
        self._hl = h.tolist()
        self._t_start = np.r_[0.0, np.cumsum(h)[:-1]]         # step start times after the delay (s)
        self.plan_times_s = np.r_[0.0, np.cumsum(h)]
        self.plan_commands = np.zeros(n)
        self.plan_lateral_m = np.zeros(n + 1)
        # Servo: theta_{k+1} = theta_k + g_k eps_k, |eps| <= knee (a pure rate limit when tau = 0).
        if tau > 0:
            lag = 1.0 - math.exp(-self.dt / tau)
            self._knee = tau * self._omega
        else:
            lag, self._knee = 1.0, self._omega * self.dt
        g = m * lag
        self._g = g
        self._gl = g.tolist()
        self._clip_gain = 1.0 + (m - 1.0) * lag               # c_k of the command clip
        C = np.tril(np.tile(g, (n + 1, 1)), k=-1)             # theta = theta_0 + C eps, (n+1, n)
        self._C = C
        T = C[:n] + np.eye(n)                                 # w_k = theta_0 + (T eps)_k
        # Cost weights of the samples k = 1..n (integral approximation) with the terminal weight.
        wk = h.copy()
        wk[-1] += self.terminal_s
        self._we = wk / LATERAL_SCALE_M ** 2
        self._wp = self.q_yaw * wk / YAW_SCALE_RAD ** 2
        # Command change: r sum_k h_k ((w_k - w_{k-1}) / (omega h_k))^2, w_{-1} the last command sent;
        # D w = D T eps + (theta_0 - last, 0, ...), so its P and q parts are fixed up to a scalar.
        cr = self.r_rate / (self._omega ** 2 * h)
        DT = (np.eye(n) - np.eye(n, k=-1)) @ T
        self._P_rate = DT.T @ (cr[:, None] * DT)
        self._q_rate = cr[0] * DT[0]
        self._triu = np.triu_indices(n)
        self._P_order = np.lexsort((self._triu[0], self._triu[1]))  # row-major upper -> CSC order
        self._solver = osqp.OSQP()
        self._solver.setup(sp.csc_matrix(np.triu(np.ones((n, n)))), np.zeros(n), sp.identity(n, format="csc"),
                           np.full(n, -self._knee), np.full(n, self._knee), verbose=False, max_iter=self.max_iter,
                           eps_abs=self.eps, eps_rel=self.eps, polishing=False, warm_starting=True,
                           adaptive_rho=True, adaptive_rho_interval=25, check_termination=5,
                           **({"time_limit": self.time_limit_s} if self.time_limit_s > 0 else {}))
        self._s_measured: Optional[float] = None               # projection of the measured pose (m)
        self._accel = 0.0                                       # m/s^2, used without a speed profile
        self._v_last: Optional[float] = None
        self._plan_eps: Optional[np.ndarray] = None            # per model step, from the last plan
        self._plan_y: Optional[np.ndarray] = None

    # ------------------------------------------------------------------------------------------
    def _predict_delay(self, state: VehicleState):
        """Step 1: the pose, steering angle and speed after the commands still in the pipe."""
        x, y, h = float(state.x), float(state.y), float(state.heading)
        theta = float(state.steering_wheel_angle)
        v = max(float(state.speed), 0.0)
        dt, tau, omega, K, L, dmax = self.dt, self._tau, self._omega, self._K, self._L, self._dmax
        prof = self._profile
        s = None
        if prof is not None:  # the env looks the speed up at the car's own projection
            s = self.path.project(x, y, h, s_hint=self._s_measured).s
            self._s_measured = s
        for target in self._pipe:
            th1 = servo_step(theta, target, dt, tau, omega)
            v1 = prof.next_speed(v, s, dt) if prof is not None else max(v + self._accel * dt, 0.0)
            d0 = min(max(theta / K, -dmax), dmax)
            d1 = min(max(th1 / K, -dmax), dmax)
            ds = 0.5 * (v + v1) * dt
            x, y, h = arc_step(x, y, h, ds, math.tan(0.5 * (d0 + d1)) / L)
            if s is not None:
                s += ds
            theta, v = th1, v1
        return x, y, h, theta, v

    def _rollout(self, s: float, e: float, psi: float, theta: float, v: float, eps: np.ndarray):
        """Steps 2-3: the nonlinear rollout of the leads ``eps`` (per model step) and its Jacobians.

        Returns e, psi, theta (each (n+1,)) and the Jacobian rows (6, n): Aee, Aep, Ape, App (of
        (e, psi)_{k+1} by (e, psi)_k) and ce, cp (by theta_k); the sensitivities by eps_k are
        ce g_k / 2, cp g_k / 2 (theta enters only through thetabar = theta_k + g_k eps_k / 2).
        """
        n = self._n
        K, L = self._K, self._L
        interp = self.path.interpolate
        prof = self._profile
        hl, gl = self._hl, self._gl
        el = eps.tolist()
        E, P, TH = [e], [psi], [theta]
        rows = [[0.0] * n for _ in range(6)]
        Aee, Aep, Ape, App, ce, cp = rows
        _, _, phi, kap = interp(s)
        for k in range(n):
            hk, gk = hl[k], gl[k]
            if prof is not None:
                v1 = prof.next_speed(v, s, hk)
                d = 0.5 * (v + v1) * hk
                v = v1
            else:
                v1 = max(v + self._accel * hk, 0.0)
                d = 0.5 * (v + v1) * hk
                v = v1
            tb = math.tan((theta + 0.5 * gk * el[k]) / K)
            inv = 1.0 / (1.0 - kap * e)
            cpsi, spsi = math.cos(psi), math.sin(psi)
            dsr = d * cpsi * inv                               # sigma_k: the path's arc length
            _, _, phi1, kap1 = interp(s + dsr)
            dphi = phi1 - phi                                  # the path's turn over the step
            kbar = dphi / dsr if dsr > 1e-9 else kap
            dpsi = d * tb / L - dphi
            dps_e = -kbar * kap * dsr * inv
            dps_p = kbar * d * spsi * inv
            dps_t = d * (1.0 + tb * tb) / (K * L)              # d dpsi / d thetabar
            pm = psi + 0.5 * dpsi
            cm = d * math.cos(pm)
            Aee[k] = 1.0 + 0.5 * cm * dps_e
            Aep[k] = cm * (1.0 + 0.5 * dps_p)
            Ape[k] = dps_e
            App[k] = 1.0 + dps_p
            ce[k] = 0.5 * cm * dps_t
            cp[k] = dps_t
            s += dsr
            phi, kap = phi1, kap1
            e += d * math.sin(pm)
            psi += dpsi
            theta += gk * el[k]
            E.append(e)
            P.append(psi)
            TH.append(theta)
        return np.asarray(E), np.asarray(P), np.asarray(TH), np.asarray(rows)

    def _condense(self, jac: np.ndarray):
        """G_e, G_p (n+1, n): the sensitivity of e_k, psi_k to eps (step 4).

        The recursion G_{k+1} = A_k G_k + F_k, F_k = c_k (C_k + (g_k / 2) I_k), G_0 = 0 is summed in
        closed form with the transition products M_k = A_{k-1} ... A_0 (2x2, one short loop):
        G_k = M_k sum_{j<k} M_{j+1}^{-1} F_j, so the (2, n) rows never pass through Python.
        """
        n = self._n
        Aee, Aep, Ape, App, ce, cp = jac
        Ck = self._C[:n].copy()
        idx = np.arange(n)
        Ck[idx, idx] += 0.5 * self._g                          # thetabar_k by eps
        m00, m01, m10, m11 = 1.0, 0.0, 0.0, 1.0
        prods = [(1.0, 0.0, 0.0, 1.0)]
        for a, b, c, d in zip(Aee.tolist(), Aep.tolist(), Ape.tolist(), App.tolist()):
            m00, m01, m10, m11 = a * m00 + b * m10, a * m01 + b * m11, c * m00 + d * m10, c * m01 + d * m11
            prods.append((m00, m01, m10, m11))
        M = np.array(prods).reshape(n + 1, 2, 2)
        det = M[1:, 0, 0] * M[1:, 1, 1] - M[1:, 0, 1] * M[1:, 1, 0]
        # M_{j+1}^{-1} (ce_j, cp_j): the input direction of step j carried back to the start
        ue = (M[1:, 1, 1] * ce - M[1:, 0, 1] * cp) / det
        up = (-M[1:, 1, 0] * ce + M[1:, 0, 0] * cp) / det
        Se = np.zeros((n + 1, n))
        Sp = np.zeros((n + 1, n))
        np.cumsum(ue[:, None] * Ck, axis=0, out=Se[1:])
        np.cumsum(up[:, None] * Ck, axis=0, out=Sp[1:])
        Ge = M[:, 0, 0, None] * Se + M[:, 0, 1, None] * Sp
        Gp = M[:, 1, 0, None] * Se + M[:, 1, 1, None] * Sp
        return Ge, Gp

    def _nominal(self, s0: float, theta0: float, v0: float) -> np.ndarray:
        """The leads to linearise about: the last plan one control period later; on the first cycle
        the ones that follow the path's feed-forward angle K atan(L kappa) (Eq. 2), within the limit."""
        if self._plan_eps is not None:
            idx = np.searchsorted(self._t_start, self._t_start + self.dt + 1e-12, side="right") - 1
            return self._plan_eps[np.clip(idx, 0, self._n - 1)]
        t_end = np.cumsum(self._hl)
        kap = self.path.interpolate(s0 + v0 * t_end)[3]
        target = np.clip(self._K * np.arctan(self._L * kap), -self._wmax, self._wmax)
        eps, theta = np.zeros(self._n), theta0
        for k in range(self._n):
            eps[k] = min(max((target[k] - theta) / self._gl[k], -self._knee), self._knee)
            theta += self._gl[k] * eps[k]
        return eps

    def act(self, state: VehicleState, observation: Optional[np.ndarray] = None) -> float:
        check_state(state)  # a named ValueError for a non-finite field, called through action() or not
        if not self.has_path():
            return self.last_command
        self.cycle_count += 1
        n = self._n
        # Step 1: through the delay.
        v_meas = max(float(state.speed), 0.0)
        if self._profile is None:  # without the speed plan: the measured acceleration, held
            self._accel = 0.0 if self._v_last is None else (v_meas - self._v_last) / self.dt
            self._v_last = v_meas
        x, y, h, theta0, v0 = self._predict_delay(state)
        proj = self.project(x, y, h)
        s0, e0, psi0 = float(proj.s), float(proj.lateral_error), float(proj.yaw_error)
        if self._recovering:  # stay until back within a fifth of the thresholds
            self._recovering = abs(e0) > 0.2 * self.recovery_threshold or abs(psi0) > 0.2 * self.recovery_yaw_threshold
        else:
            self._recovering = abs(e0) > self.recovery_threshold or abs(psi0) > self.recovery_yaw_threshold
        if self._recovering:
            return self._recover(x, y, h, s0, e0, psi0, theta0, v0)
        # Steps 2-3: roll out and linearise about the nominal leads.
        eps_bar = self._nominal(s0, theta0, v0)
        e_bar, p_bar, th_bar, jac = self._rollout(s0, e0, psi0, theta0, v0, eps_bar)
        Ge, Gp = self._condense(jac)
        # Step 4: e = e_bar + Ge (eps - eps_bar) at the samples k = 1..n.
        Ge, Gp = Ge[1:], Gp[1:]
        ce_ = e_bar[1:] - Ge @ eps_bar
        cp_ = p_bar[1:] - Gp @ eps_bar
        we, wp = self._we, self._wp
        Pm = Ge.T @ (we[:, None] * Ge) + Gp.T @ (wp[:, None] * Gp) + self._P_rate
        qv = Ge.T @ (we * ce_) + Gp.T @ (wp * cp_) + self._q_rate * (theta0 - self.last_command)
        cg = self._clip_gain
        lo = np.maximum(-self._knee, (-self._wmax - th_bar[:n]) / cg)
        hi = np.minimum(self._knee, (self._wmax - th_bar[:n]) / cg)
        hi = np.maximum(hi, lo)
        solver = self._solver
        solver.update(Px=2.0 * Pm[self._triu][self._P_order], q=2.0 * qv, l=lo, u=hi)
        x0 = np.clip(eps_bar, lo, hi)
        if self._plan_y is not None:
            solver.warm_start(x=x0, y=self._plan_y)
        else:
            solver.warm_start(x=x0)
        res = self._solve(solver)
        ok = res is not None and res.info.status_val in (1, 2) and bool(np.all(np.isfinite(res.x)))
        if ok:
            eps = np.clip(np.asarray(res.x, dtype=float), lo, hi)
            self._plan_y = np.asarray(res.y, dtype=float)
            status, iters, t_run = res.info.status, int(res.info.iter), float(res.info.run_time)
            cost = float(res.info.obj_val)
            e_pred = ce_ + Ge @ eps
        else:
            # Step 5: the previous plan, shifted one period (the feed-forward on the first cycle).
            self.fallback_count += 1
            eps = x0
            status = "fallback: " + (res.info.status if res is not None else "solver error")
            iters = int(res.info.iter) if res is not None else 0
            t_run = float(res.info.run_time) if res is not None else math.nan
            cost = math.nan
            e_pred = e_bar[1:]
        self._plan_eps = eps
        self.plan_commands = np.clip(theta0 + self._C[:n] @ eps + eps, -self._wmax, self._wmax)
        self.plan_lateral_m = np.r_[e0, e_pred]
        # What the env will apply: the action is float32 and clipped to [-1, 1].
        command = self.params.action_to_steering_wheel(self.params.steering_wheel_to_action(theta0 + float(eps[0])))
        if self._n_delay:
            self._pipe.append(command)
            self._pipe.popleft()
        self.last_command = command
        self.cycle = MPCCycle((x, y, h), s0, e0, psi0, theta0, status, iters, t_run, not ok, cost, command,
                              float(np.max(np.abs(e_pred))))
        return command

    def _recover(self, x: float, y: float, h: float, s0: float, e0: float, psi0: float, theta0: float,
                 v0: float) -> float:
        """Beyond the linearisation (more than ``recovery_threshold`` off the path or
        ``recovery_yaw_threshold`` off its heading, the small-error model of step 2 no longer holds and
        the plan can follow the path backwards): steer on the recovery arc to the path point
        ``recovery_reach`` |e| (at least the horizon's distance) ahead (:func:`agents.base.recovery_curvature`),
        from the delayed pose. The plan restarts from the feed-forward once back."""
        self.recovery_count += 1
        reach = max(v0 * self.horizon_s, self.recovery_reach * abs(e0), 1.0)
        kappa = recovery_curvature(self.path, x, y, h, s0 + reach, self.params.max_curvature)
        target = self._K * math.atan(self._L * kappa)
        command = self.params.action_to_steering_wheel(self.params.steering_wheel_to_action(target))
        self._plan_eps, self._plan_y = None, None
        if self._n_delay:
            self._pipe.append(command)
            self._pipe.popleft()
        self.last_command = command
        self.cycle = MPCCycle((x, y, h), s0, e0, psi0, theta0, "recovery", 0, 0.0, False, math.nan, command,
                              abs(e0))
        return command

    def _solve(self, solver):
        """One OSQP solve (a method of its own so that a test can make it fail)."""
        try:
            return solver.solve(raise_error=False)
        except Exception:  # noqa: BLE001 - any solver error is a fallback, counted
            return None
