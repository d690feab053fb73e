"""Demonstrations (Minari), behaviour cloning, DAgger and RL (stable-baselines3).

Modules: ``collect`` (expert rollouts -> Minari dataset), ``expert`` (``ExpertActionWrapper``),
``datasets`` (load demonstrations), ``bc``, ``dagger``, ``rl`` (PPO/DQN/SAC from YAML
hyperparameters), ``cli`` / ``collect_cli`` (the ``train`` and ``collect`` subcommands).
Heavy imports (torch, SB3, Minari) happen inside the functions that need them.
"""
