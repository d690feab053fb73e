# Imitation and RL with continuous actions on LaneDrop-v0, a one-step action history in the
# observation: each vehicle's last applied acceleration and steering (`accel`, `steer`) added
# to the route scenarios' nine kinematics features. BC and DAgger from eudm+ssc as in
# hard_routes_continuous_lanedrop.yml (the same 100 demos at 10 Hz with DART noise, DAgger 6
# rounds of 8 episodes); PPO from scratch and BC -> PPO (from each seed's BC model), 1 M env
# steps each (at 10 Hz: 28 h of driving) in 128 batched worlds with the settings of
# hard_routes_bc_ppo_seeds.yml; 5 training seeds, reported on the first 50 hard-test seeds
# (docs/training.md, "Results: continuous actions on LaneDrop-v0").
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_continuous_history_lanedrop.yml --out runs/hard_routes_continuous_history_lanedrop --workers 2
#   epsilon-gym study report runs/hard_routes_continuous_history_lanedrop --out docs/study_continuous_history_lanedrop/ --workers 2
name: hard-routes-continuous-history-lanedrop
envs:
  epsilon_gym/LaneDrop-v0: [continuous]
methods: [bc, dagger, ppo, bc+ppo]
experts: {continuous: eudm+ssc}
seeds: [0, 1, 2, 3, 4]
budgets:
  demo_episodes: 100              # shared by bc and dagger
  dagger_rounds: 6
  dagger_episodes_per_round: 8
  ppo_steps: 1000000
  eval_interval: 100000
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
  ppo: {n_envs: 128, n_steps: 64, batch_size: 512, n_epochs: 5, vec_env: native}
  bc+ppo: {freeze_policy_steps: 16384, learning_rate: 1.0e-4, ent_coef: 0.0}
