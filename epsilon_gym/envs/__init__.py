"""Gymnasium envs on highway-env, stepped by the array traffic model of ``epsilon_gym.traffic``."""
