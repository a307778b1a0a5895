"""PPO for ``lane-following-v0``, started from the clothoid expert by behaviour cloning.

``python -m train ppo [--timesteps N] [--bc-epochs E] [--demos FILE] [--n-envs K] [--seed S]
[--out models/ppo_lane_following.zip] [--set key=value ...]``

One pass, top to bottom (:func:`train`):

1. **Demonstrations**: load ``--demos FILE`` (:mod:`train.demos` format) or roll out the clothoid
   expert now (``demo_*`` settings; DART-style action noise so the data covers states just off the
   expert's line; the labels are always the expert's own actions).
   The ``"random"`` roads of every step (demos, DAgger, PPO) have arcs of radius ``random_radius_m``,
   down to near the car's limit (L / tan(delta_max) = 5.6 m): the default env's 8 m would leave the
   tightest turns of the held-out ``"paper"`` track (5.95 m) outside the training data.
2. **Behaviour cloning**: regress the mean of SB3's Gaussian policy on the expert actions (MSE), and
   the value head on the demos' discounted returns (cheap, and it keeps PPO's first advantages
   meaningful instead of noise from a random critic). Then set the policy's log-std to a small
   ``log_std_init``: at 100 Hz the reward charges every change of command (``w_rate``), so broad
   white exploration noise would swamp the signal. By default the noise is gSDE (state-dependent,
   re-drawn once per rollout), which is smooth along a trajectory.
2b. **DAgger** (``dagger_rounds``): the cloned policy drives ``dagger_episodes`` new random roads, the
   expert (reset per episode and stepped along the learner's trajectory) labels every visited state,
   the data is added to the aggregate and BC re-fits on all of it (``dagger_bc_epochs``). This covers
   the states the learner's own errors lead to, which the expert's demos never visit. Off by default
   (``dagger_rounds=0``): the cloned policy's action error on its own states is already that of its
   training data (~3e-5), and 3 rounds of 12 episodes made the held-out ``"paper"`` track worse (max
   |lateral error| 0.15-0.19 m against 0.11-0.12 m, RMS 0.026-0.046 m against 0.020-0.029 m, after BC)
   at +230 s; they helped a little on the double lane change and Norisring.
3. **PPO fine-tuning** on the ``"random"`` track (a new road each reset) with a speed limit drawn
   uniformly from ``speed_range_kph`` each episode (:class:`RandomSpeedLimit`), ``n_envs`` envs in a
   ``DummyVecEnv`` (the env steps in ~40 µs, so processes would cost more than they save; ``--set
   vec_env=subproc`` for a ``SubprocVecEnv``). The observation stays that of the evaluation env:
   policy_frequency 100 (the delay-pipe entries depend on it), and a ``--set`` that changes the
   observation's shape is refused.
4. **Save** the SB3 model atomically, and beside it a JSON sidecar (``<out>.json``): the command, the
   config, the training curve (per rollout of ``n_steps * n_envs`` steps: the mean return and
   completed share of the episodes that ended in it, often none, as an episode is 4000-9000 steps;
   and the mean reward per step, the comparable figure, as returns scale with a road's length and
   speed), the behaviour-cloning losses, the DAgger rounds, and a quick deterministic check on the
   ``"paper"`` track after BC (and DAgger) and after PPO.

Deterministic for a seed: ``torch.manual_seed``/SB3's ``set_random_seed``, env seeds ``seed + i``, one
torch thread. Every setting is a :class:`TrainConfig` field; ``--set key=value`` sets a field, or an
env config key (``LaneFollowingEnv.default_config``) for the training env. The trained model drives
the comparison as ``make_controller("ppo")`` (:class:`agents.ppo.PPOController`).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from eval.io import atomic_write
from eval.plan import parse_value
from train import demos as demos_mod

DEFAULT_OUT = "models/ppo_lane_following.zip"
#: Env config keys that training may not change: the comparison sets them, or they change the
#: meaning of the observation the model reads.
FIXED_ENV_KEYS = ("track", "speed_limit_kph", "policy_frequency", "simulation_frequency")
#: Env config keys that a :class:`TrainConfig` field sets.
FIELD_ENV_KEYS = {"random_min_radius_m": "random_radius_m", "random_max_radius_m": "random_radius_m"}


@dataclass
class TrainConfig:
    """Every setting of a training run (``--set key=value`` changes one)."""

    timesteps: int = 400_000          # PPO environment steps (0: behaviour cloning only)
    bc_epochs: int = 20               # passes over the demonstrations
    demos: Optional[str] = None       # demos .npz; None: generate with the demo_* settings
    n_envs: int = 8
    seed: int = 0
    out: str = DEFAULT_OUT
    vec_env: str = "dummy"            # "dummy" or "subproc"
    torch_threads: int = 1
    # (1) demonstrations, when generated
    demo_episodes: int = 24
    demo_track: str = "random"
    demo_speeds_kph: Tuple[float, ...] = (10.0, 15.0, 20.0)
    demo_noise: float = 0.05          # std of the injected action noise (action units)
    demo_noise_tau_s: float = 0.5     # its correlation time (AR(1))
    demo_max_steps: Optional[int] = None
    random_radius_m: Tuple[float, float] = (5.8, 60.0)  # arc radii of the "random" roads (all steps)
    # (2) behaviour cloning
    bc_batch_size: int = 256
    bc_learning_rate: float = 1e-3
    bc_value: bool = True             # also fit the value head to the demos' discounted returns
    # (2b) DAgger
    dagger_rounds: int = 0            # off by default: 3 rounds of 12 measured worse on "paper" (see 2b)
    dagger_episodes: int = 12         # learner episodes per round (speeds cycle demo_speeds_kph)
    dagger_bc_epochs: int = 5         # BC epochs over the aggregate after each round
    # (3) PPO
    train_track: str = "random"
    speed_range_kph: Tuple[float, float] = (8.0, 22.0)
    net_arch: Tuple[int, ...] = (64, 64)
    learning_rate: float = 1e-5        # small: BC already drives well; larger rates drift off it
    n_steps: int = 1024
    batch_size: int = 1024
    n_epochs: int = 5
    gamma: float = 0.99               # horizon ~1 s at 100 Hz
    gae_lambda: float = 0.95
    clip_range: float = 0.1
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: Optional[float] = 0.02
    use_sde: bool = True
    sde_sample_freq: int = -1         # -1: one noise draw per rollout
    log_std_init: float = -5.5        # set after BC
    # (4) the quick check
    eval_track: str = "paper"
    eval_speeds_kph: Tuple[float, ...] = (10.0, 15.0, 20.0)
    env_overrides: Dict[str, Any] = field(default_factory=dict)


# --------------------------------------------------------------------------------------------------
# configuration from the command line
# --------------------------------------------------------------------------------------------------
def _coerce(name: str, value: Any, default: Any) -> Any:
    """``value`` in the type of the field's default (lists become tuples); ``ValueError`` if it cannot be."""
    if default is None or value is None:
        return value
    try:
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise TypeError
            return value
        if isinstance(default, int):
            if isinstance(value, bool) or not float(value).is_integer():
                raise TypeError
            return int(value)
        if isinstance(default, float):
            if isinstance(value, bool):
                raise TypeError
            return float(value)
        if isinstance(default, tuple):
            return tuple(type(default[0])(v) for v in value) if default else tuple(value)
        if isinstance(default, str):
            return str(value)
    except (TypeError, ValueError):
        raise ValueError(f"--set {name}={value!r}: expected a value like {default!r}") from None
    return value


def apply_overrides(cfg: TrainConfig, items: Sequence[str]) -> TrainConfig:
    """``cfg`` with ``key=value`` items applied: a :class:`TrainConfig` field, or an env config key."""
    from envs.lane_following import LaneFollowingEnv

    fields = {f.name: f for f in dataclasses.fields(TrainConfig) if f.name != "env_overrides"}
    env_keys = LaneFollowingEnv.default_config()
    changes: Dict[str, Any] = {}
    env_overrides = dict(cfg.env_overrides)
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"bad --set {item!r}: expected key=value")
        value = parse_value(text)
        if key in fields:
            changes[key] = _coerce(key, value, getattr(cfg, key))
        elif key in FIELD_ENV_KEYS:
            raise ValueError(f"--set {key}: set the training field {FIELD_ENV_KEYS[key]} instead")
        elif key in FIXED_ENV_KEYS:
            raise ValueError(f"--set cannot set the env's {key!r}: the model must read the evaluation env's "
                             f"observation (use train_track / speed_range_kph for the track and speeds)")
        elif key in env_keys:
            env_overrides[key] = value
        else:
            raise ValueError(f"unknown --set key {key!r}; training keys: {', '.join(fields)}; "
                             f"or an env config key: {', '.join(k for k in env_keys if k not in FIXED_ENV_KEYS)}")
    return dataclasses.replace(cfg, **changes, env_overrides=env_overrides)


def check_config(cfg: TrainConfig) -> None:
    """``ValueError`` for a setting that cannot work, before anything runs."""
    import gymnasium as gym
    import envs

    if cfg.timesteps < 0 or cfg.bc_epochs < 0 or cfg.n_envs < 1 or cfg.n_steps < 2 or cfg.batch_size < 2:
        raise ValueError("timesteps and bc_epochs must be >= 0, n_envs >= 1, n_steps and batch_size >= 2")
    if cfg.dagger_rounds < 0 or cfg.dagger_episodes < 1 or cfg.dagger_bc_epochs < 0:
        raise ValueError("dagger_rounds and dagger_bc_epochs must be >= 0, dagger_episodes >= 1")
    if cfg.vec_env not in ("dummy", "subproc"):
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {cfg.vec_env!r}")
    lo, hi = cfg.speed_range_kph
    if not 0 < lo <= hi:
        raise ValueError(f"speed_range_kph must be (lo, hi) with 0 < lo <= hi, got {cfg.speed_range_kph!r}")
    if cfg.demos is not None and not Path(cfg.demos).is_file():
        raise ValueError(f"demos file {cfg.demos!r} does not exist; make one with `python -m train demos --out {cfg.demos}`")
    try:
        env = gym.make(envs.ENV_ID, config={**train_env_config(cfg), "track": cfg.train_track})
        ref = gym.make(envs.ENV_ID)
    except ValueError as exc:
        raise ValueError(f"bad training env config: {exc}") from None
    shape, ref_shape = env.observation_space.shape, ref.observation_space.shape
    env.close(), ref.close()
    if shape != ref_shape:
        raise ValueError(f"the training env's observation has shape {shape}, the evaluation env's {ref_shape}: "
                         f"the env overrides {cfg.env_overrides} change it")


# --------------------------------------------------------------------------------------------------
# the training env
# --------------------------------------------------------------------------------------------------
def train_env_config(cfg: TrainConfig) -> Dict[str, Any]:
    """The env config keys every training env gets (``env_overrides`` and the random roads' radii)."""
    lo, hi = cfg.random_radius_m
    return {**cfg.env_overrides, "random_min_radius_m": float(lo), "random_max_radius_m": float(hi)}


def _random_speed_limit_wrapper():
    import gymnasium as gym

    class RandomSpeedLimit(gym.Wrapper):
        """Draw the speed limit uniformly from ``speed_range_kph`` at each reset (seeded by the reset seed)."""

        def __init__(self, env, speed_range_kph: Tuple[float, float]):
            super().__init__(env)
            self.speed_range_kph = (float(speed_range_kph[0]), float(speed_range_kph[1]))
            self._rng = np.random.default_rng(0)

        def reset(self, *, seed=None, options=None):
            if seed is not None:
                self._rng = np.random.default_rng(seed)
            self.env.unwrapped.configure({"speed_limit_kph": float(self._rng.uniform(*self.speed_range_kph))})
            return self.env.reset(seed=seed, options=options)

    return RandomSpeedLimit


def make_env_fn(cfg: TrainConfig) -> Callable[[], Any]:
    """A thunk that builds one training env (picklable for ``SubprocVecEnv``)."""
    overrides, track, speeds = train_env_config(cfg), cfg.train_track, tuple(cfg.speed_range_kph)

    def thunk():
        import gymnasium as gym
        import envs
        env = gym.make(envs.ENV_ID, config={**overrides, "track": track, "speed_limit_kph": speeds[0]})
        return _random_speed_limit_wrapper()(env, speeds)

    return thunk


def make_vec_env(cfg: TrainConfig):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    fns = [make_env_fn(cfg) for _ in range(cfg.n_envs)]
    venv = SubprocVecEnv(fns) if cfg.vec_env == "subproc" else DummyVecEnv(fns)
    return VecMonitor(venv, info_keywords=("completed",))


# --------------------------------------------------------------------------------------------------
# (2) behaviour cloning
# --------------------------------------------------------------------------------------------------
def behaviour_cloning(model, data: Mapping[str, Any], cfg: TrainConfig, epochs: Optional[int] = None,
                      init_value: bool = True) -> Dict[str, Any]:
    """Fit the policy mean to the expert actions (and the value head to discounted returns) in place.

    ``epochs`` defaults to ``cfg.bc_epochs``; ``init_value`` first sets the critic's bias to the mean return.
    """
    import torch
    import torch.nn.functional as F

    policy = model.policy
    obs = torch.as_tensor(np.asarray(data["observations"], dtype=np.float32))
    act = torch.as_tensor(np.asarray(data["actions"], dtype=np.float32).reshape(-1, 1))
    ret = torch.as_tensor(demos_mod.discounted_returns(data["rewards"], data["episode_lengths"], cfg.gamma),
                          dtype=torch.float32)
    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    if init_value:
        with torch.no_grad():  # start the critic at the mean return (~1 / (1 - gamma)), not at 0
            policy.value_net.bias.fill_(float(ret.mean()))
    optimizer = torch.optim.Adam(params, lr=cfg.bc_learning_rate)
    generator = torch.Generator().manual_seed(cfg.seed)
    history: List[Dict[str, float]] = []
    policy.set_training_mode(True)
    for epoch in range(cfg.bc_epochs if epochs is None else epochs):
        sums = np.zeros(2)
        batches = torch.randperm(len(obs), generator=generator).split(cfg.bc_batch_size)
        for idx in batches:
            latent_pi, latent_vf = policy.mlp_extractor(policy.extract_features(obs[idx]))
            loss_pi = F.mse_loss(policy.action_net(latent_pi), act[idx])
            loss_v = F.mse_loss(policy.value_net(latent_vf).flatten(), ret[idx]) if cfg.bc_value else 0 * loss_pi
            optimizer.zero_grad()
            (loss_pi + loss_v).backward()  # disjoint parameters: the sum trains both heads independently
            optimizer.step()
            sums += (loss_pi.item(), loss_v.item())
        history.append({"epoch": epoch + 1, "action_mse": sums[0] / len(batches), "value_mse": sums[1] / len(batches)})
    policy.set_training_mode(False)
    with torch.no_grad():  # small exploration noise around the cloned mean
        policy.log_std.fill_(cfg.log_std_init)
    return {"epochs": history, "samples": int(len(obs))}


# --------------------------------------------------------------------------------------------------
# (2b) DAgger
# --------------------------------------------------------------------------------------------------
def _concat_demos(a: Mapping[str, Any], b: Mapping[str, Any]) -> Dict[str, Any]:
    """The episodes of ``a`` then those of ``b`` (the arrays of the demos format)."""
    return {k: np.concatenate([np.asarray(a[k]), np.asarray(b[k])]) for k in demos_mod.ARRAY_KEYS}


def dagger(model, data: Mapping[str, Any], cfg: TrainConfig, log: Callable[[str], None] = print):
    """``dagger_rounds`` rounds of: the learner drives, the expert labels, BC re-fits on the aggregate.

    Round ``r`` drives ``dagger_episodes`` episodes of ``demo_track`` from reset seeds
    ``seed + (r + 1) * 10_000 + i`` (roads the demos did not use). Returns the aggregate and per-round stats.
    """
    def learner(obs):
        return model.predict(obs, deterministic=True)[0]

    rounds = []
    for r in range(cfg.dagger_rounds):
        new = demos_mod.collect_demos(cfg.dagger_episodes, cfg.demo_track, cfg.demo_speeds_kph,
                                      cfg.seed + (r + 1) * 10_000, max_steps=cfg.demo_max_steps,
                                      env_overrides=train_env_config(cfg), driver=learner)
        done = int(np.sum(new["episode_completed"]))
        # how far the learner is from the expert on its own states, before the re-fit
        gap = float(np.mean((new["executed_actions"] - new["actions"]) ** 2))
        data = _concat_demos(data, new)
        bc = behaviour_cloning(model, data, cfg, epochs=cfg.dagger_bc_epochs, init_value=False)
        rounds.append({"round": r + 1, "steps": int(len(new["observations"])), "learner_completed": done,
                       "episodes": int(len(new["episode_lengths"])), "learner_vs_expert_mse": gap,
                       "aggregate_steps": int(len(data["observations"])), "bc_epochs": bc["epochs"]})
        log(f"      DAgger round {r + 1}: learner completed {done}/{cfg.dagger_episodes}, action MSE vs expert "
            f"{gap:.2e} on its own states; re-fit on {len(data['observations'])} steps")
    return data, rounds


# --------------------------------------------------------------------------------------------------
# (3) PPO, and the training curve
# --------------------------------------------------------------------------------------------------
def _curve_callback():
    from stable_baselines3.common.callbacks import BaseCallback

    class TrainingCurve(BaseCallback):
        """Per rollout: mean return of the episodes that ended in it, their completed share, mean step reward."""

        def __init__(self):
            super().__init__()
            self.rows: List[Dict[str, Any]] = []
            self._returns: List[float] = []
            self._completed: List[bool] = []
            self._reward_sum, self._reward_n = 0.0, 0

        def _on_step(self) -> bool:
            self._reward_sum += float(np.sum(self.locals["rewards"]))
            self._reward_n += len(self.locals["rewards"])
            for info in self.locals["infos"]:
                if "episode" in info:
                    self._returns.append(float(info["episode"]["r"]))
                    self._completed.append(bool(info.get("completed", False)))
            return True

        def _on_rollout_end(self) -> None:
            self.rows.append({
                "timesteps": int(self.num_timesteps),
                "episodes": len(self._returns),
                "mean_episode_return": float(np.mean(self._returns)) if self._returns else None,
                "completed_fraction": float(np.mean(self._completed)) if self._completed else None,
                "mean_step_reward": self._reward_sum / max(1, self._reward_n),
            })
            self._returns, self._completed, self._reward_sum, self._reward_n = [], [], 0.0, 0

    return TrainingCurve()


def make_model(cfg: TrainConfig, venv):
    from stable_baselines3 import PPO

    policy_kwargs = dict(net_arch=dict(pi=list(cfg.net_arch), vf=list(cfg.net_arch)), log_std_init=cfg.log_std_init)
    return PPO("MlpPolicy", venv, learning_rate=cfg.learning_rate, n_steps=cfg.n_steps, batch_size=cfg.batch_size,
               n_epochs=cfg.n_epochs, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
               ent_coef=cfg.ent_coef, vf_coef=cfg.vf_coef, max_grad_norm=cfg.max_grad_norm, target_kl=cfg.target_kl,
               use_sde=cfg.use_sde, sde_sample_freq=cfg.sde_sample_freq, policy_kwargs=policy_kwargs,
               seed=cfg.seed, device="cpu", verbose=0)


# --------------------------------------------------------------------------------------------------
# (4) a quick deterministic check, and saving
# --------------------------------------------------------------------------------------------------
def quick_check(model, cfg: TrainConfig) -> List[Dict[str, Any]]:
    """One deterministic episode per ``eval_speeds_kph`` on ``eval_track`` (seed 0)."""
    import gymnasium as gym

    import envs
    from agents import rollout
    from agents.ppo import PPOController

    out = []
    for speed in cfg.eval_speeds_kph:
        env = gym.make(envs.ENV_ID, config={**cfg.env_overrides, "track": cfg.eval_track, "speed_limit_kph": float(speed)})
        max_e = [0.0]

        def record(step) -> None:
            max_e[0] = max(max_e[0], abs(float(step.info["lateral_error"])))

        episode = rollout(env, PPOController.from_model(model), seed=0, on_step=record)
        out.append({"speed_kph": float(speed), "completed": episode.completed, "steps": episode.steps,
                    "return": episode.total_reward, "progress_m": float(episode.final_info["s"]),
                    "path_length_m": float(env.unwrapped.path.length), "max_abs_lateral_m": max_e[0]})
        env.close()
    return out


def sidecar_path(model_path: os.PathLike) -> Path:
    """``models/ppo_lane_following.zip`` -> ``models/ppo_lane_following.json``."""
    return Path(model_path).with_suffix(".json")


# --------------------------------------------------------------------------------------------------
# the whole run
# --------------------------------------------------------------------------------------------------
def train(cfg: TrainConfig, command: Optional[str] = None, log: Callable[[str], None] = print) -> Dict[str, Any]:
    """Run steps 1-4; returns the sidecar dict (also written beside ``cfg.out``)."""
    import torch
    import gymnasium
    import stable_baselines3
    from stable_baselines3.common.utils import set_random_seed

    check_config(cfg)
    out = Path(cfg.out if str(cfg.out).endswith(".zip") else f"{cfg.out}.zip")
    torch.set_num_threads(cfg.torch_threads)
    set_random_seed(cfg.seed)  # python, numpy, torch
    torch.manual_seed(cfg.seed)
    times: Dict[str, float] = {}
    t_start = time.perf_counter()

    # (1) demonstrations
    t0 = time.perf_counter()
    if cfg.demos:
        data = demos_mod.load_demos(cfg.demos)
        demo_source = {"file": str(cfg.demos), **{k: data["metadata"].get(k) for k in ("track", "speeds_kph", "seed", "noise", "noise_tau_s")}}
    else:
        log(f"[1/4] demonstrations: {cfg.demo_episodes} clothoid episodes on {cfg.demo_track!r}")
        data = demos_mod.collect_demos(cfg.demo_episodes, cfg.demo_track, cfg.demo_speeds_kph, cfg.seed,
                                       cfg.demo_noise, cfg.demo_max_steps, cfg.demo_noise_tau_s,
                                       env_overrides=train_env_config(cfg))
        demo_source = {"generated": True, "track": cfg.demo_track, "speeds_kph": list(cfg.demo_speeds_kph),
                       "seed": cfg.seed, "noise": cfg.demo_noise, "noise_tau_s": cfg.demo_noise_tau_s,
                       "episodes": cfg.demo_episodes}
    demo_source.update(steps=int(len(data["observations"])), episodes=int(len(data["episode_lengths"])),
                       expert_completed=int(np.sum(data["episode_completed"])))
    times["demos_s"] = time.perf_counter() - t0

    venv = make_vec_env(cfg)
    try:
        model = make_model(cfg, venv)
        if data["observations"].shape[1:] != venv.observation_space.shape:
            raise ValueError(f"the demos' observations have shape {data['observations'].shape[1:]}, "
                             f"the env's {venv.observation_space.shape}")

        # (2) behaviour cloning
        t0 = time.perf_counter()
        log(f"[2/4] behaviour cloning: {cfg.bc_epochs} epochs over {len(data['observations'])} steps")
        bc = behaviour_cloning(model, data, cfg) if cfg.bc_epochs > 0 else {"epochs": [], "samples": 0}
        if bc["epochs"]:
            log(f"      action MSE {bc['epochs'][-1]['action_mse']:.2e}, value MSE {bc['epochs'][-1]['value_mse']:.3g}")
        times["bc_s"] = time.perf_counter() - t0

        # (2b) DAgger
        t0 = time.perf_counter()
        rounds: List[Dict[str, Any]] = []
        if cfg.dagger_rounds > 0:
            log(f"[2b/4] DAgger: {cfg.dagger_rounds} rounds of {cfg.dagger_episodes} learner episodes on {cfg.demo_track!r}")
            data, rounds = dagger(model, data, cfg, log)
        times["dagger_s"] = time.perf_counter() - t0
        check_bc = quick_check(model, cfg) if cfg.eval_speeds_kph else []
        for r in check_bc:
            log(f"      after BC/DAgger on {cfg.eval_track} at {r['speed_kph']:g} km/h: completed {r['completed']}, "
                f"max |e| {r['max_abs_lateral_m']:.3f} m, return {r['return']:.0f}")

        # (3) PPO fine-tuning
        t0 = time.perf_counter()
        curve = _curve_callback()
        if cfg.timesteps > 0:
            log(f"[3/4] PPO: {cfg.timesteps} steps, {cfg.n_envs} envs, track {cfg.train_track!r}, "
                f"speed limits {cfg.speed_range_kph[0]:g}-{cfg.speed_range_kph[1]:g} km/h")
            model.learn(total_timesteps=cfg.timesteps, callback=curve, progress_bar=False)
        times["ppo_s"] = time.perf_counter() - t0
        check_ppo = quick_check(model, cfg) if cfg.eval_speeds_kph and cfg.timesteps > 0 else []
        for r in check_ppo:
            log(f"      after PPO on {cfg.eval_track} at {r['speed_kph']:g} km/h: completed {r['completed']}, "
                f"max |e| {r['max_abs_lateral_m']:.3f} m, return {r['return']:.0f}")

        # (4) save
        atomic_write(out, model.save, binary=True)
    finally:
        venv.close()
    times["total_s"] = time.perf_counter() - t_start
    sidecar = {
        "model": str(out), "command": command, "config": dataclasses.asdict(cfg),
        "observation_shape": list(model.observation_space.shape),
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
                     "gymnasium": gymnasium.__version__, "numpy": np.__version__},
        "demos": demo_source, "behaviour_cloning": bc, "dagger": rounds, "training_curve": curve.rows,
        "quick_check": {"track": cfg.eval_track, "after_bc": check_bc, "after_ppo": check_ppo},
        "times_s": times, "finished_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    text = json.dumps(sidecar, indent=2, default=str) + "\n"
    atomic_write(sidecar_path(out), lambda fh: fh.write(text))
    log(f"[4/4] saved {out} and {sidecar_path(out)} ({times['total_s']:.0f} s)")
    return sidecar


# --------------------------------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = TrainConfig()
    parser.add_argument("--timesteps", type=int, default=d.timesteps, metavar="N",
                        help=f"PPO environment steps (0: behaviour cloning only); default: {d.timesteps}")
    parser.add_argument("--bc-epochs", type=int, default=d.bc_epochs, metavar="E",
                        help=f"behaviour-cloning epochs; default: {d.bc_epochs}")
    parser.add_argument("--demos", metavar="FILE", help="demos .npz (python -m train demos); default: generate")
    parser.add_argument("--n-envs", type=int, default=d.n_envs, metavar="K", help=f"parallel envs; default: {d.n_envs}")
    parser.add_argument("--seed", type=int, default=d.seed, metavar="S", help=f"default: {d.seed}")
    parser.add_argument("--out", default=d.out, metavar="FILE", help=f"model .zip; default: {d.out}")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="a TrainConfig field (e.g. learning_rate=3e-5, speed_range_kph=[8,22]) or an env "
                             "config key for the training env (repeatable)")
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    try:
        cfg = TrainConfig(timesteps=args.timesteps, bc_epochs=args.bc_epochs, demos=args.demos, n_envs=args.n_envs,
                          seed=args.seed, out=args.out)
        cfg = apply_overrides(cfg, args.overrides)
        check_config(cfg)
    except ValueError as exc:
        args.parser.error(str(exc))
    train(cfg, command="python -m train " + shlex.join(sys.argv[1:]))
    return 0
