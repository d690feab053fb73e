"""What the ego perceives (``Scene``) and what a motion planner outputs (``Trajectory``).

Both live in ``traffic/`` so planners never import ``envs``. World frame (x forward, y down).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .road import RoadGeometry


@dataclass(frozen=True)
class EgoState:
    """The ego's own state (odometry, exact): position [m], heading [rad], speed [m/s],
    acceleration [m/s^2], size [m], current and target lane ids."""

    x: float
    y: float
    heading: float
    speed: float
    accel: float
    length: float
    width: float
    lane: int
    target_lane: int


@dataclass(frozen=True)
class Scene:
    """A sensor snapshot at ``time`` [s]: the ego, the other vehicles within sensor range
    (tracking ``ids`` and noisy ``x, y, heading, speed``, exact sizes), the road, the ego lane's
    speed limit [m/s], the ego's desired speed [m/s] and the configured noise stds
    (position [m], speed [m/s], heading [rad]). Never holds
    hidden driver parameters or intentions."""

    time: float
    ego: EgoState
    road: RoadGeometry
    speed_limit: float
    desired_speed: float
    ids: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    length: np.ndarray
    width: np.ndarray
    position_std: float = 0.0
    speed_std: float = 0.0
    dt: float = 0.1
    heading_std: float = 0.0

    @property
    def n(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class Trajectory:
    """A planned ego trajectory sampled at times ``t`` [s] from the plan's start, world frame:
    x, y [m], heading [rad], speed [m/s], accel [m/s^2], curvature [1/m] (left-positive).
    ``meta`` carries planner-specific data (Frenet samples, corridor cubes, solver status)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    curvature: np.ndarray
    meta: dict = field(default_factory=dict)

    def at(self, t: float) -> dict[str, float]:
        """Linear interpolation of every sampled field at time t [s] (clamped to the ends)."""
        out = {}
        for name in ("x", "y", "speed", "accel", "curvature"):
            out[name] = float(np.interp(t, self.t, getattr(self, name)))
        out["heading"] = float(np.interp(t, self.t, np.unwrap(self.heading)))
        return out
