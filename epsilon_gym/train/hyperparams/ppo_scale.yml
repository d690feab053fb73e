# PPO at scale: the many-worlds recipe for 1 M steps in one native vector env. A --hyperparams
# file (flat overrides of ppo.yml, whose other values it keeps), for epsilon-gym train only:
#   epsilon-gym train ppo --env epsilon_gym/Highway-v0 --out runs/ppo_scale \
#     --hyperparams epsilon_gym/train/hyperparams/ppo_scale.yml
# 128 worlds x 64 steps = 8192 samples per update (122 updates per 1 M steps), 5 epochs of 16
# minibatches of 512: about 3 CPU-minutes of updates per 1 M samples, against about 22 for
# ppo.yml's 10 epochs of batch 64. Measurements and commands: docs/training.md (PPO at scale).
n_timesteps: 1000000
n_envs: 128
n_steps: 64
batch_size: 512
n_epochs: 5
vec_env: native
checkpoint_freq: 100000
