"""Benchmark: env steps per second of ``lane-following-v0`` beside highway-env's ``lane-keeping-v0``.

Ours: the default config (``"paper"`` track, 15 km/h, 100 Hz simulation and control, 0.1 s
delay, 0.2 s servo lag, 6 rad/s rate limit), made with ``gym.make`` (so Gymnasium's default
wrappers are included), a constant zero action, resetting on termination or truncation.
The anchor, measured in the same run: ``gym.make("lane-keeping-v0")`` from highway-env, as
registered (its default 10 Hz simulation and policy), zero action, resetting likewise; and the
same env configured to 100 Hz simulation and policy, the rate ours runs at. The ratio is ours
over the registered anchor (goal >= 1.0; the aim is 10,000 steps/s for ours).

Run it with ``python -m eval bench env`` (``--quick``: a few hundred steps, a smoke run).
"""
from __future__ import annotations

import time
import warnings

import numpy as np

AIM_STEPS_PER_S = 10_000.0


def _measure(make, steps: int, repeats: int, warmup: int) -> dict:
    env = make()
    action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    env.reset(seed=0)
    for _ in range(warmup):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    rates = []
    resets = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                env.reset()
                resets += 1
        rates.append(steps / (time.perf_counter() - t0))
    env.close()
    return {"steps_per_s": float(np.median(rates)), "best_steps_per_s": float(np.max(rates)),
            "us_per_step": float(1e6 / np.median(rates)), "steps": steps * repeats, "resets": resets}


def run(quick: bool = False) -> dict:
    """Measure both envs; ``quick`` runs a few hundred steps (not a measurement)."""
    import gymnasium as gym

    import envs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import highway_env  # noqa: F401  (registers lane-keeping-v0)

    ours_steps, hw_steps, repeats = (300, 100, 1) if quick else (20_000, 2_000, 3)
    rows = []
    ours = _measure(lambda: gym.make(envs.ENV_ID), ours_steps, repeats, warmup=50)
    rows.append({"env": "lane-following-v0 (ours, default config)", "control_hz": 100, "simulation_hz": 100, **ours})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hw = _measure(lambda: gym.make("lane-keeping-v0"), hw_steps, repeats, warmup=20)
        rows.append({"env": "highway-env lane-keeping-v0 (as registered)", "control_hz": 10, "simulation_hz": 10, **hw})
        hw100 = _measure(lambda: gym.make("lane-keeping-v0", config={"simulation_frequency": 100, "policy_frequency": 100}),
                         hw_steps, repeats, warmup=20)
        rows.append({"env": "highway-env lane-keeping-v0 at 100 Hz", "control_hz": 100, "simulation_hz": 100, **hw100})
    return {
        "quick": quick,
        "rows": rows,
        "ratio": ours["steps_per_s"] / hw["steps_per_s"],
        "ratio_vs_100hz": ours["steps_per_s"] / hw100["steps_per_s"],
        "aim_steps_per_s": AIM_STEPS_PER_S,
        "goal_ratio": 1.0,
    }


def format_table(result: dict) -> str:
    lines = ["env steps per second (zero action, reset on termination; median of repeats)" +
             (" [QUICK: smoke run, not a measurement]" if result.get("quick") else ""),
             "",
             f"| {'env':<44} | {'control Hz':>10} | {'steps/s':>9} | {'us/step':>8} |",
             f"|{'-' * 46}|{'-' * 12}|{'-' * 11}|{'-' * 10}|"]
    for r in result["rows"]:
        lines.append(f"| {r['env']:<44} | {r['control_hz']:>10} | {r['steps_per_s']:>9.0f} | {r['us_per_step']:>8.1f} |")
    lines.append("")
    ours = result["rows"][0]["steps_per_s"]
    lines.append(f"ratio ours / lane-keeping-v0: {result['ratio']:.1f}x (goal >= {result['goal_ratio']:.1f}); "
                 f"vs lane-keeping-v0 at 100 Hz: {result['ratio_vs_100hz']:.1f}x")
    lines.append(f"ours: {ours:.0f} steps/s against the aim of {result['aim_steps_per_s']:.0f} steps/s "
                 f"({'met' if ours >= result['aim_steps_per_s'] else 'not met'})")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(format_table(run()))
