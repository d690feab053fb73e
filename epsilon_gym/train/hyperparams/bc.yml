# Behaviour cloning: maximum likelihood of the expert's actions under an SB3 ActorCriticPolicy
# (saved as a PPO model). policy_kwargs should match ppo.yml's for a BC -> PPO hand-off.
# env_config: null means "the config the dataset was recorded with".
default:
  epochs: 100
  batch_size: 256
  learning_rate: 1.0e-3
  l2_weight: 0.0
  ent_weight: 1.0e-3
  val_fraction: 0.1
  patience: 10
  max_episodes: null
  env_config: null
  policy_kwargs:
    net_arch: [256, 256]
    activation_fn: tanh

epsilon_gym/Highway-v0: {}
epsilon_gym/CutIn-v0: {}
epsilon_gym/Merge-v0: {}
epsilon_gym/StopAndGo-v0: {}
epsilon_gym/Exit-v0: {}
epsilon_gym/LaneDrop-v0: {}
epsilon_gym/RampMerge-v0: {}
