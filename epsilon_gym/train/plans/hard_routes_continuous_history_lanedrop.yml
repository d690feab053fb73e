# Imitation with continuous actions on LaneDrop-v0 with a one-step action history in the
# observation: hard_routes_continuous_lanedrop.yml (BC and DAgger from eudm+ssc, the same 100
# demos at 10 Hz with DART noise, DAgger 6 rounds of 8 episodes, 3 training seeds) with each
# vehicle's last applied acceleration and steering (`accel`, `steer`) added to the route
# scenarios' nine kinematics features, reported on the first 50 hard-test seeds
# (docs/training.md, "Results: continuous actions on LaneDrop-v0").
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_continuous_history_lanedrop.yml --out runs/hard_routes_continuous_history_lanedrop --workers 2
#   epsilon-gym study report runs/hard_routes_continuous_history_lanedrop --out docs/study_continuous_history_lanedrop/ --workers 2
name: hard-routes-continuous-history-lanedrop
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
env_config:
  observation:
    type: kinematics
    vehicles_count: 7
    features: [presence, x, y, vx, vy, cos_h, sin_h, route_distance, route_changes, accel, steer]
    x_range: 100.0
    speed_range: 40.0
    route_range: 1000.0
demo_noise: {continuous: 0.1}     # DART, as without the history
baseline: idm
hyperparams:
  dagger: {n_envs: 2, beta_rounds: 2}
