"""The array traffic world shared by the envs and the planners: road, state, models, one tick."""
