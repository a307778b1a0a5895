# rl-zoo3 hyperparameters for lane-following-v0 (python -m rl_zoo3.train --algo ppo --env lane-following-v0
# --gym-packages envs -conf train/hyperparams/ppo.yml). `python -m train ppo` reads the same file.
# The training env: random roads down to the car's tightest radius, the plant drawn per episode.
lane-following-v0:
  n_envs: 8
  n_timesteps: !!float 1.5e6
  policy: MlpPolicy
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.98
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: true
  sde_sample_freq: 8
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.5)"
  env_kwargs:
    config:
      track: random
      random_min_radius_m: 5.8
      random_max_radius_m: 60.0
      randomize:
        comm_delay_s: [0.05, 0.2]
        steer_time_constant_s: [0.1, 0.3]
        speed_limit_kph: [8.0, 22.0]
