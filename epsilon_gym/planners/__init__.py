"""Planners: EUDM behaviour planning, SSC motion planning, trajectory tracking, baselines."""
