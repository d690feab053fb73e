# Imitation with continuous actions on LaneDrop-v0 (the route in the observation): BC and
# DAgger from eudm+ssc (10 Hz), 100 demos collected with DART noise, DAgger 6 rounds of 8
# episodes (the expert's share 0.5, 0.25, then 0), 3 training seeds, reported on the first 50
# hard-test seeds (docs/training.md, "Results: continuous actions on LaneDrop-v0"). Run first
# with 3 rounds, then extended in place (`study run --resume`).
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_continuous_lanedrop.yml --out runs/hard_routes_continuous_lanedrop --workers 2
#   epsilon-gym study report runs/hard_routes_continuous_lanedrop --out docs/study_continuous_lanedrop/ --workers 2
name: hard-routes-continuous-lanedrop
envs:
  epsilon_gym/LaneDrop-v0: [continuous]
methods: [bc, dagger]
experts: {continuous: eudm+ssc}
seeds: [0, 1, 2]
budgets:
  demo_episodes: 100              # shared by bc and dagger
  dagger_rounds: 6
  dagger_episodes_per_round: 8
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curves
eval_seeds: "20000-20049"         # the first 50 hard-test seeds
env_config: {}
demo_noise: {continuous: 0.1}     # DART: BC from the continuous expert needs recovery states
baseline: idm
hyperparams:
  dagger: {n_envs: 2, beta_rounds: 2}
