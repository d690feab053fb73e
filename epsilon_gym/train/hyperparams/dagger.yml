# DAgger: round 0 clones `initial_episodes` demonstrations (from --dataset); each later round
# rolls out the learner mixed with the expert (the expert's action is executed with
# probability beta), labels every visited state with the expert (ExpertActionWrapper),
# aggregates and retrains. beta_schedule: constant (beta_start), linear (beta_start -> 0 over
# beta_rounds rounds) or exponential (beta_start * beta_decay ** (round - 1)).
# `bc` overrides bc.yml for the retraining; env_config: null = the dataset's config.
default:
  expert: eudm
  rounds: 6
  initial_episodes: 10
  episodes_per_round: 10
  n_envs: 2
  vec_env: native
  beta_schedule: linear
  beta_start: 0.5
  beta_decay: 0.5
  beta_rounds: 3
  deterministic: true
  warm_start: true
  env_config: null
  bc: {}

epsilon_gym/Highway-v0: {}
epsilon_gym/CutIn-v0: {}
epsilon_gym/Merge-v0: {}
epsilon_gym/StopAndGo-v0: {}
epsilon_gym/Exit-v0: {}
epsilon_gym/LaneDrop-v0: {}
epsilon_gym/RampMerge-v0: {}
