# BC -> PPO on the three route scenarios (semantic actions, the route in the observation; on
# Exit-v0 PPO from scratch never takes the exit): PPO from each seed's BC model (100 eudm
# demos), 5 training seeds, 300 k
# env steps in 128 batched worlds (ppo_scale.yml's rollout and update shape; learning rate
# 1e-4, no entropy bonus, the policy frozen for the first 16 384 steps), a curve point every
# 100 k steps, reported on the first 50 hard-test seeds (docs/training.md, "Results: PPO on
# Exit-v0").
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_bc_ppo_seeds.yml --out runs/hard_routes_bc_ppo5 --workers 2
#   epsilon-gym study report runs/hard_routes_bc_ppo5 --out docs/study_bc_ppo_seeds/ --workers 2
name: hard-routes-bc-ppo-seeds
envs:
  epsilon_gym/Exit-v0: [semantic]
  epsilon_gym/LaneDrop-v0: [semantic]
  epsilon_gym/RampMerge-v0: [semantic]
methods: [bc, bc+ppo]
experts: {semantic: eudm}
seeds: [0, 1, 2, 3, 4]
budgets:
  demo_episodes: 100              # the imitation study's demos
  dagger_rounds: 1
  dagger_episodes_per_round: 1
  ppo_steps: 300000
  eval_interval: 100000
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curves
eval_seeds: "20000-20049"         # the first 50 hard-test seeds
env_config: {}
baseline: idm
hyperparams:
  ppo: {n_envs: 128, n_steps: 64, batch_size: 512, n_epochs: 5, vec_env: native}
  bc+ppo: {freeze_policy_steps: 16384, learning_rate: 1.0e-4, ent_coef: 0.0}
