# DAgger with more rounds on LaneDrop-v0 (semantic actions, the route in the observation):
# hard_routes_imitation.yml's LaneDrop-v0 runs (the same 100 demos, BC, 3 training seeds) with
# DAgger taken from 2 to 6 rounds of 8 episodes, reported on the first 50 hard-test seeds
# (docs/training.md, "Results: imitation on the route scenarios").
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_dagger_lanedrop.yml --out runs/hard_routes_dagger_lanedrop --workers 2
#   epsilon-gym study report runs/hard_routes_dagger_lanedrop --out docs/study_dagger_lanedrop/ --workers 2
name: hard-routes-dagger-lanedrop
envs:
  epsilon_gym/LaneDrop-v0: [semantic]
methods: [bc, dagger]
experts: {semantic: eudm}
seeds: [0, 1, 2]
budgets:
  demo_episodes: 100              # shared by bc and dagger
  dagger_rounds: 6
  dagger_episodes_per_round: 8
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curves
eval_seeds: "20000-20049"         # the first 50 hard-test seeds
env_config: {}
baseline: idm
hyperparams:
  dagger: {n_envs: 2}
