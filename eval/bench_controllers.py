"""Benchmark: the time of one control cycle of each controller, in closed loop in the env.

Each controller drives the ``"paper"`` track at 20 km/h (the most candidates per cycle for the
clothoid controller) at the paper's 100 Hz control rate; every ``act`` call is timed with
``time.perf_counter``. Printed beside the 10 ms budget of a 100 Hz cycle and the 1 ms goal.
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
    candidates: list = []

    def record(step) -> None:
        times.append(step.cycle_time_s)
        if hasattr(ctrl, "cycle"):
            candidates.append(ctrl.cycle.n_candidates)

    while len(times) < cycles:  # episodes from the same seed until enough cycles are timed
        rollout(env, ctrl, seed=0, on_step=record, max_steps=cycles - len(times))
    budget = 1.0 / env.unwrapped.config["policy_frequency"]
    env.close()
    t = np.asarray(times)
    return {
        "controller": name,
        "cycles": int(t.size),
        "median_s": float(np.median(t)),
        "p99_s": float(np.percentile(t, 99)),
        "mean_s": float(t.mean()),
        "max_s": float(t.max()),
        "budget_s": budget,
        "mean_candidates": float(np.mean(candidates)) if candidates else None,
    }


def run(quick: bool = False) -> dict:
    """Time every registered classical controller; ``quick`` runs 200 cycles instead of 5000."""
    from agents import available_controllers

    cycles = 200 if quick else 5000
    names = [n for n in available_controllers() if n != "ppo"]
    return {"speed_kph": 20.0, "track": "paper", "goal_s": GOAL_S,
            "rows": [_time_controller(n, cycles, 20.0) for n in names]}


def format_table(result: dict) -> str:
    lines = [f"Controller cycle time, closed loop on the {result['track']!r} track at {result['speed_kph']:g} km/h "
             f"(100 Hz budget 10 ms; clothoid goal <= {result['goal_s'] * 1e3:g} ms median)",
             "| controller | cycles | median (ms) | p99 (ms) | mean (ms) | max (ms) | budget (ms) | candidates/cycle |",
             "|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        cand = "" if r["mean_candidates"] is None else f"{r['mean_candidates']:.1f}"
        lines.append(f"| {r['controller']} | {r['cycles']} | {r['median_s'] * 1e3:.3f} | {r['p99_s'] * 1e3:.3f} | "
                     f"{r['mean_s'] * 1e3:.3f} | {r['max_s'] * 1e3:.3f} | {r['budget_s'] * 1e3:.1f} | {cand} |")
    return "\n".join(lines)
