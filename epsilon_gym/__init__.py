"""epsilon-gym: interactive highway traffic, the EPSILON planner as expert, and SB3 agents."""

__version__ = "0.1.0"
