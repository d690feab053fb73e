# PPO hyperparameters, rl-zoo3 style: a `default` section, then per-env-id sections that
# override it. Keys: n_timesteps, n_envs, vec_env (subproc|dummy), checkpoint_freq (env steps),
# env_config (gym.make config), freeze_policy_steps (BC hand-off: train only the value head
# for the first N steps), keep_checkpoints (how many of the newest to keep; 0 = all); every
# other key goes to stable_baselines3.PPO(...).
# learning_rate may be "lin_<value>" (linear decay to 0). policy_kwargs.activation_fn: relu|tanh.
default:
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 2
  vec_env: subproc
  checkpoint_freq: 10000
  keep_checkpoints: 3
  env_config: {}
  freeze_policy_steps: 0
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.9
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: tanh

epsilon_gym/Highway-v0:
  n_timesteps: 150000

epsilon_gym/CutIn-v0:
  n_timesteps: 150000

epsilon_gym/Merge-v0:
  n_timesteps: 150000
  gamma: 0.95

epsilon_gym/StopAndGo-v0:
  n_timesteps: 150000
