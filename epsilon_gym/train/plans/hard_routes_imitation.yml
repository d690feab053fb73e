# The imitation half of the training study at a budget the 2-core machine trains in under an
# hour (docs/training.md, "Study"): BC and DAgger from the EPSILON expert, 5 training seeds,
# semantic actions on the three route scenarios, reported on the first 50 hard-test seeds.
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_imitation.yml --out runs/hard_routes_imitation --workers 2
#   epsilon-gym study report runs/hard_routes_imitation --out docs/study_imitation/ --workers 2
name: hard-routes-imitation
envs:
  epsilon_gym/Exit-v0: [semantic]
  epsilon_gym/LaneDrop-v0: [semantic]
  epsilon_gym/RampMerge-v0: [semantic]
methods: [bc, dagger]
experts: {semantic: eudm}
seeds: [0, 1, 2, 3, 4]
budgets:
  demo_episodes: 100              # per env, shared by bc and dagger
  dagger_rounds: 2
  dagger_episodes_per_round: 8
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curves
eval_seeds: "20000-20049"         # the first 50 hard-test seeds
env_config: {}
baseline: idm
hyperparams:
  dagger: {n_envs: 2}
