"""Behaviour cloning of the clothoid expert from its Minari dataset.

``python -m train bc [--seed S] [--epochs E] [--demos DIR] [--out FILE.pt] [--tensorboard-log DIR]``

One pass, top to bottom:

1. Read the demonstrations (:mod:`train.demos`; written first if ``--demos`` holds none).
2. Build the SB3 ``MlpPolicy`` of the PPO hyperparameters (``train/hyperparams/ppo.yml``), so that
   ``bc-ppo`` can fine-tune exactly this network.
3. Regress the Gaussian policy's mean on the expert's labels: minimise the mean squared action error
   with Adam over shuffled minibatches (seeded), ``epochs`` passes.
4. Validate on the validation roads (:func:`train.common.validate`) and save the weights-only model.
"""
from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

import numpy as np

from train import common, demos

AGENT = "bc"


def build_ppo(seed: int, config: Optional[Mapping[str, Any]] = None, n_envs: int = 1, **overrides: Any):
    """An SB3 ``PPO`` with the YAML's hyperparameters (``overrides`` on top) on ``n_envs`` training envs."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    hp = common.load_hyperparams()
    env_config = common.train_env_config(config)
    venv = make_vec_env(lambda: common.make_env(env_config), n_envs=n_envs, seed=seed * common.SEED_STRIDE)
    kwargs = {k: hp[k] for k in ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "learning_rate",
                                 "clip_range", "ent_coef", "vf_coef", "max_grad_norm", "use_sde", "sde_sample_freq")
              if k in hp}
    policy_kwargs = dict(hp.get("policy_kwargs", {}))
    kwargs.update(overrides.pop("ppo", {}))
    policy_kwargs.update(overrides.pop("policy_kwargs", {}))
    return PPO(hp.get("policy", "MlpPolicy"), venv, policy_kwargs=policy_kwargs, seed=seed, device="cpu", verbose=0,
               **kwargs, **overrides)


def fit(policy, observations: np.ndarray, actions: np.ndarray, epochs: int = 30, batch_size: int = 256,
        learning_rate: float = 1e-3, seed: int = 0) -> List[float]:
    """Minimise the MSE between the policy mean and ``actions`` (N, 1) on ``observations`` (N, D), in place.

    Returns the mean training loss of each epoch.
    """
    import torch
    import torch.nn.functional as F

    if len(observations) != len(actions) or len(observations) == 0:
        raise ValueError(f"need as many observations as actions (> 0), got {len(observations)} and {len(actions)}")
    obs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
    act = torch.as_tensor(np.asarray(actions, dtype=np.float32).reshape(-1, 1))
    params = [p for name, p in policy.named_parameters()
              if name.startswith(("mlp_extractor.policy_net", "action_net", "features_extractor"))]
    optimizer = torch.optim.Adam(params, lr=learning_rate)
    generator = torch.Generator().manual_seed(int(seed))
    losses = []
    policy.set_training_mode(True)
    for _ in range(int(epochs)):
        total, count = 0.0, 0
        for idx in torch.randperm(len(obs), generator=generator).split(int(batch_size)):
            latent_pi = policy.mlp_extractor.forward_actor(policy.extract_features(obs[idx]))
            loss = F.mse_loss(policy.action_net(latent_pi), act[idx])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(idx)
            count += len(idx)
        losses.append(total / count)
    policy.set_training_mode(False)
    return losses


def train(seed: int = 0, epochs: int = 30, demos_dir: str = demos.DEFAULT_OUT, out: Optional[str] = None,
          episodes: int = 24, validation_max_steps: Optional[int] = None, tensorboard_log: Optional[str] = None, command: Optional[str] = None,
          log=print) -> Dict[str, Any]:
    """Steps 1-4; returns the sidecar written beside ``out`` (default: the package's ``bc/seed<seed>.pt``)."""
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed

    from agents.learned import BCController, check_seed

    check_seed(seed, "--seed")
    weights = common.weights_path(AGENT, seed, out, log)  # a bad --out fails here, before the demonstrations
    if Path(demos_dir).exists() and not Path(demos_dir).is_dir():
        raise ValueError(f"--demos {str(demos_dir)!r} is a file; name the Minari root folder of the demonstrations")
    clock = common.Stopwatch()
    torch.set_num_threads(1)
    set_random_seed(seed)
    log(f"[1/4] the demonstrations in {demos_dir}")  # the arguments are checked: from here on the run's errors
    try:
        dataset = demos.load_demos(demos_dir)
    except demos.DemosMissing:  # only a missing dataset is written; a corrupt one is an error (load_demos)
        log(f"      none there: writing {episodes} expert episodes")
        dataset = None
    if dataset is None:
        demos.write_dataset(demos.collect_episodes(episodes, seed=0, progress=True), demos_dir)
        dataset = demos.load_demos(demos_dir)
    model = build_ppo(seed)
    data = demos.dataset_arrays(dataset, model.observation_space.shape, model.action_space)  # the env's, or an error
    log(f"      {dataset.total_episodes} episodes, {len(data['actions'])} steps")
    log(f"[2/4] the PPO MlpPolicy, {sum(p.numel() for p in model.policy.parameters()):,} parameters")
    log(f"[3/4] behaviour cloning: {epochs} epochs")
    losses = fit(model.policy, data["observations"], data["actions"], epochs=epochs, seed=seed)
    if tensorboard_log:
        logger = configure(str(Path(tensorboard_log) / f"bc_seed{seed}"), ["tensorboard", "csv"])
        for i, loss in enumerate(losses):
            logger.record("bc/action_mse", loss)
            logger.dump(i + 1)
    meta = common.policy_meta(AGENT, model, model.observation_space.shape, seed=seed)
    val = common.validate(BCController.from_policy(model.policy, meta), max_steps=validation_max_steps)
    log(f"[4/4] validation: RMS lateral {val['rms_lateral_m']:.4f} m, max {val['max_lateral_m']:.3f} m, "
        f"completed {val['completed']:.0%}")
    meta.update(command=command, versions=common.versions(), machine=common.machine(), bc_losses=losses, validation=val,
                curve=[{"timesteps": 0, **val}], validation_reward=common.validation_reward(),
                demos={"dir": str(demos_dir), "dataset_id": demos.DATASET_ID, "episodes": dataset.total_episodes,
                       "steps": len(data["actions"])},
                times=clock.read())
    model.env.close()
    return common.save_model(model.policy, weights, meta)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="default: 0")
    parser.add_argument("--epochs", type=int, default=30, metavar="E", help="default: 30")
    parser.add_argument("--demos", default=demos.DEFAULT_OUT, metavar="DIR",
                        help=f"Minari root of the demonstrations (written if absent); default: {demos.DEFAULT_OUT}")
    parser.add_argument("--out", default=None, metavar="FILE.pt", help="default: agents/models/bc/seed<S>.pt")
    parser.add_argument("--tensorboard-log", default=None, metavar="DIR")
    parser.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    if args.epochs < 1 or args.epochs > 10_000:
        args.parser.error(f"--epochs must be in [1, 10000], got {args.epochs}")
    if args.out is not None and not args.out.endswith(".pt"):
        args.parser.error(f"--out must name a .pt file, got {args.out!r}")
    log = common.RunLog()
    try:
        train(args.seed, args.epochs, args.demos, args.out, tensorboard_log=args.tensorboard_log,
              command="python -m train " + shlex.join(sys.argv[1:]), log=log)
    except ValueError as exc:
        if not log.started:
            args.parser.error(str(exc))
        print(f"python -m train bc: error: {exc}", file=sys.stderr)  # the run's failure, not usage
        return 1
    except OSError as exc:  # e.g. a disk that filled up during the run: no traceback, a nonzero status
        print(f"python -m train bc: error: {exc}", file=sys.stderr)
        return 1
    return 0
