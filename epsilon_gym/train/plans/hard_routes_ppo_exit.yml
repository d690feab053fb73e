# PPO on Exit-v0 (semantic actions, the route in the observation), from scratch and from BC
# (bc+ppo, BC from 100 eudm demos), one training seed to 1 M env steps in 128 batched worlds
# (ppo_scale.yml's rollout and update shape), a curve point every 100 k steps, reported on the
# first 50 hard-test seeds (docs/training.md, "Results: PPO on Exit-v0").
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_ppo_exit.yml --out runs/hard_routes_ppo_exit
#   epsilon-gym study report runs/hard_routes_ppo_exit --out docs/study_ppo_exit/
name: hard-routes-ppo-exit
envs:
  epsilon_gym/Exit-v0: [semantic]
methods: [bc, ppo, bc+ppo]
experts: {semantic: eudm}
seeds: [0]
budgets:
  demo_episodes: 100              # bc and bc+ppo
  dagger_rounds: 1
  dagger_episodes_per_round: 1
  ppo_steps: 1000000
  eval_interval: 100000
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curve
eval_seeds: "20000-20049"         # the first 50 hard-test seeds, as the imitation study
env_config: {}
baseline: idm
hyperparams:
  ppo: {n_envs: 128, n_steps: 64, batch_size: 512, n_epochs: 5, vec_env: native}
  bc+ppo: {freeze_policy_steps: 16384, learning_rate: 1.0e-4, ent_coef: 0.0}
