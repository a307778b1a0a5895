"""Expert demonstrations: the clothoid controller driving ``lane-following-v0``, saved as ``.npz``.

``python -m train demos [--episodes N] [--track random|paper|...] [--speeds 10 15 20] [--seed S]
[--noise STD] [--noise-tau S] [--max-steps T] [--out FILE]``

Episode ``i`` is ``env.reset(seed=seed + i)`` at speed limit ``speeds[i % len(speeds)]`` (on the
``"random"`` track the reset seed also draws the road). Each step the expert's action is
``ctrl.action(info["state"], obs)``. With ``--noise STD > 0`` the env is driven by the expert's action
plus Gaussian noise (std in action units, an AR(1) process with correlation time ``--noise-tau``,
applied action clipped to [-1, 1]; DART-style noise injection, so the data also covers the states
just off the expert's line), while the *label* stays the expert's own action.
The run is deterministic for a seed.

File format (``numpy.savez_compressed``; load with :func:`load_demos` or ``np.load``), N steps over
E episodes, steps of an episode contiguous and episodes in order:

======================  ===============  ======================================================
key                     shape, dtype     meaning
======================  ===============  ======================================================
observations            (N, D) float32   observation before the step
actions                 (N, 1) float32   the expert's action for that observation (the label)
executed_actions        (N, 1) float32   the action the env applied (= actions without noise and driver)
rewards                 (N,) float32     env reward of the step
terminations            (N,) bool        the step ended the episode (completed or off-road)
truncations             (N,) bool        the step hit the env's time limit or ``--max-steps``
episode_lengths         (E,) int64       steps per episode (sums to N)
episode_speed_kph       (E,) float64     speed limit of each episode
episode_seeds           (E,) int64       reset seed of each episode
episode_completed       (E,) bool        the episode reached the end of the path
final_observations      (E, D) float32   observation after each episode's last step
metadata                () str           JSON: format, env id and config, expert, seed, command,
                                         observation layout
======================  ===============  ======================================================

The file is written atomically (a temp file in the same folder, then ``os.replace``), so a failed
or interrupted run never leaves a partial file under the final name.
"""
from __future__ import annotations

import argparse
import json
import math
import shlex
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Union

import numpy as np

from eval.io import atomic_write

FORMAT = "lane-following-demos/1"
EXPERT = "clothoid"
DEFAULT_OUT = "results/demos/clothoid_demos.npz"
DEFAULT_SPEEDS_KPH = (10.0, 15.0, 20.0)
ARRAY_KEYS = ("observations", "actions", "executed_actions", "rewards", "terminations", "truncations",
              "episode_lengths", "episode_speed_kph", "episode_seeds", "episode_completed",
              "final_observations")


def collect_demos(episodes: int = 20, track: Any = "random", speeds_kph: Sequence[float] = DEFAULT_SPEEDS_KPH,
                  seed: int = 0, noise: float = 0.0, max_steps: Optional[int] = None, noise_tau_s: float = 0.5,
                  env_overrides: Optional[Mapping[str, Any]] = None, progress: bool = False,
                  driver: Optional[Callable[[np.ndarray], Any]] = None) -> Dict[str, Any]:
    """Roll out the clothoid expert; returns the arrays of the file format and ``metadata`` (a dict).

    With ``driver`` (``obs -> action``, e.g. a learner's policy) the env is driven by ``driver(obs)``
    (plus the noise) instead of the expert, while the expert still runs along the visited states (its
    own reset, one ``action`` call per step) and labels them: the data of a DAgger round.

    Raises:
        ValueError: bad episodes, speeds, noise or max_steps, or a bad track / env config (the env's message).
    """
    import gymnasium as gym

    import envs
    from agents import make_controller, rollout

    if int(episodes) < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes!r}")
    speeds = [float(v) for v in speeds_kph]
    if not speeds or not all(np.isfinite(speeds)) or min(speeds) <= 0:
        raise ValueError(f"speeds must be positive numbers in km/h, got {list(speeds_kph)!r}")
    if not np.isfinite(noise) or noise < 0:
        raise ValueError(f"noise must be >= 0, got {noise!r}")
    if not np.isfinite(noise_tau_s) or noise_tau_s < 0:
        raise ValueError(f"noise_tau_s must be >= 0, got {noise_tau_s!r}")
    if max_steps is not None and int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1 or None, got {max_steps!r}")
    overrides = dict(env_overrides or {})
    if "track" in overrides or "speed_limit_kph" in overrides:
        raise ValueError("env overrides cannot set track or speed_limit_kph: use track / speeds_kph")

    rng = np.random.default_rng(seed)  # the injected noise only; the env has its own seeded RNG
    env = gym.make(envs.ENV_ID, config={**overrides, "track": track, "speed_limit_kph": speeds[0]})
    base = env.unwrapped
    ctrl = make_controller(EXPERT)
    cols: Dict[str, list] = {k: [] for k in ("observations", "actions", "executed_actions", "rewards",
                                             "terminations", "truncations")}
    ep_len, ep_speed, ep_seed, ep_done, finals = [], [], [], [], []

    def record(step) -> None:
        cols["observations"].append(step.observation)
        cols["actions"].append(np.asarray(step.action, dtype=np.float32).reshape(1))
        cols["executed_actions"].append(np.asarray(step.applied, dtype=np.float32).reshape(1))
        cols["rewards"].append(step.reward)
        cols["terminations"].append(step.terminated)
        cols["truncations"].append(step.truncated)

    try:
        for i in range(int(episodes)):
            speed = speeds[i % len(speeds)]
            base.configure({"speed_limit_kph": speed})
            dt = 1.0 / base.config["policy_frequency"]
            rho = math.exp(-dt / noise_tau_s) if noise_tau_s > 0 else 0.0
            eps = [noise * rng.standard_normal() if noise > 0 else 0.0]  # AR(1), stationary std = noise

            def perturb(label, obs):
                applied = (np.asarray(label, dtype=np.float32).reshape(1) if driver is None
                           else np.asarray(driver(obs), dtype=np.float32).reshape(1))
                if noise > 0:
                    applied = np.clip(applied + eps[0], -1.0, 1.0).astype(np.float32)
                    eps[0] = rho * eps[0] + math.sqrt(1.0 - rho * rho) * noise * rng.standard_normal()
                return applied

            episode = rollout(env, ctrl, seed=int(seed) + i, on_step=record, perturb=perturb, max_steps=max_steps)
            ep_len.append(episode.steps)
            ep_speed.append(speed)
            ep_seed.append(int(seed) + i)
            ep_done.append(episode.completed)
            finals.append(episode.final_observation)
            if progress:
                print(f"  episode {i + 1}/{episodes}: {speed:g} km/h, {episode.steps} steps, "
                      f"{'completed' if episode.completed else 'not completed'}", file=sys.stderr)
        layout = base.observation_layout()
        env_config = {k: v for k, v in base.config.items() if k in ("policy_frequency", "simulation_frequency",
                                                                      "comm_delay_s", "preview_offsets_m")}
    finally:
        env.close()

    data: Dict[str, Any] = {
        "observations": np.asarray(cols["observations"], dtype=np.float32),
        "actions": np.asarray(cols["actions"], dtype=np.float32).reshape(-1, 1),
        "executed_actions": np.asarray(cols["executed_actions"], dtype=np.float32).reshape(-1, 1),
        "rewards": np.asarray(cols["rewards"], dtype=np.float32),
        "terminations": np.asarray(cols["terminations"], dtype=bool),
        "truncations": np.asarray(cols["truncations"], dtype=bool),
        "episode_lengths": np.asarray(ep_len, dtype=np.int64),
        "episode_speed_kph": np.asarray(ep_speed, dtype=np.float64),
        "episode_seeds": np.asarray(ep_seed, dtype=np.int64),
        "episode_completed": np.asarray(ep_done, dtype=bool),
        "final_observations": np.asarray(finals, dtype=np.float32),
    }
    data["metadata"] = {
        "format": FORMAT, "env_id": envs.ENV_ID, "expert": EXPERT,
        "track": track if isinstance(track, str) else "array", "speeds_kph": speeds, "episodes": int(episodes),
        "seed": int(seed), "noise": float(noise), "noise_tau_s": float(noise_tau_s), "max_steps": None if max_steps is None else int(max_steps),
        "env_overrides": overrides, "env_config": env_config, "observation_layout": layout,
        "driver": "expert" if driver is None else "learner",
    }
    return data


def save_demos(path: Union[str, os.PathLike], data: Mapping[str, Any]) -> Path:
    """Write ``data`` (as returned by :func:`collect_demos`) to ``path`` atomically; returns the path."""
    path = Path(path)
    missing = [k for k in ARRAY_KEYS + ("metadata",) if k not in data]
    if missing:
        raise ValueError(f"demos data lacks {missing}")
    arrays = {k: np.asarray(data[k]) for k in ARRAY_KEYS}
    atomic_write(path, lambda fh: np.savez_compressed(fh, metadata=np.array(json.dumps(data["metadata"])), **arrays),
                 binary=True)
    return path


def load_demos(path: Union[str, os.PathLike]) -> Dict[str, Any]:
    """Read a demos file: the arrays of the format and ``metadata`` (a dict). ``ValueError`` if not one."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"demos file {str(path)!r} does not exist; make one with `python -m train demos --out {path}`")
    try:
        with np.load(path, allow_pickle=False) as z:
            out: Dict[str, Any] = {k: z[k] for k in ARRAY_KEYS}
            out["metadata"] = json.loads(str(z["metadata"]))
    except (KeyError, ValueError, OSError) as exc:
        raise ValueError(f"{str(path)!r} is not a demos file ({FORMAT}): {exc}") from None
    if out["metadata"].get("format") != FORMAT:
        raise ValueError(f"{str(path)!r}: format {out['metadata'].get('format')!r}, expected {FORMAT!r}")
    n = len(out["observations"])
    if int(out["episode_lengths"].sum()) != n or any(len(out[k]) != n for k in ARRAY_KEYS[:6]):
        raise ValueError(f"{str(path)!r}: inconsistent array lengths")
    return out


def discounted_returns(rewards: np.ndarray, episode_lengths: np.ndarray, gamma: float) -> np.ndarray:
    """Per-step discounted return to the end of its episode (no bootstrap past a truncation)."""
    out = np.empty(len(rewards), dtype=np.float64)
    start = 0
    for n in np.asarray(episode_lengths, dtype=int):
        g = 0.0
        for t in range(start + n - 1, start - 1, -1):
            g = float(rewards[t]) + gamma * g
            out[t] = g
        start += n
    return out


# --------------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=20, metavar="N", help="episodes; default: 20")
    parser.add_argument("--track", default="random", metavar="T",
                        help="env track: random (a new road per episode), paper, double-lane-change or a CSV path; "
                             "default: random")
    parser.add_argument("--speeds", type=float, nargs="+", default=list(DEFAULT_SPEEDS_KPH), metavar="KPH",
                        help="speed limits (km/h), cycled over the episodes; default: 10 15 20")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="episode i resets with seed S+i; default: 0")
    parser.add_argument("--noise", type=float, default=0.0, metavar="STD",
                        help="std of Gaussian noise added to the applied action (labels stay the expert's); default: 0")
    parser.add_argument("--noise-tau", type=float, default=0.5, metavar="S",
                        help="correlation time of the noise (AR(1); 0: white); default: 0.5 s. Smooth noise moves the "
                             "car off the line (the servo filters white noise away) without a large steering-rate cost")
    parser.add_argument("--max-steps", type=int, default=None, metavar="T", help="cut episodes after T steps")
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="FILE", help=f"output .npz; default: {DEFAULT_OUT}")
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    try:
        data = collect_demos(args.episodes, args.track, args.speeds, args.seed, args.noise, args.max_steps, args.noise_tau,
                             progress=True)
    except ValueError as exc:
        args.parser.error(str(exc))
    data["metadata"]["command"] = "python -m train " + shlex.join(sys.argv[1:])
    path = save_demos(args.out, data)
    n, e = len(data["observations"]), len(data["episode_lengths"])
    print(f"{n} steps in {e} episodes ({int(data['episode_completed'].sum())} completed) in "
          f"{time.perf_counter() - t0:.1f} s -> {path}")
    return 0
