"""Benchmark: the time of one control cycle of each controller, in closed loop in the env.

Each controller drives the ``"paper"`` track at 20 km/h (the most candidates per cycle for the
clothoid controller) at the paper's 100 Hz control rate; every ``act`` call is timed with
``time.perf_counter`` (wall time, what the control loop waits) and ``time.thread_time`` (the CPU
time the controller's thread spent: on a shared, loaded machine the wall time also counts the
time the thread was not running, and only the CPU time measures the controller). Printed beside
the 10 ms budget of a 100 Hz cycle and the 1 ms goal, with the worst cycle, the cycles over the
budget and the fallback count (``fallback_count``, where a controller has one). The controllers get
the env's speed profile, as in the comparison (through :func:`agents.rollout`).
"""
from __future__ import annotations

import numpy as np

GOAL_S = 1e-3


def _time_controller(name: str, cycles: int, speed_kph: float) -> dict:
    import gymnasium as gym

    import envs
    from agents import make_controller, rollout

    env = gym.make(envs.ENV_ID, config={"track": "paper", "speed_limit_kph": speed_kph})
    ctrl = make_controller(name)
    times: list = []
    cpu: list = []
    candidates: list = []
    fallbacks = 0

    def record(step) -> None:
        times.append(step.cycle_time_s)
        cpu.append(step.cycle_cpu_s)
        if hasattr(getattr(ctrl, "cycle", None), "n_candidates"):
            candidates.append(ctrl.cycle.n_candidates)

    while len(times) < cycles:  # episodes from the same seed until enough cycles are timed
        rollout(env, ctrl, seed=0, on_step=record, max_steps=cycles - len(times))
        fallbacks += int(getattr(ctrl, "fallback_count", 0))
    budget = 1.0 / env.unwrapped.config["policy_frequency"]
    env.close()
    t, c = np.asarray(times), np.asarray(cpu)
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
    """Time every controller that builds now; ``quick`` runs 200 cycles instead of 5000."""
    from agents import ready_controllers

    cycles = 200 if quick else 5000
    return {"speed_kph": 20.0, "track": "paper", "goal_s": GOAL_S,
            "rows": [_time_controller(n, cycles, 20.0) for n in ready_controllers()]}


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
