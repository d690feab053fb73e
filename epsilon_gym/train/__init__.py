"""Demonstrations (Minari), behaviour cloning, DAgger and RL (stable-baselines3).

Modules: ``collect`` (expert rollouts -> Minari dataset), ``expert`` (``ExpertActionWrapper``),
``datasets`` (load demonstrations), ``bc``, ``dagger``, ``rl`` (PPO/DQN/SAC from YAML
hyperparameters); the commands are in ``epsilon_gym.cli``. Heavy imports (torch, SB3, Minari)
happen inside the functions that need them. Design: docs/design/train.md.
"""
