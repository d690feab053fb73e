# DQN hyperparameters (semantic or meta actions) in rl-zoo3's format; see ppo.yml for the keys,
# the `project` section and the rl-zoo3 command (with --algo dqn).
default: &default
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 2
  env_kwargs: {config: {}}
  learning_rate: 5.0e-4
  buffer_size: 50000
  learning_starts: 1000
  batch_size: 64
  gamma: 0.9
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 500
  exploration_fraction: 0.3
  exploration_final_eps: 0.05
  policy_kwargs: "dict(net_arch=[256, 256])"

epsilon_gym/Highway-v0:
  <<: *default
  n_timesteps: 150000

epsilon_gym/CutIn-v0:
  <<: *default
  n_timesteps: 150000

epsilon_gym/Merge-v0:
  <<: *default
  n_timesteps: 150000
  gamma: 0.95

epsilon_gym/StopAndGo-v0:
  <<: *default
  n_timesteps: 150000

epsilon_gym/Exit-v0:
  <<: *default
  n_timesteps: 150000

epsilon_gym/LaneDrop-v0:
  <<: *default
  n_timesteps: 150000

epsilon_gym/RampMerge-v0:
  <<: *default
  n_timesteps: 150000

project:
  default:
    vec_env: native
    checkpoint_freq: 10000
    keep_checkpoints: 3
