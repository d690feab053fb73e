# PPO hyperparameters in rl-zoo3's format: one complete section per env id (YAML merge keys
# reuse `default`), each rl-zoo3 loads unchanged:
#   python -m rl_zoo3.train --algo ppo --env epsilon_gym/Highway-v0 --gym-packages epsilon_gym \
#     --conf-file epsilon_gym/train/hyperparams/ppo.yml
# Keys: policy, n_timesteps, n_envs, env_kwargs.config (the env config, `env_config` in
# `epsilon-gym train`), policy_kwargs (rl-zoo3's "dict(...)" string: literals and nn.<activation>
# only); every other key goes to stable_baselines3.PPO(...). learning_rate / clip_range may be
# "lin_<value>" (linear decay to 0).
# `project` is read by `epsilon-gym train` only (rl-zoo3 reads the env-id sections and `default`):
# vec_env (native: one batched vector env | subproc | dummy), checkpoint_freq (env steps),
# keep_checkpoints (newest kept; 0 = all), freeze_policy_steps (BC hand-off: train only the
# value head for the first N steps); its own `default` and env-id sections.
# The sections below are the published runs' settings. For 1 M steps in many worlds add
# `--hyperparams epsilon_gym/train/hyperparams/ppo_scale.yml` (128 worlds, cheap updates).
default: &default
  policy: MlpPolicy
  n_timesteps: 100000
  n_envs: 2
  env_kwargs: {config: {}}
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
  policy_kwargs: "dict(net_arch=[256, 256], activation_fn=nn.Tanh)"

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
    freeze_policy_steps: 0
