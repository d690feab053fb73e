# PPO from scratch on Exit-v0 (semantic actions, the route in the observation), five training
# seeds to 1 M env steps in 128 batched worlds (ppo_scale.yml's rollout and update shape), a
# curve point every 100 k steps, reported on the first 50 hard-test seeds (docs/training.md,
# "Results: PPO on Exit-v0"). Seed 0 is hard_routes_ppo_exit.yml's ppo run.
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_ppo_exit_seeds.yml --out runs/hard_routes_ppo_exit5 --workers 2
#   epsilon-gym study report runs/hard_routes_ppo_exit5 --out docs/study_ppo_exit_seeds/
name: hard-routes-ppo-exit-seeds
envs:
  epsilon_gym/Exit-v0: [semantic]
methods: [ppo]
experts: {semantic: eudm}
seeds: [0, 1, 2, 3, 4]
budgets:
  ppo_steps: 1000000
  eval_interval: 100000
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curve
eval_seeds: "20000-20049"         # the first 50 hard-test seeds, as the imitation study
env_config: {}
baseline: idm
hyperparams:
  ppo: {n_envs: 128, n_steps: 64, batch_size: 512, n_epochs: 5, vec_env: native}
