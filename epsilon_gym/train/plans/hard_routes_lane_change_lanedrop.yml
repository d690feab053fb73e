# Imitation on LaneDrop-v0 with the lane change under way in the observation: BC and DAgger
# (6 rounds of 8 episodes) from eudm, semantic actions, the route scenarios' nine kinematics
# features plus `lane_change` (the ego's last lateral command until its change completes),
# 100 demos, reported on the first 50 hard-test seeds (docs/training.md, "Results: imitation
# on the route scenarios"). Compare with hard_routes_dagger_lanedrop.yml (the same without it).
#   epsilon-gym study run epsilon_gym/train/plans/hard_routes_lane_change_lanedrop.yml --out runs/hard_routes_lane_change_lanedrop
#   epsilon-gym study report runs/hard_routes_lane_change_lanedrop --out docs/study_lane_change_lanedrop/ --workers 2
name: hard-routes-lane-change-lanedrop
envs:
  epsilon_gym/LaneDrop-v0: [semantic]
methods: [bc, dagger]
experts: {semantic: eudm}
seeds: [0]
budgets:
  demo_episodes: 100              # shared by bc and dagger
  dagger_rounds: 6
  dagger_episodes_per_round: 8
curve_seeds: "1000-1004"          # hard-dev seeds scored for the learning curves
eval_seeds: "20000-20049"         # the first 50 hard-test seeds
env_config:
  observation:
    type: kinematics
    features: [presence, x, y, vx, vy, cos_h, sin_h, route_distance, route_changes, lane_change]
baseline: idm
hyperparams:
  dagger: {n_envs: 2}
