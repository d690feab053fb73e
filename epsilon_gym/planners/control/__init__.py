"""Trajectory tracking (``continuous`` action) and fallback trajectories."""

from .fallback import FallbackConfig, fallback_trajectory
from .tracker import TrackerConfig, TrajectoryTracker

__all__ = ["FallbackConfig", "TrackerConfig", "TrajectoryTracker", "fallback_trajectory"]
