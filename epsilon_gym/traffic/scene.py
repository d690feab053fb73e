"""What the ego perceives (``Scene``) and what a motion planner outputs (``Trajectory``).

Both live in ``traffic/`` so planners never import ``envs``. World frame (x forward, y down).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .road import RoadGeometry
from .state import Traffic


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
class Route:
    """The ego's navigation goal: be in one of ``goal_lanes`` (lane ids) at a world x between
    ``start_x`` and ``end_x`` [m]. In a goal lane at x >= ``start_x`` completes the route;
    passing ``end_x`` in any other lane makes it unreachable (a route failure)."""

    goal_lanes: tuple[int, ...]
    start_x: float
    end_x: float

    def distance_to_goal(self, x: float) -> float:
        """Distance [m] along x from ``x`` to the point the goal must be reached by (>= 0)."""
        return max(float(self.end_x) - float(x), 0.0)


@dataclass(frozen=True)
class Scene:
    """A sensor snapshot at ``time`` [s]: the ego, the other vehicles within sensor range
    (tracking ``ids`` and noisy ``x, y, heading, speed``, exact sizes), the road, the ego lane's
    speed limit [m/s], the ego's desired speed [m/s] and the configured noise stds
    (position [m], speed [m/s], heading [rad]) and the ego's ``route`` (None: no goal, drive
    on). Never holds hidden driver parameters or intentions."""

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
    route: Route | None = None

    @property
    def n(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class FrenetSamples:
    """A trajectory's Frenet profiles on its reference lane at times ``t`` [s]: s [m] (absolute
    arc length) and d [m] (left-positive) with their first three time derivatives."""

    t: np.ndarray
    s: np.ndarray
    s_dot: np.ndarray
    s_ddot: np.ndarray
    s_jerk: np.ndarray
    d: np.ndarray
    d_dot: np.ndarray
    d_ddot: np.ndarray
    d_jerk: np.ndarray


@dataclass(frozen=True)
class BezierPieces:
    """Piecewise Bézier (s, d) profiles: scaled control points ``control_points`` (N, 2, 6),
    piece start times ``t_lo`` (N,) [s] and durations ``T`` (N,) [s]; s is local, measured from
    ``s_offset`` [m] on the reference lane."""

    control_points: np.ndarray
    t_lo: np.ndarray
    T: np.ndarray
    s_offset: float


@dataclass(frozen=True)
class OracleState:
    """Hidden ground truth of the env (copies): the true ``traffic`` arrays (driver parameters
    included), each vehicle's driver ``styles`` index and lateral ``intentions``
    (``traffic.state`` KEEP / LEFT / RIGHT), indexed like ``traffic`` (ego = 0). Only the
    oracle ablation and the tests read it."""

    traffic: Traffic
    styles: np.ndarray
    intentions: np.ndarray


@dataclass(frozen=True)
class TrajectoryMeta:
    """Where a trajectory comes from: the scene time ``t0`` [s] its ``t`` starts at, the
    ``planner`` ("ssc", "fallback", "eudm_rollout"), the fallback ``kind`` (None for a planned
    one), the reference lane id; planner-specific parts (None when absent): the Frenet samples,
    the Bézier pieces and the solver status and iteration count."""

    t0: float = 0.0
    planner: str = ""
    kind: str | None = None
    ref_lane: int | None = None
    frenet: FrenetSamples | None = None
    pieces: BezierPieces | None = None
    solver_status: str = ""
    iterations: int = 0


@dataclass(frozen=True)
class Trajectory:
    """A planned ego trajectory sampled at times ``t`` [s] from the plan's start (``meta.t0``),
    world frame: x, y [m], heading [rad], speed [m/s], accel [m/s^2], curvature [1/m]
    (left-positive)."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    curvature: np.ndarray
    meta: TrajectoryMeta = field(default_factory=TrajectoryMeta)

    def age(self, now: float) -> float:
        """Time [s] since the trajectory's start at scene time ``now`` [s]."""
        return now - float(self.meta.t0)

