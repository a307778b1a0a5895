"""PPO in ``lane-following-v0``: from scratch, after cloning, or as a residual on the expert.

``python -m train {ppo,bc-ppo,residual-ppo} [--seed S] [--timesteps N] [--max-wall-s T] [--out FILE.pt]
[--tensorboard-log DIR] [--checkpoint-dir DIR] [--resume CHECKPOINT.pt] [--no-progress] [--tight-turn-check]
[--selection {rms,expert_ratio,turn_ratio}] [--subproc] [--env-set KEY=VALUE ...] [--env-mix JSON]
[--hyperparams KEY=VALUE ...]``

One pass, top to bottom (:func:`train`):

1. **The env**: ``n_envs`` training envs (:mod:`train.common`: random roads, the plant drawn per
   episode, with :data:`TRAIN_ENV`'s changes: the policy acts at 20 Hz and starts off the path) in
   a ``DummyVecEnv`` (``SubprocVecEnv`` with ``--subproc``) with SB3's ``VecMonitor``; for
   ``residual-ppo`` the env runs at 100 Hz and each is wrapped in :class:`ResidualEnv`, whose
   action is a correction to the clothoid expert's, held for ``residual_period_s``. An ``env_mix``
   (``--env-mix``, :func:`check_env_mix`; no agent has one by default) gives the envs different
   configs, entry ``i % len`` to env ``i``. Validation, and every evaluation, runs the env's default
   plant (policy at 100 Hz, on-path start).
2. **The model**: SB3 ``PPO`` with the hyperparameters of ``train/hyperparams/ppo.yml`` (rl-zoo3
   format) and the agent's changes (:data:`AGENTS`):

   * ``ppo``: a fresh policy, no demonstrations, on roads of arcs 5.8-20 m (near the car's limit).
   * ``bc-ppo``: the weights of ``bc`` of the same seed (:mod:`train.bc`), the exploration noise set
     small (``log_std``: about 0.01 of full steering), a small learning rate; the actor is frozen
     for ``critic_warmup`` steps while the critic learns the cloned policy's values (a random
     critic's advantages would otherwise push the clone off its line in the first updates).
   * ``residual-ppo``: the policy's output layer starts at zero, so the first policy *is* the
     expert; its correction is bounded by ``residual_scale`` (action units) times a gate that opens
     where the road's curvature changes within the preview (``residual_gate``,
     :func:`agents.learned.residual_gate`). The env and the expert run at 100 Hz; the correction is
     decided every ``residual_period_s`` (0.05 s) and held in between. Critic warm-up as above.

3. **Learning** with SB3's own logger (TensorBoard with ``--tensorboard-log``), progress bar and
   callbacks: every ``eval_freq`` steps (none during the critic warm-up, when the actor is frozen and
   the policy is step 0's) the deterministic policy drives the validation roads
   (:func:`train.common.validate`) and the tracking metrics are logged (``validation/*``); for
   ``bc-ppo`` the checkpoint with the lowest validation RMS lateral error (among those that complete
   every road) is kept as the model. ``ppo`` keeps the checkpoint with the lowest
   :func:`train.common.turn_ratio` (the near-limit turns against the expert, ``validation/turn_ratio``).
   ``residual-ppo`` keeps the checkpoint with the lowest
   :func:`train.common.expert_ratio`: its worst ratio to the expert's RMS or max error over the
   validation roads and gentle ones (``validation/expert_ratio``), so it ships a correction only if
   that beats the expert on every road, and else the expert itself (its step 0, ratio 1); and
   (``tight_turn_required``) only a checkpoint that leaves none of the 20 tight-turn roads the expert
   completes (:func:`train.common.tight_turns_left`: near-limit arcs and right-angle turns at 20 km/h
   and a 0.2 s delay),
   driven for each checkpoint that would be kept.
   ``--selection`` picks another rule (:data:`SELECTIONS`), e.g. ``rms`` for ``ppo``.
   ``--tight-turn-check`` also drives the tight-turn roads of :func:`train.common.validate_tight`
   and logs them (``validation_tight/*``). A weights-only checkpoint (policy, optimizer, step count, curve) is written
   at each validation; ``--resume`` continues the same run from it. ``--max-wall-s`` stops the run
   at a wall-time budget (default 30 min for ``ppo``, 20 for ``bc-ppo`` and ``residual-ppo``;
   the issue's budget is 30 and 20).
4. **Save** the kept policy weights-only with its sidecar: command, versions, the learning curve
   (validation metrics against env steps), wall and CPU time (:func:`train.common.save_model`).

Deterministic for a seed on one thread (``torch.set_num_threads(1)``), given the same number of
steps; a ``--max-wall-s`` cut depends on the machine's speed (the sidecar records where it stopped).
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from agents.learned import RESIDUAL_GATE_RANGE, RESIDUAL_SCALE_RANGE, check_seed
from envs.schema import Key
from train import common

#: How the training env of the PPO agents differs from the YAML's: the policy acts at 20 Hz (gamma 0.98
#: then looks about 2.5 s ahead, not 0.5 s as at 100 Hz), and episodes start up to 1 m and 0.4 rad
#: off the path, so the policy also learns to come back. Validation and evaluation keep the defaults.
TRAIN_ENV: Dict[str, Any] = {
    "env": {"policy_frequency": 20},
    "randomize": {"initial_lateral_offset_m": (-1.0, 1.0), "initial_yaw_offset_rad": (-0.4, 0.4)},
}

#: Each agent's changes to the YAML's hyperparameters, and its training schedule.
AGENTS: Dict[str, Dict[str, Any]] = {
    # 1.5 M steps (the YAML's), not as many as 30 minutes buy: three runs at once on this machine's 2 cores
    # reach it inside the budget, so on a machine as fast the run, not the machine's speed, decides the
    # kept checkpoint (with 3 M, two runs on this same machine stopped at 1.5 M and 1.7 M steps, and seed 1
    # kept different checkpoints)
    "ppo": {"timesteps": 1_500_000, "max_wall_s": 30 * 60, "eval_freq": 100_000, "critic_warmup": 0, **TRAIN_ENV,
            # its roads' arcs 5.8-20 m (not the YAML's 5.8-60 m), as residual-ppo's: more of the near-limit turns
            # where it loses `paper` (with them, and the 2.2 M steps its 30 minutes bought in the fifteenth
            # session, its held-out RMS fell in every cell; `paper` is still lost: docs/learning.md)
            "env": {**TRAIN_ENV["env"], "random_max_radius_m": 20.0},
            # keep the checkpoint that loses least to the expert in near-limit turns (train.common.turn_ratio),
            # not the lowest pooled RMS: within a run the validation RMS did not rank checkpoints as `paper`'s
            # error does, the turn ratio did (docs/learning.md)
            "selection": "turn_ratio"},
    "bc-ppo": {"timesteps": 1_000_000, "max_wall_s": 20 * 60, "eval_freq": 50_000, "critic_warmup": 100_000,
               "ppo": {"learning_rate": 3e-5, "clip_range": 0.1, "target_kl": 0.01},
               # the starting exploration noise: with gSDE the action noise is |phi(s)| exp(log_std), and the
               # clone's |phi| is about 3.9, so -3 explored with about 0.19 of full steering, and every
               # fine-tuning lost the clone's centimetres; -6 explores with about 0.01 (docs/learning.md)
               "log_std": -6.0, **TRAIN_ENV},
    # 125 k steps, not as many as 20 minutes buy: the cap, not the machine's speed, ends the run (on the slowest
    # machine it was trained on, one seed at a time with --subproc, a run would reach it just inside the budget;
    # past 75 k the expert ratio rose on every seed: docs/learning.md)
    # validated every 12.5 k steps once the actor learns (the expert ratio moved by up to 0.35 between checkpoints
    # 2 k steps apart; every 25 k steps until the twenty-fourth session: docs/learning.md)
    "residual-ppo": {"timesteps": 125_000, "max_wall_s": 20 * 60, "eval_freq": 12_500, "critic_warmup": 50_000,
                     "ppo": {"learning_rate": 1e-4, "gamma": 0.98, "gae_lambda": 0.9},
                     # the starting exploration noise: with gSDE the action noise is |phi(s)| exp(log_std),
                     # several times exp(log_std); at -2.5 the training return measured mostly the
                     # exploration's own errors (docs/learning.md)
                     "log_std": -3.5,
                     # at most 0.1 of full steering: at 0.05 (the recipe until the twenty-third session) the
                     # correction's gain in turns was bounded, 0.96-0.99 of the expert held out (docs/learning.md)
                     "residual_scale": 0.1, **TRAIN_ENV,
                     # the env, and the expert inside, at the evaluation's 100 Hz; the correction is decided
                     # every 0.05 s (20 Hz, the other agents' rate) and held in between, so the residual learns
                     # on top of the same expert it runs with (at 20 Hz the expert's 5-cycle moving average
                     # spans 250 ms, not 50 ms: docs/learning.md)
                     "residual_period_s": 0.05,
                     # keep the checkpoint that beats the expert by the most on its worst validation road,
                     # gentle roads included (train.common.expert_ratio), not the lowest pooled RMS: the
                     # pooled RMS is the tight roads', and hid a correction that lost on the circuits
                     "selection": "expert_ratio",
                     # and only a checkpoint that leaves none of the 20 tight-turn roads the expert completes
                     # (12 of arcs of 5.8-8 m and 8 of right-angle turns of 6-6.5 m, at 20 km/h and 0.2 s,
                     # train.common.tight_turns_left): seed 4 of this recipe kept corrections at 0.81 and 0.89
                     # that left 3 and 2 of the arcs and left `paper` at 0.2 s, and a probe that passed the
                     # arcs left 3 of the turns and `paper`; the shipped seeds' leave none (docs/learning.md)
                     "tight_turn_required": 1,
                     # the correction odd under the road's left-right mirror (mirror_policy): the plant and
                     # the task are symmetric, and a plain MLP's even part was a steady offset that lost
                     # where the expert's error is sub-millimetre (docs/learning.md)
                     "residual_mirror": 1,
                     # its roads' arcs 5.8-20 m (not 5.8-60 m): more of the near-limit turns where a correction
                     # learned on gentle roads made the car leave `paper` at a 0.2 s delay (docs/learning.md)
                     "env": {**TRAIN_ENV["env"], "policy_frequency": 100, "random_max_radius_m": 20.0},
                     # a quarter of the envs (0 and 4 of 8) on straights and arcs of 150-600 m, as the circuits
                     # are made and as the straight-and-arc validation roads are drawn (other seeds), where the
                     # expert's error is a fraction of a millimetre and a correction should stay near zero
                     "env_mix": [{**common.STRAIGHT_ARC_CONFIG}, {}, {}, {}]},
}


#: What ``--hyperparams KEY=VALUE`` may change, each an :class:`envs.schema.Key` with its bounds and
#: kind (checked as the env's config keys are: a bool, NaN or a huge number is refused): PPO's own
#: arguments (on top of the YAML's and the agent's ``ppo`` changes) and the agent's ``log_std`` (the
#: starting exploration noise, log of the std in action units), ``residual_scale`` (``residual-ppo``'s
#: bound on its correction, a fraction of full steering) and ``residual_period_s`` (how often
#: ``residual-ppo`` decides its correction, s; :func:`agents.learned.hold_cycles`) and
#: ``residual_penalty`` (its training reward's charge on the squared correction, ``ResidualEnv``) and
#: ``residual_mirror`` (1: the correction is odd under the road's left-right mirror, :func:`mirror_policy`)
#: and ``residual_gate`` (the curvature change, in units of the car's tightest, within the preview at
#: which ``residual-ppo``'s bound is fully open: :func:`agents.learned.residual_gate`; absent, always open)
#: and ``anneal_lr`` (1: the learning rate falls linearly from its value to 0 at the run's last step,
#: ``timesteps``, as rl-zoo3's ``lin_`` schedules do; CleanRL's PPO anneals by default; 0 by default)
#: and ``net_width`` (the units of each of the two hidden layers, of the actor and of the critic alike,
#: in place of the YAML's 64; ``ppo`` and ``residual-ppo`` only: ``bc-ppo`` takes its clone's layers)
#: and ``tight_turn_required`` (1: a checkpoint is kept only if it leaves none of the 0.2 s tight-turn
#: roads that the expert completes, :func:`train.common.tight_turns_left`, driven only for a checkpoint
#: that the rule would keep; ``residual-ppo``'s default).
def _hp(name: str, lo: float, hi: float, kind: str = "float", optional: bool = False) -> Key:
    return Key(name, None, name, kind, lo, hi, optional=optional, label=f"hyperparameter {name}")


HYPERPARAM_BOUNDS: Dict[str, Key] = {k.name: k for k in (
    _hp("learning_rate", 1e-7, 1.0), _hp("gamma", 0.0, 1.0), _hp("gae_lambda", 0.0, 1.0),
    _hp("clip_range", 1e-3, 1.0), _hp("ent_coef", 0.0, 1.0), _hp("vf_coef", 0.0, 10.0),
    _hp("max_grad_norm", 1e-3, 100.0), _hp("target_kl", 1e-4, 10.0), _hp("n_epochs", 1, 100, "int"),
    _hp("n_steps", 8, 65_536, "int"), _hp("batch_size", 2, 65_536, "int"), _hp("sde_sample_freq", -1, 65_536, "int"),
    _hp("log_std", -10.0, 2.0), _hp("residual_scale", *RESIDUAL_SCALE_RANGE), _hp("residual_period_s", 1e-3, 1.0),
    _hp("residual_penalty", 0.0, 1.0), _hp("residual_mirror", 0, 1, "int"), _hp("anneal_lr", 0, 1, "int"),
    _hp("residual_gate", *RESIDUAL_GATE_RANGE, optional=True),
    _hp("net_width", 4, 512, "int"), _hp("tight_turn_required", 0, 1, "int"),
)}
AGENT_HYPERPARAMS = ("log_std", "residual_scale", "residual_period_s", "residual_penalty", "residual_mirror",
                     "residual_gate", "anneal_lr", "net_width", "tight_turn_required")


def apply_hyperparams(agent: str, settings: Mapping[str, Any], overrides: Optional[Mapping[str, Any]]) -> Dict[str, Any]:
    """``settings`` (an :data:`AGENTS` entry) with ``overrides`` applied; ``ValueError`` naming the key
    for an unknown key, a wrong type or a value outside :data:`HYPERPARAM_BOUNDS`."""
    out = {**settings, "ppo": {**settings.get("ppo", {})}}
    for key, value in (overrides or {}).items():
        if key not in HYPERPARAM_BOUNDS:
            raise ValueError(f"unknown hyperparameter {key!r}; --hyperparams takes {', '.join(HYPERPARAM_BOUNDS)}")
        if key.startswith("residual_") and agent != "residual-ppo":
            raise ValueError(f"{key} is residual-ppo's; {agent} has no correction")
        if key == "net_width" and agent == "bc-ppo":
            raise ValueError("net_width: bc-ppo starts from its bc model, whose layers it keeps")
        spec = HYPERPARAM_BOUNDS[key]
        if spec.kind == "int" and isinstance(value, float) and value.is_integer():
            value = int(value)  # 5.0 is 5 (NaN, inf and 2.5 are not integers: refused below)
        value = spec.check(value)  # int or float
        if key in AGENT_HYPERPARAMS:
            out[key] = value
        else:
            out["ppo"][key] = value
    return out


def make_residual_env(env, residual_scale: float, residual_period_s: Optional[float] = None,
                      residual_penalty: float = 0.0, residual_gate: Optional[float] = None):
    """``env`` with a residual action: see :class:`ResidualEnv` (built here so gymnasium loads lazily)."""
    import gymnasium as gym
    from gymnasium import spaces

    from agents import make_controller, reset_controller
    from agents.learned import check_residual_gate, hold_cycles, residual_action, residual_gate as gate_of
    from agents.learned import residual_observation
    from envs.lane_following import curvature_indices

    class ResidualEnv(gym.Wrapper):
        """The clothoid expert drives; the action (in [-1, 1]) adds ``residual_scale`` times itself.

        Observation: the env's with the expert's action appended (n + 1 entries). Action: a correction
        held for ``k = hold_cycles(residual_period_s, 1 / policy_frequency)`` env steps; at each of
        them the expert acts on that step's observation and ``clip(expert + residual_scale * a, -1, 1)``
        reaches the env (:func:`agents.learned.residual_action`), as in
        :class:`agents.learned.ResidualPPOController`; with a ``residual_gate``, the bound is
        ``residual_scale`` times :func:`agents.learned.residual_gate` of each step's observation. Reward: the mean of the k env rewards minus
        ``residual_penalty * clip(a, -1, 1)**2`` (a charge on the correction, so that it stays at zero
        where it does not pay; on the policy's output, whatever the gate lets through), or the off-road penalty on the step that leaves the road; the episode
        ends at the env step that ends it.
        """

        def __init__(self, env):
            super().__init__(env)
            n = env.observation_space.shape[0]
            self.observation_space = spaces.Box(-10.0, 10.0, (n + 1,), dtype=np.float32)
            self.expert = make_controller("clothoid")
            self.scale = float(residual_scale)
            self.hold = hold_cycles(residual_period_s, 1.0 / env.unwrapped.config["policy_frequency"])
            self.penalty = float(residual_penalty)
            self.gate = check_residual_gate(residual_gate)
            self.curvature_idx = None if self.gate is None else curvature_indices(n)
            self._expert_action, self._gate = 0.0, 1.0

        def _expert(self, obs, info) -> float:
            """The expert's action on this env step (called once per step: the expert has a state)."""
            return float(self.expert.action(info["state"], obs)[0])

        def reset(self, *, seed=None, options=None):
            obs, info = self.env.reset(seed=seed, options=options)
            reset_controller(self.expert, self.env)
            self._expert_action = self._expert(obs, info)
            self._gate = gate_of(obs, self.curvature_idx, self.gate)
            return residual_observation(obs, self._expert_action), info

        def step(self, action):
            correction = float(np.asarray(action).reshape(-1)[0])
            rewards = []
            for _ in range(self.hold):
                a = residual_action(self._expert_action, correction, self.scale * self._gate)
                obs, reward, terminated, truncated, info = self.env.step(np.array([a], dtype=np.float32))
                rewards.append(reward)
                if terminated or truncated:
                    break
                self._expert_action = self._expert(obs, info)
                self._gate = gate_of(obs, self.curvature_idx, self.gate)
            if not info["reward_terms"]["offroad"]:  # the off-road penalty is not diluted by the mean
                c = min(1.0, max(-1.0, correction))
                reward = float(np.mean(rewards)) - self.penalty * c * c
            return residual_observation(obs, self._expert_action), reward, terminated, truncated, info

    return ResidualEnv(env)


def agent_env_config(settings: Mapping[str, Any], config: Optional[Mapping[str, Any]] = None,
                     env_index: Optional[int] = None) -> Dict[str, Any]:
    """The agent's training env: the YAML's, then the agent's ``env`` keys and extra ``randomize`` ranges
    (:data:`AGENTS`), then, for training env ``env_index``, its entry of the agent's ``env_mix``
    (:func:`check_env_mix`; none for ``env_index=None``, the config the envs share), then ``config``
    (validated), which so sets a key in every env (:func:`check_train_envs` refuses one that the mix also
    sets). A ``randomize`` in ``config`` changes the ranges it
    names and keeps the others (a range ``[x, x]`` fixes a key at ``x``)."""
    base = common.train_env_config()
    agent = {**settings.get("env", {})}
    if settings.get("randomize"):
        agent["randomize"] = {**(base.get("randomize") or {}), **settings["randomize"]}
    mix = settings.get("env_mix") or ()
    part = dict(mix[env_index % len(mix)]) if mix and env_index is not None else {}
    extra = dict(config or {})
    if isinstance(extra.get("randomize"), Mapping):
        extra["randomize"] = {**(agent.get("randomize") or base.get("randomize") or {}), **extra["randomize"]}
    return common.train_env_config({**agent, **part, **extra})


def check_env_mix(mix: Any, n_envs: int) -> List[Dict[str, Any]]:
    """An ``env_mix`` (``--env-mix``): a list of env-config changes, entry ``i % len(mix)`` applied to
    training env ``i`` (so each entry gets ``n_envs / len(mix)`` of the envs and of the samples); ``[]``
    for none. ``ValueError`` naming what is wrong: not a list, more entries than envs or a count that
    does not divide them, an entry that is not a mapping, or a ``randomize`` in one (the ranges are
    shared: give them with ``--env-set``). Each entry's keys and values are validated by
    :func:`agent_env_config`."""
    if not isinstance(mix, (list, tuple)):
        raise ValueError(f"env_mix must be a list of env-config changes, e.g. "
                         f"'[{{\"random_max_radius_m\": 12}}, {{\"random_max_radius_m\": 20}}]', got {mix!r}")
    if len(mix) > n_envs or (mix and n_envs % len(mix)):
        raise ValueError(f"env_mix has {len(mix)} entries; the {n_envs} training envs take a count that divides "
                         f"{n_envs} (each entry the same share of them)")
    out = []
    for k, entry in enumerate(mix):
        if not isinstance(entry, Mapping) or not all(isinstance(key, str) for key in entry):
            raise ValueError(f"env_mix entry {k} must map env-config keys to values, got {entry!r}")
        if "randomize" in entry:
            raise ValueError(f"env_mix entry {k} sets randomize: the plant's ranges are shared by every "
                             f"training env (give them with --env-set)")
        out.append(dict(entry))
    return out


def check_train_envs(agent: str, settings: Mapping[str, Any], config: Optional[Mapping[str, Any]] = None) -> None:
    """Build the training env of the shared config once, then one per entry of ``settings["env_mix"]``;
    ``ValueError`` if the shared config is bad (a key, a value, a track that does not load: ``--env-set``),
    naming the entry if an entry's is, if its observation or action space differs from the shared
    config's, if ``config`` (``--env-set``) sets a key that an entry sets too (one of them would be
    ignored), or, for ``residual-ppo``, if an entry changes the policy or simulation rate (the expert
    and its correction period run at one rate in training and evaluation)."""

    def spaces(env_config):
        env = common.make_env(env_config)
        try:
            return env.observation_space.shape, env.action_space.shape
        finally:
            env.close()

    try:
        shared = spaces(agent_env_config(settings, config))
    except (TypeError, KeyError, OSError) as exc:
        raise ValueError(f"the training env (--env-set): {exc}") from None
    validation = spaces({"track": "random"})  # the validation roads' env: the defaults (train.common.validate)
    if shared != validation:
        raise ValueError(f"the training env (--env-set) gives observations of shape {shared[0]} and actions of shape "
                         f"{shared[1]}; the validation roads' env (the defaults) {validation[0]} and {validation[1]}: "
                         f"a model trained on it could not be validated or compared")
    mix = settings.get("env_mix") or ()
    if not mix:
        return
    keys = {key for entry in mix for key in entry}
    clash = sorted(keys & set(config or {}))
    if clash:
        raise ValueError(f"--env-set {', '.join(clash)}: env_mix sets it too; give it in the mix's entries")
    rates = sorted(keys & {"policy_frequency", "simulation_frequency"})
    if agent == "residual-ppo" and rates:
        raise ValueError(f"env_mix sets {', '.join(rates)}: residual-ppo's expert and correction period run at "
                         f"one rate in every env (--env-set)")

    for i, entry in enumerate(mix):
        try:
            got = spaces(agent_env_config(settings, config, i))
        except (ValueError, TypeError, KeyError, OSError) as exc:
            raise ValueError(f"env_mix entry {i} {entry!r}: {exc}") from None
        if got != shared:
            raise ValueError(f"env_mix entry {i} {entry!r}: observation and action shapes {got}, the other envs' "
                             f"{shared}; every training env must have the same spaces")


def make_vec_env(agent: str, seed: int, n_envs: int, settings: Mapping[str, Any],
                 config: Optional[Mapping[str, Any]] = None):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    def thunk(env_config):
        def make():
            env = common.make_env(env_config)
            if agent == "residual-ppo":
                return make_residual_env(env, settings["residual_scale"], settings.get("residual_period_s"),
                                         settings.get("residual_penalty", 0.0), settings.get("residual_gate"))
            return env
        return make

    thunks = [thunk(agent_env_config(settings, config, i)) for i in range(n_envs)]
    # SubprocVecEnv steps each env in its own process: the same episodes as DummyVecEnv (each env is
    # seeded alike and the policy samples in this process), faster where there are cores to spare
    venv = SubprocVecEnv(thunks) if settings.get("subproc") else DummyVecEnv(thunks)
    venv.seed(seed * common.SEED_STRIDE)
    return VecMonitor(venv, info_keywords=("completed",))


def mirror_policy():
    """SB3's ``MlpPolicy`` made odd under the observation's left-right mirror M (a ``±1`` per entry,
    :meth:`envs.lane_following.LaneFollowingEnv.observation_mirror`), for ``residual_mirror``.

    The actor's latent is ``h(obs) - h(M obs)`` (h: the usual hidden layers) and the output layer has
    no bias (held at zero), so the mean action is odd, ``mu(M obs) = -mu(obs)``: the correction
    steers alike on a road and on its mirror image, and is exactly zero where the two coincide (on a
    straight, on the line, wheels straight). Without it, a learned correction carries an even part, a
    steady offset where the expert is already on the line (docs/learning.md). The critic is the usual
    one. The weights keep ``MlpPolicy``'s names and shapes; ``agents.learned.MLPActor`` computes the
    same with the sidecar's ``observation_mirror``.
    """
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import MlpExtractor

    class MirrorOddExtractor(MlpExtractor):
        def __init__(self, *args, mirror, **kwargs):
            super().__init__(*args, **kwargs)
            self.register_buffer("mirror", torch.as_tensor(mirror, dtype=torch.float32), persistent=False)

        def forward(self, features):
            return self.forward_actor(features), self.forward_critic(features)

        def forward_actor(self, features):
            return self.policy_net(features) - self.policy_net(features * self.mirror)

    class MirrorOddPolicy(ActorCriticPolicy):
        def __init__(self, *args, mirror, **kwargs):
            self._mirror = tuple(float(m) for m in mirror)
            super().__init__(*args, **kwargs)
            with torch.no_grad():
                self.action_net.bias.zero_()
            self.action_net.bias.requires_grad_(False)

        def _build_mlp_extractor(self) -> None:
            self.mlp_extractor = MirrorOddExtractor(self.features_dim, net_arch=self.net_arch,
                                                    activation_fn=self.activation_fn, device=self.device,
                                                    mirror=self._mirror)

    return MirrorOddPolicy


def residual_mirror(settings: Mapping[str, Any], config: Optional[Mapping[str, Any]] = None) -> List[float]:
    """The residual policy's input mirror: the training env's observation mirror, then -1 for the
    expert's action (:func:`agents.learned.residual_observation`)."""
    env = common.make_env(agent_env_config(settings, config))
    mirror = [float(m) for m in env.unwrapped.observation_mirror()] + [-1.0]
    env.close()
    return mirror


def build_model(agent: str, seed: int, settings: Mapping[str, Any], tensorboard_log: Optional[str] = None,
                config: Optional[Mapping[str, Any]] = None):
    """The SB3 ``PPO`` of step 2 (and its env)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import LinearSchedule

    from agents.learned import model_paths, to_sb3

    hp = common.load_hyperparams()
    venv = make_vec_env(agent, seed, int(hp["n_envs"]), settings, config)
    kwargs = {k: hp[k] for k in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "learning_rate",
                                 "clip_range", "ent_coef", "vf_coef", "max_grad_norm", "use_sde", "sde_sample_freq")
              if k in hp}
    kwargs.update(settings.get("ppo", {}))
    if settings.get("anneal_lr"):
        # SB3 calls the schedule with progress_remaining = 1 - steps / timesteps (a resumed run counts
        # from its first step), so the rate is learning_rate * progress_remaining, 0 at the last step
        kwargs["learning_rate"] = LinearSchedule(float(kwargs["learning_rate"]), 0.0, 1.0)
    policy, policy_kwargs = hp.get("policy", "MlpPolicy"), dict(hp.get("policy_kwargs", {}))
    if settings.get("net_width"):  # two hidden layers of that width, for the actor and the critic
        width = int(settings["net_width"])
        policy_kwargs["net_arch"] = dict(pi=[width, width], vf=[width, width])
    if agent == "residual-ppo" and settings.get("residual_mirror"):
        policy, policy_kwargs["mirror"] = mirror_policy(), residual_mirror(settings, config)
    model = PPO(policy, venv, policy_kwargs=policy_kwargs, seed=seed, device="cpu", verbose=0,
                tensorboard_log=tensorboard_log, **kwargs)
    if agent == "bc-ppo":
        weights, _ = model_paths("bc", seed)
        if not weights.is_file():
            raise ValueError(f"bc-ppo starts from the bc model of seed {seed}: train it first with "
                             f"`python -m train bc --seed {seed}`")
        start = to_sb3(weights)
        common.check_shapes(start.observation_space.shape, venv)  # names both shapes
        model.policy.load_state_dict(start.policy.state_dict())
    with torch.no_grad():
        if agent == "residual-ppo":  # zero correction: the first policy is the expert
            model.policy.action_net.weight.zero_()
            model.policy.action_net.bias.zero_()
        if "log_std" in settings:
            model.policy.log_std.fill_(float(settings["log_std"]))
    return model


#: How a run chooses the checkpoint it keeps, by ``AGENTS[agent]["selection"]`` or ``--selection``
#: (``train(selection=...)``; default ``"rms"``: the lowest pooled RMS lateral error on the validation
#: roads, among checkpoints that complete them all): the :mod:`train.common` functions that drive the
#: roads at each validation and score them (lowest kept), and how many roads the expert's figures are
#: needed on (:func:`expert_roads`: for ``turn_ratio`` the roads but the 0.2 s check's, which only
#: need completing).
SELECTIONS: Dict[str, tuple] = {
    "expert_ratio": ("validate_roads", "expert_ratio", common.EXPERT_RATIO_ROADS),
    "turn_ratio": ("validate_turns", "turn_ratio", common.TURN_RATIO_ROADS),
}


#: Every rule a run may keep its checkpoint by (``--selection``).
SELECTION_NAMES = ("rms", *SELECTIONS)


def expert_roads(selection: str, max_steps: Optional[int] = None, workers: int = 1) -> List[Dict[str, Any]]:
    """The clothoid expert's per-road figures that ``selection``'s score divides by."""
    from agents import make_controller

    expert = make_controller("clothoid")
    if selection == "turn_ratio":  # the 0.2 s check's roads take no ratio, only completion
        return common.validate_turns(expert, max_steps, workers, check=False)
    return getattr(common, SELECTIONS[selection][0])(expert, max_steps, workers)


def _callbacks(agent: str, seed: int, settings: Mapping[str, Any], out: Path, checkpoint_dir: Optional[Path],
               meta: Dict[str, Any], curve: List[Dict[str, Any]], best: Dict[str, Any], max_wall_s: float,
               log=print):
    from stable_baselines3.common.callbacks import BaseCallback

    from agents import make_controller
    from agents.learned import CONTROLLERS

    selection = settings.get("selection", "rms")
    by_ratio = selection in SELECTIONS
    label = selection.replace("_", " ")  # "expert ratio 0.981" in the log
    max_steps = settings.get("validation_max_steps")
    workers = common.VALIDATION_WORKERS  # the validation roads at once (the figures do not depend on it)

    class Training(BaseCallback):
        """Critic warm-up, periodic validation (keeps the best), weights-only checkpoints, the wall budget."""

        def __init__(self):
            super().__init__()
            self.t0 = time.perf_counter()
            self.next_eval = 0
            self.frozen = False

        def _actor_params(self):
            p = self.model.policy
            return [*p.mlp_extractor.policy_net.parameters(), *p.action_net.parameters(), p.log_std]

        def _on_training_start(self) -> None:
            self.next_eval = (self.num_timesteps // settings["eval_freq"]) * settings["eval_freq"]
            if self.num_timesteps < settings["critic_warmup"]:
                for q in self._actor_params():
                    q.requires_grad_(False)
                self.frozen = True
            if by_ratio and "expert_roads" not in best:  # the expert's figures the ratio is taken to, once per run
                best["expert_roads"] = [{k: r[k] for k in ("rms_lateral_m", "max_lateral_m", "completed")}
                                        for r in expert_roads(selection, max_steps, workers)]
            if settings.get("tight_turn_required") and "expert_tight" not in best:  # which roads the expert completes
                best["expert_tight"] = [{"completed": r["completed"]} for r in common.validate_tight_roads(
                    make_controller("clothoid"), max_steps, workers)]
                if not any(r["completed"] for r in best["expert_tight"]):  # e.g. validation_max_steps cuts them
                    log(f"      the expert completes none of the {len(best['expert_tight'])} tight-turn roads, "
                        f"so tight_turn_required refuses no checkpoint in this run")
            if not curve:
                self._validate()

        def _validate(self) -> None:
            controller = CONTROLLERS[agent].from_policy(self.model.policy, meta)
            if by_ratio:
                drive, score_of, _ = SELECTIONS[selection]
                roads = getattr(common, drive)(controller, max_steps, workers)
                val = common.pool(roads[:len(common.VALIDATION_SEEDS)])
                ratio = getattr(common, score_of)(roads, best["expert_roads"])
                score = ratio
            else:
                val = common.validate(controller, max_steps=max_steps, workers=workers)
                score = val["rms_lateral_m"] if val["completed"] == 1.0 else np.inf
            row = {"timesteps": int(self.num_timesteps), "wall_s": time.perf_counter() - self.t0 + best["wall_before"],
                   **val}
            if by_ratio:
                row[selection] = ratio
                row["roads"] = [{k: r[k] for k in ("rms_lateral_m", "max_lateral_m", "completed")} for r in roads]
                self.logger.record(f"validation/{selection}", ratio)
            tight_roads = None  # the requirement's 20 roads, driven at most once per validation
            if settings.get("tight_turn_check"):  # logged beside the validation, not used to choose the model
                if settings.get("tight_turn_required"):  # its first 4 roads are the check's
                    tight_roads = common.validate_tight_roads(controller, max_steps, workers)
                    tight = common.pool(tight_roads[:len(common.VALIDATION_SEEDS)])
                else:
                    tight = common.validate_tight(controller, max_steps=max_steps, workers=workers)
                for k in ("rms_lateral_m", "max_lateral_m", "completed"):
                    row[f"tight_{k}"] = tight[k]
                    self.logger.record(f"validation_tight/{k}", tight[k])
                log(f"      {self.num_timesteps:>9d} steps  tight-turn check RMS lateral {tight['rms_lateral_m']:.4f} m, "
                    f"max {tight['max_lateral_m']:.3f} m, completed {tight['completed']:.0%}")
            improved = score < best.get("score", np.inf)
            if improved and settings.get("tight_turn_required"):  # a candidate must also stay on the 0.2 s roads
                if tight_roads is None:
                    tight_roads = common.validate_tight_roads(controller, max_steps, workers)
                left = common.tight_turns_left(tight_roads, best["expert_tight"])
                row["tight_left"] = left
                if left:
                    improved = False
                    log(f"      {self.num_timesteps:>9d} steps  refused: it left {left} of the "
                        f"{common.TIGHT_TURN_ROADS} tight-turn roads (20 km/h, 0.2 s) that the expert completes")
            curve.append(row)
            for k in ("rms_lateral_m", "max_lateral_m", "mean_step_reward", "completed"):
                self.logger.record(f"validation/{k}", val[k])
            if improved:
                best.update(score=score, rms_lateral_m=val["rms_lateral_m"], timesteps=int(self.num_timesteps))
                best["state"] = {k: v.detach().clone() for k, v in self.model.policy.state_dict().items()}
            log(f"      {self.num_timesteps:>9d} steps  validation RMS lateral {val['rms_lateral_m']:.4f} m, max "
                f"{val['max_lateral_m']:.3f} m, completed {val['completed']:.0%}, reward/step "
                f"{val['mean_step_reward']:.3f}{f', {label} {ratio:.3f}' if by_ratio else ''}"
                f"{'  (best)' if improved else ''}")
            if checkpoint_dir is not None:
                save_checkpoint(self.model, checkpoint_dir / f"{agent}_seed{seed}_last.pt", curve, best)

        def _on_step(self) -> bool:
            if self.frozen and self.num_timesteps >= settings["critic_warmup"]:
                for q in self._actor_params():
                    q.requires_grad_(True)
                self.frozen = False
            if self.num_timesteps >= self.next_eval + settings["eval_freq"]:
                self.next_eval += settings["eval_freq"]
                if self.num_timesteps > settings["critic_warmup"]:  # until then the actor is frozen: step 0's policy
                    self._validate()
            if time.perf_counter() - self.t0 + best["wall_before"] > max_wall_s:
                log(f"      wall-time budget of {max_wall_s:.0f} s reached at {self.num_timesteps} steps")
                best["stopped_by_budget"] = True
                return False
            return True

    return Training()


def save_checkpoint(model, path: Path, curve, best) -> None:
    """Policy and optimizer weights, step count, curve and the best weights so far: weights-only (no pickle)."""
    import io

    import torch

    from eval.io import atomic_write, remove_stale_temporaries

    if path.parent.is_dir():
        remove_stale_temporaries(path.parent)  # left by a checkpoint write that was killed
    payload = {"policy": model.policy.state_dict(), "optimizer": model.policy.optimizer.state_dict(),
               "num_timesteps": int(model.num_timesteps), "curve_json": json.dumps(curve),
               "best_json": json.dumps({k: v for k, v in best.items() if k != "state"}),
               "best_state": best.get("state", {})}
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write(path, lambda fh: fh.write(buf.getvalue()), binary=True)


#: What :func:`save_checkpoint` writes; a file without one of these is not a checkpoint of a run.
CHECKPOINT_KEYS = ("policy", "optimizer", "num_timesteps", "curve_json", "best_json", "best_state")


def read_checkpoint(path: Path) -> Dict[str, Any]:
    """A checkpoint of :func:`save_checkpoint`, read weights-only, before any model is built: its
    ``payload`` (the tensors), ``curve`` and ``best`` (the run's record, ``best["state"]`` the kept
    weights) and ``num_timesteps``. ``ValueError`` naming the file if it is missing, over
    :data:`agents.learned.MAX_MODEL_BYTES`, not loadable weights-only, or not a checkpoint."""
    import torch

    from agents.learned import MAX_MODEL_BYTES

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint {str(path)!r} not found")
    if path.stat().st_size > MAX_MODEL_BYTES:
        raise ValueError(f"checkpoint {str(path)!r} is over {MAX_MODEL_BYTES} bytes")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
        missing = [k for k in CHECKPOINT_KEYS if k not in payload] if isinstance(payload, dict) else CHECKPOINT_KEYS
        if missing:
            raise KeyError(f"it has no {', '.join(missing)}")
        curve, best = json.loads(payload["curve_json"]), json.loads(payload["best_json"])
        steps = int(payload["num_timesteps"])
        if not isinstance(curve, list) or not isinstance(best, dict) or steps < 0:
            raise TypeError("its curve, record or step count is malformed")
    except Exception as exc:
        raise ValueError(f"cannot resume from {str(path)!r}: not a checkpoint written by python -m train "
                         f"({type(exc).__name__}: {exc})") from None
    if "score" not in best and "rms_lateral_m" in best:  # a checkpoint written before the score was stored
        best["score"] = best["rms_lateral_m"]
    if payload["best_state"]:
        best["state"] = payload["best_state"]
    return {"payload": payload, "curve": curve, "best": best, "num_timesteps": steps}


def load_checkpoint(model, checkpoint: Mapping[str, Any], path: Path) -> None:
    """Put a :func:`read_checkpoint` result's weights, optimizer and step count into ``model``;
    ``ValueError`` if they do not fit it (a checkpoint of another agent or network)."""
    payload = checkpoint["payload"]
    try:
        model.policy.load_state_dict(payload["policy"])
        model.policy.optimizer.load_state_dict(payload["optimizer"])
    except Exception as exc:
        raise ValueError(f"cannot resume from {str(path)!r}: its weights do not fit this run's policy "
                         f"({type(exc).__name__}: {exc})") from None
    model.num_timesteps = checkpoint["num_timesteps"]


def check_resume(checkpoint: Mapping[str, Any], path: str, selection: str, settings: Mapping[str, Any]) -> None:
    """``ValueError`` if the run of ``checkpoint`` cannot be continued by this one: its curve's rewards,
    its checkpoint rule, its env mix, its tight-turn requirement (or that requirement's road count),
    its residual gate or its expert roads differ (start a new run instead). A checkpoint written
    before ``tight_turn_required`` existed continues only with ``--hyperparams tight_turn_required=0``."""
    best = checkpoint["best"]
    if best.get("validation_reward", common.validation_reward()) != common.validation_reward():
        raise ValueError(f"cannot resume from {path!r}: its curve's rewards were measured under "
                         f"{best['validation_reward']}, this version's env rewards "
                         f"{common.validation_reward()}; start a new run")
    # a checkpoint written before the rule was stored: residual-ppo's runs were the ones with an expert reference
    theirs = best.get("selection", "expert_ratio" if "expert_roads" in best else "rms")
    if theirs != selection:
        raise ValueError(f"cannot resume from {path!r}: its run kept checkpoints by {theirs!r}, this one "
                         f"by {selection!r} (--selection); start a new run")
    if best.get("env_mix", []) != list(settings.get("env_mix") or []):  # none before the mix was stored
        raise ValueError(f"cannot resume from {path!r}: its run's env_mix was {best.get('env_mix', [])}, this "
                         f"one's {list(settings.get('env_mix') or [])} (--env-mix); start a new run")
    theirs = int(best.get("tight_turn_required", 0))  # none before the requirement existed: not required
    if theirs != int(settings.get("tight_turn_required", 0)):
        raise ValueError(f"cannot resume from {path!r}: its run's tight_turn_required was {theirs}, this one's "
                         f"{int(settings.get('tight_turn_required', 0))} (--hyperparams tight_turn_required=...); "
                         f"start a new run")
    if theirs and len(best.get("expert_tight", ())) != common.TIGHT_TURN_ROADS:
        raise ValueError(f"cannot resume from {path!r}: its tight-turn requirement took "
                         f"{len(best.get('expert_tight', ()))} roads, this run's {common.TIGHT_TURN_ROADS} "
                         f"(train.common.TIGHT_TURN_SEEDS and CORNERS_SEEDS); start a new run")
    theirs = best.get("residual_gate")  # none before the gate existed: the constant bound
    if theirs != settings.get("residual_gate"):
        raise ValueError(f"cannot resume from {path!r}: its run's residual_gate was {theirs}, this one's "
                         f"{settings.get('residual_gate')} (--hyperparams residual_gate=...); start a new run")
    if selection in SELECTIONS and len(best.get("expert_roads", ())) != SELECTIONS[selection][2]:
        raise ValueError(f"cannot resume from {path!r}: its ratio to the expert was measured on "
                         f"{len(best.get('expert_roads', ()))} roads, this run's {selection!r} takes it on "
                         f"{SELECTIONS[selection][2]} (train.common); start a new run")


def train(agent: str, seed: int = 0, timesteps: Optional[int] = None, max_wall_s: Optional[float] = None,
          out: Optional[str] = None, tensorboard_log: Optional[str] = None, checkpoint_dir: Optional[str] = None,
          resume: Optional[str] = None, progress: bool = True, eval_freq: Optional[int] = None,
          critic_warmup: Optional[int] = None, validation_max_steps: Optional[int] = None, config: Optional[Mapping[str, Any]] = None,
          command: Optional[str] = None, tight_turn_check: bool = False,
          hyperparams: Optional[Mapping[str, Any]] = None, subproc: bool = False, selection: Optional[str] = None,
          env_mix: Optional[Sequence[Mapping[str, Any]]] = None, log=print) -> Dict[str, Any]:
    """Steps 1-4 for ``agent`` (``ppo``, ``bc-ppo`` or ``residual-ppo``); returns the sidecar written.

    ``config`` changes the training env (:func:`agent_env_config`; validation keeps the default plant),
    ``hyperparams`` PPO's and the agent's settings (:func:`apply_hyperparams`): both are recorded in the
    sidecar (``overrides``, and resolved in ``train_env`` and ``settings``). ``selection`` (one of
    :data:`SELECTION_NAMES`) replaces the agent's rule for the checkpoint it keeps. ``env_mix`` (a
    list, :func:`check_env_mix`; ``[]`` for none) replaces the agent's mix of training envs."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    if agent not in AGENTS:
        raise ValueError(f"unknown agent {agent!r}; PPO agents: {', '.join(AGENTS)}")
    settings = apply_hyperparams(agent, AGENTS[agent], hyperparams)
    for key, value in (("timesteps", timesteps), ("max_wall_s", max_wall_s), ("eval_freq", eval_freq),
                       ("critic_warmup", critic_warmup), ("validation_max_steps", validation_max_steps)):
        if value is not None:
            settings[key] = value
    if tight_turn_check:
        settings["tight_turn_check"] = True
    if selection is not None:
        if selection not in SELECTION_NAMES:
            raise ValueError(f"unknown selection {selection!r}; one of {', '.join(SELECTION_NAMES)}")
        settings["selection"] = selection
    if subproc:
        settings["subproc"] = True
    n_envs = int(common.load_hyperparams()["n_envs"])
    if env_mix is not None:
        settings["env_mix"] = check_env_mix(env_mix, n_envs)
    elif settings.get("env_mix"):
        settings["env_mix"] = check_env_mix(settings["env_mix"], n_envs)
    if not 1 <= int(settings["timesteps"]) <= 100_000_000:
        raise ValueError(f"timesteps must be in [1, 1e8], got {settings['timesteps']!r}")
    if not 0 < float(settings["max_wall_s"]) <= 7 * 24 * 3600:
        raise ValueError(f"max_wall_s must be in (0, 604800], got {settings['max_wall_s']!r}")
    if int(settings["eval_freq"]) < 1:
        raise ValueError(f"eval_freq must be >= 1, got {settings['eval_freq']!r}")
    check_seed(seed, "--seed")
    if int(settings.get("critic_warmup", 0)) < 0:
        raise ValueError(f"critic_warmup must be >= 0 steps, got {settings['critic_warmup']!r}")
    check_train_envs(agent, settings, config)  # a bad env key, value or track fails here, before anything is built
    from eval.io import check_writable_folder

    weights_out = common.weights_path(agent, seed, out, log)
    for option, folder in (("--checkpoint-dir", checkpoint_dir), ("--tensorboard-log", tensorboard_log)):
        if folder:
            check_writable_folder(folder, option)
    checkpoint = read_checkpoint(Path(resume)) if resume else None
    if checkpoint is not None:
        check_resume(checkpoint, resume, settings.get("selection", "rms"), settings)
    clock = common.Stopwatch()
    torch.set_num_threads(1)
    set_random_seed(seed)
    log(f"[1/4] {n_envs} training envs ({'SubprocVecEnv' if settings.get('subproc') else 'DummyVecEnv'})"
        f"{', an env mix of ' + str(len(settings['env_mix'])) if settings.get('env_mix') else ''}")
    model = build_model(agent, seed, settings, tensorboard_log, config)
    log(f"[2/4] PPO, {model.policy.__class__.__name__}, {sum(p.numel() for p in model.policy.parameters()):,} parameters")
    n_obs = model.observation_space.shape[0]
    env_shape = (n_obs - 1,) if agent == "residual-ppo" else (n_obs,)  # the residual's input adds the expert action
    residual = {"residual_scale": settings.get("residual_scale"), "residual_period_s": settings.get("residual_period_s")}
    if settings.get("residual_gate") is not None:
        residual["residual_gate"] = settings["residual_gate"]
    if agent == "residual-ppo" and settings.get("residual_mirror"):
        residual["observation_mirror"] = [int(m) for m in model.policy.mlp_extractor.mirror.tolist()]
    meta = common.policy_meta(agent, model, env_shape, seed=seed, **(residual if agent == "residual-ppo" else {}))
    curve: List[Dict[str, Any]] = []
    # the reward the curve's mean_step_reward is measured under (train.curves.rank_check compares it)
    selection = settings.get("selection", "rms")
    best: Dict[str, Any] = {"wall_before": 0.0, "validation_reward": common.validation_reward(), "selection": selection,
                            "env_mix": list(settings.get("env_mix") or [])}
    if settings.get("tight_turn_required"):  # check_resume compares it (absent: not required)
        best["tight_turn_required"] = int(settings["tight_turn_required"])
    if settings.get("residual_gate") is not None:  # check_resume compares it (absent: the constant bound)
        best["residual_gate"] = settings["residual_gate"]
    if checkpoint is not None:
        load_checkpoint(model, checkpoint, Path(resume))
        curve, best = checkpoint["curve"], checkpoint["best"]
        best["wall_before"] = curve[-1]["wall_s"] if curve else 0.0
        log(f"      resumed {resume} at {model.num_timesteps} steps")
    ckpt = Path(checkpoint_dir) if checkpoint_dir else None
    callback = _callbacks(agent, seed, settings, Path(out or "."), ckpt, meta, curve, best,
                          float(settings["max_wall_s"]), log)
    log(f"[3/4] {agent} seed {seed}: {settings['timesteps']} steps (budget {settings['max_wall_s']:.0f} s); each "
        f"validation drives its roads for a while, with no output")
    remaining = int(settings["timesteps"]) - int(model.num_timesteps)
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=callback, progress_bar=progress,
                    reset_num_timesteps=not resume, tb_log_name=f"{agent}_seed{seed}")
    if not best.get("stopped_by_budget") and (not curve or curve[-1]["timesteps"] != model.num_timesteps):
        callback._validate()  # the final policy too
    model.get_env().close()
    if "state" in best:
        model.policy.load_state_dict(best["state"])
    weights = weights_out
    times = clock.read()
    mix = settings.get("env_mix") or []  # train_env is the shared config; train_env_mix each env's keys of the mix
    meta.update(command=command, versions=common.versions(), machine=common.machine(), hyperparams=str(common.HYPERPARAMS.name),
                overrides={"env": dict(config or {}), "hyperparams": dict(hyperparams or {}),
                           **({"env_mix": [dict(e) for e in env_mix]} if env_mix is not None else {})},
                train_env=agent_env_config(settings, config),
                **({"train_env_mix": [{k: agent_env_config(settings, config, i)[k] for k in mix[i % len(mix)]}
                                      for i in range(n_envs)]} if mix else {}),
                settings={k: v for k, v in settings.items()}, curve=curve, validation_reward=best.get("validation_reward"),
                kept={"timesteps": best.get("timesteps"), "rms_lateral_m": best.get("rms_lateral_m"),
                      **({selection: best.get("score")} if "expert_roads" in best else {})},
                **({"expert_roads": best["expert_roads"]} if "expert_roads" in best else {}),
                **({"expert_tight": best["expert_tight"]} if "expert_tight" in best else {}),
                trained_timesteps=int(model.num_timesteps), stopped_by_budget=bool(best.get("stopped_by_budget")),
                times={"wall_s": times["wall_s"] + best["wall_before"], "cpu_s": times["cpu_s"]})
    sidecar = common.save_model(model.policy, weights, meta)
    if best.get("timesteps") is None:  # no checkpoint passed the rule (e.g. none completed every road)
        why = "none completed every validation road it needs"
        if settings.get("tight_turn_required"):
            why += ", or each left a tight-turn road that the expert completes"
        log(f"[4/4] saved {weights}: no checkpoint passed the {selection} rule ({why}), so this is the last "
            f"policy, of {int(model.num_timesteps)} steps; the sidecar's kept.timesteps is null. "
            f"{meta['times']['wall_s']:.0f} s")
    else:
        log(f"[4/4] saved {weights}: kept the policy of {best['timesteps']} steps "
            f"(validation RMS lateral {best['rms_lateral_m']:.4f} m), {meta['times']['wall_s']:.0f} s")
    return sidecar


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="default: 0")
    parser.add_argument("--timesteps", type=int, default=None, metavar="N", help="env steps (default: the agent's)")
    parser.add_argument("--max-wall-s", type=float, default=None, metavar="T",
                        help="stop at this wall time (default: the agent's, see AGENTS)")
    parser.add_argument("--eval-freq", type=int, default=None, metavar="N", help="validate every N steps")
    parser.add_argument("--critic-warmup", type=int, default=None, metavar="N", help="steps with the actor frozen")
    parser.add_argument("--out", default=None, metavar="FILE.pt", help="default: agents/models/<agent>/seed<S>.pt")
    parser.add_argument("--tensorboard-log", default=None, metavar="DIR", help="SB3's TensorBoard log folder")
    parser.add_argument("--checkpoint-dir", default=None, metavar="DIR", help="weights-only checkpoints")
    parser.add_argument("--resume", default=None, metavar="CHECKPOINT.pt", help="continue the run of a checkpoint")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--tight-turn-check", action="store_true",
                        help="at each validation also drive the tight-turn roads (train.common.validate_tight) "
                             "and log them (validation_tight/*, the curve's tight_rms_lateral_m, tight_max_lateral_m "
                             "and tight_completed; its time counts in the budget); "
                             "not used to keep the model (residual-ppo's tight_turn_required drives 12 such roads and 8 "
                             "of right-angle turns for each checkpoint it would keep)")
    parser.add_argument("--selection", default=None, choices=SELECTION_NAMES,
                        help="how the checkpoint to keep is chosen (default: the agent's; train.ppo.SELECTIONS): rms, "
                             "the lowest validation RMS; expert_ratio, the worst ratio to the expert over the "
                             "validation, gentle, circuit-like and straight-and-arc roads (residual-ppo's); "
                             "turn_ratio, the geometric-mean ratio to the expert over the validation roads and "
                             "near-limit turns, the 0.2 s tight-turn roads completed")
    parser.add_argument("--subproc", action="store_true",
                        help="step the training envs in their own processes (SB3 SubprocVecEnv): the same "
                             "episodes and result as without, more steps in a wall budget on several cores")
    parser.add_argument("--env-set", dest="env_overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="change a key of the training env's config (envs/config.py), e.g. "
                             "random_max_radius_m=60 or randomize='{\"comm_delay_s\": [0.1, 0.1]}' (a randomize "
                             "changes only the ranges it names); validation keeps the default plant")
    parser.add_argument("--env-mix", action="append", default=[], metavar="JSON",
                        help="a list of env-config changes, entry i %% len applied to training env i, e.g. "
                             "'[{\"random_max_radius_m\": 12}, {\"random_max_radius_m\": 20}]' (half the envs on arcs of "
                             "5.8-12 m, half on 5.8-20 m); '[]' or none: every env alike; --env-set may not set a key the mix sets")
    parser.add_argument("--hyperparams", dest="hp_overrides", action="append", default=[], metavar="KEY=VALUE",
                        help=f"change a hyperparameter: {', '.join(HYPERPARAM_BOUNDS)}")
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from eval.plan import parse_overrides

    if args.out is not None and not args.out.endswith(".pt"):
        args.parser.error(f"--out must name a .pt file, got {args.out!r}")
    log = common.RunLog()
    try:
        config = parse_overrides(args.env_overrides, "--env-set")
        hyperparams = parse_overrides(args.hp_overrides, "--hyperparams")
        env_mix = None
        if len(args.env_mix) > 1:
            raise ValueError("--env-mix given twice: give one list")
        if args.env_mix:
            try:
                env_mix = json.loads(args.env_mix[0])
            except ValueError as exc:
                raise ValueError(f"--env-mix {args.env_mix[0][:80]!r} is not JSON: {exc}") from None
            except RecursionError:
                raise ValueError(f"--env-mix {args.env_mix[0][:80]!r}...: nested too deeply") from None
            check_env_mix(env_mix, int(common.load_hyperparams()["n_envs"]))
        train(args.command, args.seed, args.timesteps, args.max_wall_s, args.out, args.tensorboard_log,
              args.checkpoint_dir, args.resume, not args.no_progress, args.eval_freq, args.critic_warmup,
              config=config or None, hyperparams=hyperparams or None,
              command="python -m train " + shlex.join(sys.argv[1:]), tight_turn_check=args.tight_turn_check,
              subproc=args.subproc, selection=args.selection, env_mix=env_mix, log=log)
    except ValueError as exc:
        if not log.started:
            args.parser.error(str(exc))
        print(f"python -m train {args.command}: error: {exc}", file=sys.stderr)  # the run's failure, not usage
        return 1
    except OSError as exc:  # e.g. a disk that filled up during the run: no traceback, a nonzero status
        print(f"python -m train {args.command}: error: {exc}", file=sys.stderr)
        return 1
    return 0
