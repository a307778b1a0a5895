"""Benchmark: the time of one control cycle of each controller, in closed loop in the env.

Each controller drives the ``"paper"`` track at 20 km/h (the most candidates per cycle for the
clothoid controller) at the paper's 100 Hz control rate; every ``act`` call is timed with
``time.perf_counter`` (wall time, what the control loop waits) and ``time.thread_time`` (the CPU
time the controller's thread spent: on a shared, loaded machine the wall time also counts the
time the thread was not running, and only the CPU time measures the controller). Printed beside
the 10 ms budget of a 100 Hz cycle and the 1 ms goal, with the worst cycle, the cycles over the
budget and the fallback count (``fallback_count``, where a controller has one). The controllers get
the env's speed profile, as in the comparison.
"""
from __future__ import annotations

import time

import numpy as np

GOAL_S = 1e-3


def _time_controller(name: str, cycles: int, speed_kph: float) -> dict:
    import gymnasium as gym

    import envs  # noqa: F401  (registers the env)
    from agents import make_controller

    env = gym.make("envs:lane-following-v0", config={"track": "paper", "speed_limit_kph": speed_kph})
    cfg = env.unwrapped.config
    ctrl = make_controller(name)
    times = []
    cpu = []
    candidates = []
    fallbacks = 0
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    ctrl.reset(base.path, base.vehicle_params, dt=1.0 / cfg["policy_frequency"], speed_profile=base.speed_profile)
    while len(times) < cycles:
        c0 = time.thread_time_ns()
        t0 = time.perf_counter()
        action = ctrl.action(info["state"], obs)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time_ns() - c0)
        if hasattr(ctrl, "cycle") and hasattr(ctrl.cycle, "n_candidates"):
            candidates.append(ctrl.cycle.n_candidates)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            fallbacks += int(getattr(ctrl, "fallback_count", 0))
            obs, info = env.reset(seed=0)
            ctrl.reset(base.path, base.vehicle_params, dt=1.0 / cfg["policy_frequency"], speed_profile=base.speed_profile)
    fallbacks += int(getattr(ctrl, "fallback_count", 0))
    env.close()
    t = np.asarray(times)
    c = np.asarray(cpu, dtype=float) * 1e-9
    budget = 1.0 / cfg["policy_frequency"]
    return {
        "controller": name,
        "cycles": int(t.size),
        "median_s": float(np.median(t)),
        "p99_s": float(np.percentile(t, 99)),
        "max_s": float(t.max()),
        "mean_s": float(t.mean()),
        "budget_s": budget,
        "over_budget": int(np.sum(t > budget)),
        "cpu_median_s": float(np.median(c)),
        "cpu_p99_s": float(np.percentile(c, 99)),
        "cpu_max_s": float(c.max()),
        "cpu_over_budget": int(np.sum(c > budget)),
        "mean_candidates": float(np.mean(candidates)) if candidates else None,
        # cycles that fell back (the clothoid controller's no-valid-curve branch, the MPC's solver fallback)
        "fallbacks": fallbacks if hasattr(ctrl, "fallback_count") else None,
    }


def run(quick: bool = False) -> dict:
    """Time every classical controller that builds now; ``quick`` runs 200 cycles instead of 5000."""
    from agents.base import ready_controllers

    cycles = 200 if quick else 5000
    names = [n for n in ready_controllers() if n != "ppo"]
    return {"speed_kph": 20.0, "track": "paper", "goal_s": GOAL_S,
            "rows": [_time_controller(n, cycles, 20.0) for n in names]}


def format_table(result: dict) -> str:
    lines = [f"Controller cycle time, closed loop on the {result['track']!r} track at {result['speed_kph']:g} km/h "
             f"(100 Hz budget 10 ms; goal <= {result['goal_s'] * 1e3:g} ms median; mpc also p99 <= 5 ms, "
             "no cycle over the budget). Wall: time.perf_counter; CPU: the thread's CPU time.",
             "| controller | cycles | median (ms) | p99 (ms) | max (ms) | mean (ms) | over budget | CPU median (ms) "
             "| CPU p99 (ms) | CPU max (ms) | CPU over budget | fallbacks | candidates/cycle |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        cand = "" if r["mean_candidates"] is None else f"{r['mean_candidates']:.1f}"
        fb = "" if r.get("fallbacks") is None else str(r["fallbacks"])
        lines.append(f"| {r['controller']} | {r['cycles']} | {r['median_s'] * 1e3:.3f} | {r['p99_s'] * 1e3:.3f} | "
                     f"{r['max_s'] * 1e3:.3f} | {r['mean_s'] * 1e3:.3f} | {r['over_budget']} | "
                     f"{r['cpu_median_s'] * 1e3:.3f} | {r['cpu_p99_s'] * 1e3:.3f} | {r['cpu_max_s'] * 1e3:.3f} | "
                     f"{r['cpu_over_budget']} | {fb} | {cand} |")
    return "\n".join(lines)
