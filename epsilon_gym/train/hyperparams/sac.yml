# SAC hyperparameters (continuous actions) in rl-zoo3's format; see ppo.yml for the keys, the
# `project` section and the rl-zoo3 command (with --algo sac).
default: &default
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 2
  env_kwargs:
    config:
      action: {type: continuous}
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.9
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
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
