# The full training study on the route scenarios (docs/training.md, "Study"): BC, DAgger, PPO
# and BC -> PPO against the EPSILON expert, 5 training seeds, semantic actions on all three
# scenarios and continuous actions on Exit-v0; reported on the hard-test seeds. Budgets and
# the expected CPU hours: docs/training.md.
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes.yml --out runs/hard_routes
#   epsilon-gym study report runs/hard_routes --out docs/
name: hard-routes
envs:
  epsilon_gym/Exit-v0: [semantic, continuous]
  epsilon_gym/LaneDrop-v0: [semantic]
  epsilon_gym/RampMerge-v0: [semantic]
methods: [bc, dagger, ppo, bc+ppo]
experts: {semantic: eudm, continuous: eudm+ssc}
seeds: [0, 1, 2, 3, 4]
budgets:
  demo_episodes: 100              # per (env, action type), shared by bc, dagger and bc+ppo
  dagger_rounds: 5
  dagger_episodes_per_round: 10
  ppo_steps: 200000               # ppo and bc+ppo
  eval_interval: 25000            # a curve point every 25k env steps
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curves
eval_seeds: "20000-20199"         # the hard-test seeds
env_config: {}
demo_noise: {continuous: 0.1}     # DART: BC from the continuous expert needs recovery states
baseline: idm
hyperparams:
  dagger: {n_envs: 2}
  ppo: {n_envs: 8, n_steps: 128, batch_size: 256}   # 25000 and 200000 are multiples of 8
  bc+ppo: {freeze_policy_steps: 4096, learning_rate: 1.0e-4, ent_coef: 0.0}
