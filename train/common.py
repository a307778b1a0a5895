"""What every trainer shares: the training env, the hyperparameters, validation, and saving a model.

* **The training env** (:func:`train_env_config`): the ``env_kwargs`` of ``train/hyperparams/ppo.yml``,
  the rl-zoo3 hyperparameter file that ``python -m rl_zoo3.train`` reads too: random roads (redrawn
  at each reset) with arcs down to 5.8 m (the car's tightest radius is L / tan(delta_max) = 5.6 m),
  and the plant drawn per episode (``randomize``: communication delay 0.05-0.2 s, servo lag
  0.1-0.3 s, speed limit 8-22 km/h). The evaluation tracks (``paper``, ``double-lane-change``, the
  circuits) are never trained on.
* **Validation** (:func:`validate`): deterministic episodes on :data:`VALIDATION_SEEDS` random
  roads (seeds no training env draws) at the default plant; the tracking metrics, not only the return.
  :func:`validate_tight` drives the same seeds with near-limit turns at 20 km/h and 0.2 s, and
  :func:`validate_tight_roads` those, 8 more seeds and 8 roads of right-angle turns at 0.2 s
  (``residual-ppo``'s requirement).
* **Saving** (:func:`save_model`): the policy's ``state_dict`` as a weights-only ``.pt`` and a JSON
  sidecar holding its SHA-256 (:mod:`agents.learned`), each written atomically; the sidecar is
  written last, so a reader can always tell whether the two match.
"""
from __future__ import annotations

import ast
import io
import hashlib
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

import numpy as np

from eval.io import atomic_write, remove_stale_temporaries

HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams" / "ppo.yml"
ENV_KEY = "lane-following-v0"
#: Random-road reset seeds of the validation episodes, and their speed limits (km/h). Training envs
#: draw their seeds below 1,000,000; the held-out random roads of the comparison use 2,000,000 and up.
VALIDATION_SEEDS = (1_000_001, 1_000_002, 1_000_003, 1_000_004)
VALIDATION_SPEEDS_KPH = (10.0, 15.0, 20.0, 15.0)
#: Training env reset seeds: env i of a run with seed S is seeded S * 1000 + i (SB3 then adds 1 per reset).
SEED_STRIDE = 1000
#: The tight-turn check (:func:`validate_tight`): the validation seeds' roads with arcs of 5.8-8 m (the
#: car's limit is 5.6 m), at 20 km/h and a 0.2 s delay, the corner of the training plant where a
#: correction learned on gentler roads made `residual-ppo` leave `paper` (docs/learning.md).
TIGHT_TURN_CONFIG = {"comm_delay_s": 0.2, "random_min_radius_m": 5.8, "random_max_radius_m": 8.0}
TIGHT_TURN_SPEED_KPH = 20.0
#: The roads of ``residual-ppo``'s tight-turn requirement (:func:`validate_tight_roads`,
#: :func:`tight_turns_left`): the tight-turn check's plant and speed on the validation seeds, then on
#: 1,000,031-8 (the next decade after the straight-and-arc seeds; no training env draws them). Four
#: roads were too few: a correction that completed them left `paper` at 0.2 s, and left 2 of these
#: 12 (docs/design.md).
TIGHT_TURN_SEEDS = VALIDATION_SEEDS + tuple(range(1_000_031, 1_000_039))
#: The requirement's right-angle turns (:func:`validate_tight_roads` after the 12 above): the ``corners``
#: track (right-angle turns 25-45 m apart) at radii of 6.0-6.5 m, 20 km/h and a 0.2 s delay. They are
#: ``paper``'s turn (R = 5.95 m after 40 m of straight) as a family, and were added after a correction
#: that passed the 12 arcs left `paper` at 0.2 s: it leaves 3 of these 8, while the expert and the
#: shipped corrections complete all of them. At 5.8-6.2 m the expert itself leaves 3 of 8 and a
#: shipped correction 2 more, so the turns are kept just wider than paper's (docs/design.md). Nor do
#: they guarantee paper: that run's checkpoint before the refused one passes all 20 roads and leaves it.
#: Their seeds follow the tight-turn seeds' decade; no training env draws them.
CORNERS_CONFIG = {"track": "corners", "comm_delay_s": 0.2, "random_min_radius_m": 6.0, "random_max_radius_m": 6.5}
CORNERS_SEEDS = tuple(range(1_000_041, 1_000_049))
#: How many roads the tight-turn requirement drives (:func:`validate_tight_roads`).
TIGHT_TURN_ROADS = len(TIGHT_TURN_SEEDS) + len(CORNERS_SEEDS)
#: The gentle roads of the expert-relative choice (:func:`validate_roads`): arcs of 60-250 m, towards
#: the long curves of the circuits (median radius 360-2100 m), where the expert's own error is a few
#: millimetres and a correction learned on tight roads can add more than it removes (docs/learning.md).
#: Their seeds follow the validation seeds; no training env draws them.
GENTLE_CONFIG = {"random_min_radius_m": 60.0, "random_max_radius_m": 250.0}
GENTLE_SEEDS = (1_000_005, 1_000_006, 1_000_007)
GENTLE_SPEEDS_KPH = (10.0, 15.0, 20.0)
#: The circuit-like road of the expert-relative choice: arcs of 150-600 m at 10 km/h, where the expert's
#: RMS error is about half a millimetre, as on the circuits at 10 km/h. There a correction's own small
#: steering adds as much error as it removes; the gentle roads above (expert RMS a few mm) did not show
#: it (docs/learning.md). Seed 1,000,011 follows the gentle seeds: a 300 m road of 10,733 decisions.
CIRCUIT_LIKE_CONFIG = {"random_min_radius_m": 150.0, "random_max_radius_m": 600.0}
CIRCUIT_LIKE_SEEDS = (1_000_011,)
CIRCUIT_LIKE_SPEEDS_KPH = (10.0,)
#: The straight-and-arc roads of the expert-relative choice: straights and arcs of 150-600 m only, no
#: S-bends or lane changes (``random_bends`` False), as the circuits are made, at 10, 15 and 20 km/h. There
#: the expert's RMS error is a fraction of a millimetre at every speed, and a correction that steers where
#: the expert needs nothing shows as a ratio above 1; the circuit-like road above has S-bends, whose
#: error hid it (docs/learning.md). Their seeds follow the circuit-like one; no training env draws them.
STRAIGHT_ARC_CONFIG = {"random_min_radius_m": 150.0, "random_max_radius_m": 600.0, "random_bends": False}
STRAIGHT_ARC_SEEDS = (1_000_021, 1_000_022, 1_000_023)
STRAIGHT_ARC_SPEEDS_KPH = (10.0, 15.0, 20.0)
#: How many roads :func:`validate_roads` drives.
EXPERT_RATIO_ROADS = len(VALIDATION_SEEDS) + len(GENTLE_SEEDS) + len(CIRCUIT_LIKE_SEEDS) + len(STRAIGHT_ARC_SEEDS)
#: The near-limit turns of ``ppo``'s choice (:func:`validate_turns`): the validation seeds' roads
#: redrawn with arcs of 5.8-8 m, at the default plant, each at 15 and at 20 km/h, where the car brakes
#: into turns near its limit. There a policy that turns in late is carried outside, as on `paper`
#: (docs/learning.md), while its pooled RMS on the validation roads, millimetres, does not show it.
TURN_CONFIG = {"random_min_radius_m": 5.8, "random_max_radius_m": 8.0}
TURN_SPEEDS_KPH = (15.0, 20.0)
#: How many roads :func:`turn_ratio` takes ratios on (the validation roads, then the near-limit turns).
TURN_RATIO_ROADS = len(VALIDATION_SEEDS) * (1 + len(TURN_SPEEDS_KPH))


def _literal(node: ast.AST) -> Any:
    """A Python literal, allowing ``dict(a=...)`` calls (the form rl-zoo3's ``policy_kwargs`` strings take)."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: _literal(kw.value) for kw in node.keywords}
    if isinstance(node, ast.Dict):
        return {_literal(k): _literal(v) for k, v in zip(node.keys, node.values)}
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e) for e in node.elts]
    return ast.literal_eval(node)


def load_hyperparams(path: os.PathLike = HYPERPARAMS) -> Dict[str, Any]:
    """The ``lane-following-v0`` entry of an rl-zoo3 YAML file, with ``policy_kwargs`` parsed (no eval)."""
    import yaml

    with open(path) as fh:
        doc = yaml.safe_load(fh)
    if not isinstance(doc, dict) or ENV_KEY not in doc:
        raise ValueError(f"{os.fspath(path)!r} has no {ENV_KEY!r} entry")
    hp = dict(doc[ENV_KEY])
    if isinstance(hp.get("policy_kwargs"), str):
        hp["policy_kwargs"] = _literal(ast.parse(hp["policy_kwargs"], mode="eval").body)
    return hp


def train_env_config(overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """The training env's config: the YAML's ``env_kwargs.config`` with ``overrides`` on top (validated)."""
    from envs.config import ENV_CONFIG

    config = {**load_hyperparams()["env_kwargs"]["config"], **(overrides or {})}
    ENV_CONFIG.check_names(config)
    ENV_CONFIG.validate({**ENV_CONFIG.defaults(), **config})
    return config


def make_env(config: Mapping[str, Any]):
    import gymnasium as gym

    import envs
    return gym.make(envs.ENV_ID, config=dict(config))


def check_shapes(model_shape: Sequence[int], env) -> None:
    """``ValueError`` naming both shapes when a model's observation is not the env's."""
    shape = tuple(env.observation_space.shape)
    if tuple(model_shape) != shape:
        raise ValueError(f"the model reads observations of shape {tuple(model_shape)}, the env gives {shape}")


def weights_path(agent: str, seed: int, out: Optional[os.PathLike] = None, log=print) -> Path:
    """Where a training run writes its weights: ``out``, or the shipped model's path of ``agent`` and
    ``seed`` (``agents/models/<agent>/seed<seed>.pt``, logged when it would replace a model there).
    ``ValueError`` naming ``--out`` before any work if it is a folder or cannot be written."""
    from agents.learned import model_paths
    from eval.io import check_writable_folder

    weights = Path(out) if out else model_paths(agent, seed)[0]
    if weights.is_dir():
        raise ValueError(f"--out {str(weights)!r} is a folder; name a .pt file")
    check_writable_folder(weights.parent, "--out", weights)
    if not out and weights.exists():
        log(f"writes {weights}, replacing the shipped {agent} model of seed {seed} (give --out FILE.pt to keep it)")
    return weights


#: Processes that drive the validation roads at once (each road's figures do not depend on it).
VALIDATION_WORKERS = max(1, min(os.cpu_count() or 1, 8))
#: The roads of the validation now being driven by forked workers: (controller, config, seed, speed, max_steps).
_JOBS: List[tuple] = []


def _drive_road(controller, config: Optional[Mapping[str, Any]], seed: int, speed_kph: float,
                max_steps: Optional[int]) -> Dict[str, Any]:
    """One deterministic episode on the road of reset ``seed`` (the ``random`` track, or the redrawn
    track ``config["track"]`` names): its ``rms_lateral_m``, ``max_lateral_m``, ``completed``, and the
    sums :func:`pool` needs."""
    from agents import rollout
    from envs.tracks import available_tracks, track_entry

    track = (config or {}).get("track", "random")
    if not isinstance(track, str) or track not in available_tracks() or not track_entry(track).redrawn:
        raise ValueError(f"validation drives a redrawn track (random, corners) by its reset seed, got {track!r:.80}")
    base = {k: v for k, v in (config or {}).items() if k not in ("randomize", "track", "speed_limit_kph")}
    env = make_env({**base, "track": track, "speed_limit_kph": float(speed_kph)})
    acc = [0.0, 0, 0.0]

    def record(step) -> None:
        e = float(step.info["lateral_error"])
        acc[0] += e * e
        acc[1] += 1
        acc[2] = max(acc[2], abs(e))

    episode = rollout(env, controller, seed=int(seed), on_step=record, max_steps=max_steps)
    env.close()
    return {"rms_lateral_m": math.sqrt(acc[0] / max(acc[1], 1)), "max_lateral_m": acc[2],
            "completed": bool(episode.completed), "sq": acc[0], "steps": acc[1],
            "reward": float(episode.total_reward)}


def _run_job(i: int) -> Dict[str, Any]:
    return _drive_road(*_JOBS[i])


def _drive(controller, roads: Sequence[tuple], max_steps: Optional[int], workers: int = 1) -> List[Dict[str, Any]]:
    """:func:`_drive_road` for each ``(config, seed, speed_kph)`` of ``roads``, in that order. With
    ``workers`` > 1 (and ``fork``, Linux) the roads are driven by that many forked processes, the
    slowest first; each road's episode, and so every figure, is the same as in one process."""
    import multiprocessing as mp

    jobs = [(controller, config, seed, speed, max_steps) for config, seed, speed in roads]
    workers = min(int(workers), len(jobs))
    if workers <= 1 or "fork" not in mp.get_all_start_methods():
        return [_drive_road(*job) for job in jobs]
    _JOBS[:] = jobs
    try:
        order = sorted(range(len(jobs)), key=lambda i: -1.0 / jobs[i][3])  # the slowest roads first
        with mp.get_context("fork").Pool(workers) as workers_pool:
            done = workers_pool.map(_run_job, order, chunksize=1)
    finally:
        _JOBS.clear()
    out: List[Dict[str, Any]] = [{}] * len(jobs)
    for i, result in zip(order, done):
        out[i] = result
    return out


def pool(roads: Sequence[Mapping[str, Any]]) -> Dict[str, float]:
    """:func:`validate`'s figures over the roads of :func:`_drive`: RMS over all their steps, the peak."""
    n = sum(r["steps"] for r in roads)
    return {"rms_lateral_m": math.sqrt(sum(r["sq"] for r in roads) / max(n, 1)),
            "max_lateral_m": max((r["max_lateral_m"] for r in roads), default=0.0),
            "mean_step_reward": sum(r["reward"] for r in roads) / max(n, 1),
            "completed": sum(r["completed"] for r in roads) / max(len(roads), 1), "steps": n}


def validation_reward() -> Dict[str, Any]:
    """The reward keys of the env's default config, which :func:`validate`'s ``mean_step_reward`` is
    measured under. Sidecars record them (``validation_reward``), so a learning curve measured under
    another reward is known as such (:func:`train.curves.rank_check`). The near-limit turn scale's two
    keys count only when it is on (``reward_lateral_turn_scale_m`` > 0): off, the reward is the one
    before they existed, to the last bit, and so are the curves recorded then."""
    from envs.config import ENV_CONFIG

    keys = {k: v for k, v in ENV_CONFIG.defaults().items() if k.startswith("reward_")}
    if not keys["reward_lateral_turn_scale_m"]:
        del keys["reward_lateral_turn_scale_m"], keys["reward_turn_window_m"]
    return keys


def validate(controller, config: Optional[Mapping[str, Any]] = None, seeds: Sequence[int] = VALIDATION_SEEDS,
             speeds_kph: Sequence[float] = VALIDATION_SPEEDS_KPH, max_steps: Optional[int] = None,
             workers: int = 1) -> Dict[str, float]:
    """Tracking metrics of ``controller`` on the validation roads (deterministic): the roads of reset
    ``seeds`` at ``speeds_kph``, under the env's defaults with ``config`` on top (its ``randomize`` and
    ``speed_limit_kph`` ignored; its ``track`` a redrawn one, ``random`` by default).

    Returns ``rms_lateral_m`` (over all steps of all episodes), ``max_lateral_m``,
    ``mean_step_reward``, ``completed`` (fraction) and ``steps``. ``max_steps`` cuts each episode
    (smoke tests; a cut episode does not count as completed). ``workers``: processes driving the
    roads at once (:func:`_drive`; the figures do not depend on it).
    """
    return pool(_drive(controller, [(config, seed, speed) for seed, speed in zip(seeds, speeds_kph)], max_steps,
                       workers))


def validate_roads(controller, max_steps: Optional[int] = None, workers: int = 1) -> List[Dict[str, Any]]:
    """Per road, ``rms_lateral_m``, ``max_lateral_m`` and ``completed`` of ``controller`` on the
    validation roads (the first ``len(VALIDATION_SEEDS)``, which :func:`pool` turns into
    :func:`validate`'s figures), then the gentle roads (:data:`GENTLE_CONFIG`), the circuit-like
    one (:data:`CIRCUIT_LIKE_CONFIG`) and the straight-and-arc ones (:data:`STRAIGHT_ARC_CONFIG`),
    :data:`EXPERT_RATIO_ROADS` in all; the input of :func:`expert_ratio`."""
    roads = ([(None, seed, speed) for seed, speed in zip(VALIDATION_SEEDS, VALIDATION_SPEEDS_KPH)]
             + [(GENTLE_CONFIG, seed, speed) for seed, speed in zip(GENTLE_SEEDS, GENTLE_SPEEDS_KPH)]
             + [(CIRCUIT_LIKE_CONFIG, seed, speed) for seed, speed in zip(CIRCUIT_LIKE_SEEDS, CIRCUIT_LIKE_SPEEDS_KPH)]
             + [(STRAIGHT_ARC_CONFIG, seed, speed) for seed, speed in zip(STRAIGHT_ARC_SEEDS, STRAIGHT_ARC_SPEEDS_KPH)])
    return _drive(controller, roads, max_steps, workers)


def expert_ratio(roads: Sequence[Mapping[str, float]], expert: Sequence[Mapping[str, float]]) -> float:
    """The worst road's ratio to the expert: ``max_i max(rms_i / rms_i^expert, max_i / max_i^expert)``
    over :func:`validate_roads`' roads, ``inf`` if any road is not completed. Below 1 only when the
    policy beats the expert on every road on both figures (the goal of docs/learning.md); the expert
    itself scores exactly 1."""
    if len(roads) != len(expert):
        raise ValueError(f"{len(roads)} roads against the expert's {len(expert)}")
    worst = 0.0
    for r, e in zip(roads, expert):
        if not r["completed"]:
            return math.inf
        for key in ("rms_lateral_m", "max_lateral_m"):
            worst = max(worst, r[key] / e[key] if e[key] > 0 else (1.0 if r[key] == 0 else math.inf))
    return worst


def validate_turns(controller, max_steps: Optional[int] = None, workers: int = 1,
                   check: bool = True) -> List[Dict[str, Any]]:
    """Per road, as :func:`validate_roads`: the validation roads (the first ``len(VALIDATION_SEEDS)``),
    the near-limit turns (:data:`TURN_CONFIG`, each validation seed at each of :data:`TURN_SPEEDS_KPH`;
    :data:`TURN_RATIO_ROADS` roads so far), then, with ``check``, the tight-turn check's roads at a
    0.2 s delay (:func:`validate_tight`'s). The input of :func:`turn_ratio`."""
    roads = ([(None, seed, speed) for seed, speed in zip(VALIDATION_SEEDS, VALIDATION_SPEEDS_KPH)]
             + [(TURN_CONFIG, seed, speed) for speed in TURN_SPEEDS_KPH for seed in VALIDATION_SEEDS]
             + (_tight_roads(VALIDATION_SEEDS) if check else []))
    return _drive(controller, roads, max_steps, workers)


def turn_ratio(roads: Sequence[Mapping[str, float]], expert: Sequence[Mapping[str, float]]) -> float:
    """The geometric mean, over the first ``len(expert)`` roads of :func:`validate_turns`, of each road's
    worse ratio to the expert, ``max(rms_i / rms_i^expert, max_i / max_i^expert)``; ``inf`` if any of
    ``roads`` (the 0.2 s check's included, which take no ratio) is not completed. Unlike
    :func:`expert_ratio`'s worst road, the mean moves with every road: a policy far below the expert on
    the validation roads is ranked by how it takes the near-limit turns (docs/learning.md)."""
    if not expert:
        raise ValueError("the expert's figures are on no road: the turn ratio needs at least one")
    if len(roads) not in (len(expert), len(expert) + len(VALIDATION_SEEDS)):
        raise ValueError(f"{len(roads)} roads against the expert's {len(expert)}: expected {len(expert)} or, "
                         f"with the 0.2 s check's, {len(expert) + len(VALIDATION_SEEDS)}")
    if not all(r["completed"] for r in roads):
        return math.inf
    logs = []
    for r, e in zip(roads, expert):
        worst = 0.0
        for key in ("rms_lateral_m", "max_lateral_m"):
            ratio = r[key] / e[key] if e[key] > 0 else (1.0 if r[key] == 0 else math.inf)
            if math.isnan(ratio) or ratio == math.inf:  # a NaN figure, or a loss where the expert has none
                return math.inf
            worst = max(worst, ratio)
        logs.append(math.log(worst) if worst > 0 else -math.inf)
    return math.exp(sum(logs) / len(logs))


def validate_tight(controller, max_steps: Optional[int] = None, workers: int = 1) -> Dict[str, float]:
    """:func:`validate` on the tight-turn roads (:data:`TIGHT_TURN_CONFIG`, the validation seeds, all at
    :data:`TIGHT_TURN_SPEED_KPH`); the same metrics."""
    return pool(_drive(controller, _tight_roads(VALIDATION_SEEDS), max_steps, workers))


def _tight_roads(seeds: Sequence[int]) -> List[tuple]:
    """The tight-turn plant's roads (:data:`TIGHT_TURN_CONFIG` at :data:`TIGHT_TURN_SPEED_KPH`) on ``seeds``."""
    return [(TIGHT_TURN_CONFIG, seed, TIGHT_TURN_SPEED_KPH) for seed in seeds]


def validate_tight_roads(controller, max_steps: Optional[int] = None, workers: int = 1) -> List[Dict[str, Any]]:
    """Per road (``rms_lateral_m``, ``max_lateral_m``, ``completed`` and the sums :func:`pool` needs), the
    :data:`TIGHT_TURN_ROADS` roads of the tight-turn requirement: the tight-turn plant on each of
    :data:`TIGHT_TURN_SEEDS`, the validation seeds first, so that ``pool(roads[:len(VALIDATION_SEEDS)])``
    is :func:`validate_tight`'s figure; then the right-angle turns, :data:`CORNERS_CONFIG` on each of
    :data:`CORNERS_SEEDS` at :data:`TIGHT_TURN_SPEED_KPH`. The input of :func:`tight_turns_left`."""
    corners = [(CORNERS_CONFIG, seed, TIGHT_TURN_SPEED_KPH) for seed in CORNERS_SEEDS]
    return _drive(controller, _tight_roads(TIGHT_TURN_SEEDS) + corners, max_steps, workers)


def tight_turns_left(roads: Sequence[Mapping[str, Any]], expert: Sequence[Mapping[str, Any]]) -> int:
    """How many of :func:`validate_tight_roads`' roads the expert completes and ``roads`` do not. At a
    0.2 s delay in turns near the car's limit the expert itself leaves some roads (one of the 20), which
    no policy is asked to complete; a road a correction leaves where the expert stays on is the
    failure the requirement refuses."""
    if len(roads) != len(expert):
        raise ValueError(f"{len(roads)} tight-turn roads against the expert's {len(expert)}")
    return sum(1 for r, e in zip(roads, expert) if e["completed"] and not r["completed"])


class RunLog:
    """The ``log`` a trainer's command line passes: prints each line and notes when the run began. Every
    trainer logs its ``[1/4]`` line once its arguments are checked, and no line before it starts so, so
    a ``ValueError`` raised after that (bad data on disk, a failure in training) is reported as the
    run's failure (status 1), not as a usage error (status 2, with the usage line)."""

    def __init__(self) -> None:
        self.started = False

    def __call__(self, line: str) -> None:
        self.started = self.started or str(line).startswith("[1/4]")
        print(line, flush=True)


def machine() -> Dict[str, Any]:
    """What a run ran on, for the sidecar: the CPU's model name (Linux's ``/proc/cpuinfo``, else
    :func:`platform.processor`, else the architecture), the SIMD level torch's kernels use, the
    cores this process may use and the platform. Two machines can round some library kernels
    differently, so a run need not reproduce to the last bit across them (docs/learning.md)."""
    import torch

    cpu = ""
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next((line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")), "")
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return {"cpu": cpu or platform.processor() or platform.machine(), "simd": torch.backends.cpu.get_cpu_capability(),
            "cores": cores, "platform": platform.platform()}


def versions() -> Dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch
    return {"python": platform.python_version(), "numpy": np.__version__, "torch": torch.__version__,
            "stable_baselines3": stable_baselines3.__version__, "gymnasium": gymnasium.__version__}


def save_model(policy, weights: os.PathLike, meta: Mapping[str, Any]) -> Dict[str, Any]:
    """Write ``policy.state_dict()`` weights-only to ``weights`` (.pt) and ``meta`` + its SHA-256 beside it (.json).

    Both are atomic renames; the sidecar goes last and names the weights' hash, so a kill between the
    two leaves a pair that :func:`agents.learned.load_model` refuses rather than a silent mismatch.
    Returns the sidecar written.
    """
    import torch
    from agents.learned import MODEL_FORMAT

    weights = Path(weights)
    if weights.parent.is_dir():
        remove_stale_temporaries(weights.parent)  # left by a write that was killed
    buf = io.BytesIO()
    torch.save({k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}, buf)
    data = buf.getvalue()
    sidecar = {"format": MODEL_FORMAT, **meta, "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data),
               "saved_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    atomic_write(weights, lambda fh: fh.write(data), binary=True)
    text = json.dumps(sidecar, indent=1, default=_jsonable) + "\n"
    atomic_write(weights.with_suffix(".json"), lambda fh: fh.write(text))
    return sidecar


def _jsonable(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def policy_meta(agent: str, model, env_shape: Sequence[int], **extra: Any) -> Dict[str, Any]:
    """The architecture part of a model's sidecar, from an SB3 ``PPO``."""
    arch = model.policy.net_arch
    pi = list(arch["pi"]) if isinstance(arch, dict) else list(arch)
    vf = list(arch["vf"]) if isinstance(arch, dict) else list(arch)
    act = "relu" if model.policy.activation_fn.__name__ == "ReLU" else "tanh"
    return {"agent": agent, "net_arch": pi, "vf_arch": vf, "activation": act,
            "observation_shape": list(model.observation_space.shape), "env_observation_shape": list(env_shape),
            "ppo_kwargs": {"use_sde": bool(model.use_sde)}, **extra}


class Stopwatch:
    """Wall and CPU time since construction (s)."""

    def __init__(self) -> None:
        self.wall0, self.cpu0 = time.perf_counter(), time.process_time()

    def read(self) -> Dict[str, float]:
        return {"wall_s": time.perf_counter() - self.wall0, "cpu_s": time.process_time() - self.cpu0}
