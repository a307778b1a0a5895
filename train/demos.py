"""Expert demonstrations as a Minari dataset: the clothoid controller driving the training env.

``python -m train demos [--episodes N] [--seed S] [--noise STD] [--noise-tau S] [--max-steps T]
[--out DIR] [--dataset-id ID]``

Episode ``i`` is ``env.reset(seed=seed * 1000 + i)`` of the training env (:mod:`train.common`: a
random road and plant each reset). Each step the expert's action ``ctrl.action(info["state"], obs)``
is the *label*. With ``--noise STD > 0`` the env is driven by the label plus an AR(1) Gaussian noise
(std in action units, correlation time ``--noise-tau``; applied action clipped to [-1, 1]), DART
style, so the data covers states just off the expert's line too.

The dataset (Minari, HDF5; no jax needed) lives in ``DIR/<dataset id>``; read it with
:func:`load_demos` (or ``MINARI_DATASETS_PATH=DIR`` and ``minari.load_dataset(ID)``). Per episode of
T steps: ``observations`` (T + 1, 59) float32, ``actions`` (T, 1) float32 (the expert's labels),
``rewards``, ``terminations``, ``truncations`` (T,), and ``infos``: ``applied_action`` (the action
the env received), ``lateral_error`` (m) and ``episode_seed`` (the reset seed), each T + 1 long.
``dataset.recover_environment()`` rebuilds the training env (its track generator, speed limits and
plant ranges); ``reset(seed=episode_seed)`` then gives the episode's exact road, plant and speed
limit. The same command writes the same data. The dataset is built in a staging folder and renamed
into place, so an interrupted run never leaves a dataset that looks whole.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from train.common import SEED_STRIDE, make_env, train_env_config

DEFAULT_OUT = "results/minari"
DATASET_ID = "lane-following/clothoid-expert-v0"
EXPERT = "clothoid"
MAX_EPISODES = 10_000


@contextmanager
def _minari_root(root: os.PathLike):
    """Point Minari's dataset folder at ``root`` for the duration (it reads ``MINARI_DATASETS_PATH``)."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = os.fspath(Path(root).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


#: A dataset id: Minari's ``(namespace/)name-v(version)``, the version required, each part of word
#: characters and ``-`` (so the id cannot leave the root folder it is written under).
_DATASET_ID = re.compile(r"(?:[-\w]+/)*[-\w]+-v\d+")


def check_dataset_id(dataset_id: str) -> str:
    """``dataset_id`` if it is a Minari id (``namespace/name-vN``), else ``ValueError`` naming it."""
    if not isinstance(dataset_id, str) or not _DATASET_ID.fullmatch(dataset_id):
        raise ValueError(f"dataset id {dataset_id!r} is not of the form (namespace/)name-v(version), e.g. {DATASET_ID}")
    return dataset_id


def collect_episodes(episodes: int, seed: int = 0, noise: float = 0.05, noise_tau_s: float = 0.5,
                     max_steps: Optional[int] = None, config: Optional[Mapping[str, Any]] = None,
                     progress: bool = False) -> List[Dict[str, Any]]:
    """Roll out the clothoid expert on the training env; one dict of arrays per episode (the format above)."""
    from tqdm.auto import tqdm

    from agents import make_controller, rollout

    if not 1 <= int(episodes) <= MAX_EPISODES:
        raise ValueError(f"episodes must be in [1, {MAX_EPISODES}], got {episodes!r}")
    if not (np.isfinite(noise) and 0.0 <= noise <= 1.0):
        raise ValueError(f"noise must be in [0, 1] (action units), got {noise!r}")
    if not (np.isfinite(noise_tau_s) and 0.0 < noise_tau_s <= 100.0):
        raise ValueError(f"noise_tau_s must be in (0, 100] s, got {noise_tau_s!r}")
    if max_steps is not None and int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps!r}")
    env = make_env(train_env_config(config))
    expert = make_controller(EXPERT)
    rng = np.random.default_rng(seed)
    dt = 1.0 / env.unwrapped.config["policy_frequency"]
    rho = float(np.exp(-dt / noise_tau_s))
    out = []
    for i in tqdm(range(int(episodes)), desc="demos", unit="episode", disable=not progress):
        ep_seed = int(seed) * SEED_STRIDE + i
        obs_l, act_l, app_l, rew_l, term_l, trunc_l, err_l = [], [], [], [], [], [], []
        state = [0.0]

        def perturb(action, obs):
            if noise <= 0.0:
                return action
            state[0] = rho * state[0] + noise * np.sqrt(1.0 - rho * rho) * rng.standard_normal()
            return np.clip(action + state[0], -1.0, 1.0).astype(np.float32)

        def record(step) -> None:
            obs_l.append(step.observation)
            act_l.append(step.action)
            app_l.append(np.asarray(step.applied, dtype=np.float32).reshape(1))
            rew_l.append(step.reward)
            term_l.append(step.terminated)
            trunc_l.append(step.truncated)
            err_l.append(float(step.info["lateral_error"]))

        episode = rollout(env, expert, seed=ep_seed, on_step=record, perturb=perturb, max_steps=max_steps)
        n = episode.steps
        out.append({
            "seed": ep_seed,
            "observations": np.asarray(obs_l + [episode.final_observation], dtype=np.float32),
            "actions": np.asarray(act_l, dtype=np.float32).reshape(n, 1),
            "rewards": np.asarray(rew_l, dtype=np.float64),
            "terminations": np.asarray(term_l, dtype=bool),
            "truncations": np.asarray(trunc_l, dtype=bool),
            "infos": {"applied_action": np.concatenate([np.zeros((1, 1), np.float32), np.asarray(app_l)]),
                      "lateral_error": np.asarray([float(episode.reset_info["lateral_error"])] + err_l),
                      "episode_seed": np.full(n + 1, ep_seed, dtype=np.int64)},
        })
    env.close()
    return out


def _remove_stale_folders(out: Path, final: Path) -> None:
    """Delete the staging and old-dataset folders that a killed :func:`write_dataset` left behind
    (those of processes that no longer run)."""
    import re

    from eval.io import process_alive

    for folder, pattern in ((out, r"^\.staging-(\d+)-"), (final.parent, rf"^\.old-{re.escape(final.name)}-(\d+)$")):
        for p in (folder.glob(".*") if folder.is_dir() else ()):
            m = re.match(pattern, p.name)
            if m and p.is_dir() and int(m.group(1)) != os.getpid() and not process_alive(int(m.group(1))):
                shutil.rmtree(p, ignore_errors=True)


def write_dataset(episodes: List[Dict[str, Any]], out: os.PathLike = DEFAULT_OUT, dataset_id: str = DATASET_ID,
                  config: Optional[Mapping[str, Any]] = None, description: str = "") -> Path:
    """Write ``episodes`` as the Minari dataset ``dataset_id`` under ``out``; returns its folder.

    Built in a staging folder beside it and renamed into place (an existing dataset of that id is replaced).
    """
    import warnings

    import minari
    from minari.data_collector import EpisodeBuffer

    check_dataset_id(dataset_id)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    final = out / dataset_id
    _remove_stale_folders(out, final)
    staging = Path(tempfile.mkdtemp(prefix=f".staging-{os.getpid()}-", dir=out))
    try:
        env = make_env(train_env_config(config))
        buffers = [EpisodeBuffer(id=i, seed=ep["seed"], observations=ep["observations"], actions=ep["actions"],
                                 rewards=list(ep["rewards"]), terminations=list(ep["terminations"]),
                                 truncations=list(ep["truncations"]), infos=ep["infos"])
                   for i, ep in enumerate(episodes)]
        with _minari_root(staging), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # minari's reminders about optional metadata
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env, algorithm_name="clothoid tracking controller (expert)",
                author="clothoid-lateral-control", code_permalink="train/demos.py", author_email="n/a",
                description=description or "The clothoid expert on random roads with a randomized plant; actions "
                                           "are the expert's labels, infos/applied_action what the env received.")
        env.close()
        final.parent.mkdir(parents=True, exist_ok=True)
        old = None
        if final.exists():
            old = final.with_name(f".old-{final.name}-{os.getpid()}")
            os.replace(final, old)
        os.replace(staging / dataset_id, final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return final


class DemosMissing(ValueError):
    """No dataset of that id under the root folder (not even a partial one): ``python -m train bc``
    writes one then; any other failure to read a dataset is a plain ``ValueError``."""


def load_demos(out: os.PathLike = DEFAULT_OUT, dataset_id: str = DATASET_ID):
    """The Minari dataset ``dataset_id`` under ``out``.

    :class:`DemosMissing` (a ``ValueError`` naming the command that writes it) if ``out`` holds no
    folder of that id; ``ValueError`` naming the folder if it holds one that Minari cannot read (a
    partial or corrupt dataset is never taken for a missing one, so nothing overwrites it).
    """
    import minari

    check_dataset_id(dataset_id)
    folder = Path(out) / dataset_id
    if not folder.exists():
        raise DemosMissing(f"no Minari dataset {dataset_id!r} in {os.fspath(out)!r}; write it with "
                           f"`python -m train demos --out {os.fspath(out)}`")
    try:
        with _minari_root(out):
            return minari.load_dataset(dataset_id)
    except Exception as exc:  # Minari's and h5py's errors: ValueError, OSError, KeyError, JSON errors
        raise ValueError(f"{os.fspath(folder)!r} is not a Minari dataset that can be read ({type(exc).__name__}: "
                         f"{exc}); write it anew with `python -m train demos --out {os.fspath(out)}` or move it "
                         f"away") from None


def dataset_arrays(dataset, observation_shape: Optional[tuple] = None, action_space=None) -> Dict[str, np.ndarray]:
    """All steps of a dataset as ``observations`` (N, D) and ``actions`` (N, 1) (the final observations dropped).

    ``ValueError`` naming the dataset and episode if an episode's arrays are not of those shapes
    (``observation_shape``, when given, is the (D,) expected), hold a non-finite number, or hold an
    action outside ``action_space`` (a ``Box``; default: the dataset's own).
    """
    name = getattr(getattr(dataset, "spec", None), "dataset_id", "the dataset")
    space = action_space if action_space is not None else getattr(dataset, "action_space", None)
    lo, hi = (np.asarray(space.low), np.asarray(space.high)) if space is not None and hasattr(space, "low") else (-1.0, 1.0)
    obs, act = [], []
    for ep in dataset.iterate_episodes():
        o, a = np.asarray(ep.observations), np.asarray(ep.actions)
        where = f"dataset {name!r}, episode {ep.id}"
        if o.ndim != 2 or a.size != len(o) - 1 or (observation_shape is not None and o.shape[1:] != tuple(observation_shape)):
            want = f"(T + 1, {', '.join(map(str, observation_shape))})" if observation_shape is not None else "(T + 1, D)"
            raise ValueError(f"{where}: observations of shape {o.shape} and actions of shape {a.shape}; "
                             f"expected {want} and (T, 1)")
        if not (np.issubdtype(o.dtype, np.number) and np.issubdtype(a.dtype, np.number)):
            raise ValueError(f"{where}: observations and actions must be numbers, got {o.dtype} and {a.dtype}")
        if not (np.all(np.isfinite(o)) and np.all(np.isfinite(a))):
            raise ValueError(f"{where}: a NaN or infinite value in its observations or actions")
        if np.any(a < lo) or np.any(a > hi):
            raise ValueError(f"{where}: an action outside the action space [{np.min(lo):g}, {np.max(hi):g}] "
                             f"(from {a.min():g} to {a.max():g})")
        obs.append(o[:-1])
        act.append(a.reshape(-1, 1))
    if not obs:
        raise ValueError(f"dataset {name!r} has no episode")
    return {"observations": np.concatenate(obs).astype(np.float32), "actions": np.concatenate(act).astype(np.float32)}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--episodes", type=int, default=24, metavar="N", help="default: 24")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="default: 0")
    parser.add_argument("--noise", type=float, default=0.05, metavar="STD",
                        help="std of the AR(1) action noise that drives the env (action units); default: 0.05")
    parser.add_argument("--noise-tau", type=float, default=0.5, metavar="S", help="its correlation time; default: 0.5 s")
    parser.add_argument("--max-steps", type=int, default=None, metavar="T", help="cut each episode after T steps")
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"Minari root folder; default: {DEFAULT_OUT}")
    parser.add_argument("--dataset-id", default=DATASET_ID, metavar="ID", help=f"default: {DATASET_ID}")
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    try:
        check_dataset_id(args.dataset_id)  # before minutes of episodes
        episodes = collect_episodes(args.episodes, args.seed, args.noise, args.noise_tau, args.max_steps, progress=True)
    except ValueError as exc:
        args.parser.error(str(exc))
    path = write_dataset(episodes, args.out, args.dataset_id)
    steps = sum(len(ep["actions"]) for ep in episodes)
    print(f"wrote {path}: {len(episodes)} episodes, {steps} steps")
    return 0
