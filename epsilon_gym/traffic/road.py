"""Lane geometry as arrays: polyline centre lines, widths, speed limits and lane adjacency.

World frame is highway-env's: x forward, **y down**, lane ids growing to the right (+y).
Vehicles are ordered along a lane by their projection onto that lane's centre line.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

LANE_WIDTH = 4.0  # [m], highway-env's AbstractLane.DEFAULT_WIDTH


@dataclass(frozen=True)
class Lane:
    """One lane: a centre-line polyline sampled in the world frame.

    ``points`` (K, 2) [m] must be strictly increasing in x (every lane here is a graph over x),
    which lets the Frenet projection find its segment by binary search.
    ``left``/``right`` are the ids of the adjacent lanes (-1: none); ``ends`` marks a lane that
    stops at its end (an on-ramp's acceleration lane): vehicles treat its end as a standing
    obstacle and must leave it before.
    """

    points: np.ndarray
    width: float = LANE_WIDTH
    speed_limit: float = 30.0
    left: int = -1
    right: int = -1
    ends: bool = False
    s_cum: np.ndarray = field(init=False, repr=False)
    seg_dir: np.ndarray = field(init=False, repr=False)
    seg_len: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(f"lane points must be (K>=2, 2), got {pts.shape}")
        if np.any(np.diff(pts[:, 0]) <= 0):
            raise ValueError("lane points must be strictly increasing in x")
        seg = np.diff(pts, axis=0)
        seg_len = np.hypot(seg[:, 0], seg[:, 1])
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "seg_len", seg_len)
        object.__setattr__(self, "seg_dir", seg / seg_len[:, None])
        object.__setattr__(self, "s_cum", np.concatenate([[0.0], np.cumsum(seg_len)]))

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return float(self.s_cum[-1])

    @property
    def is_straight(self) -> bool:
        return len(self.points) == 2

    @property
    def x_range(self) -> tuple[float, float]:
        return float(self.points[0, 0]), float(self.points[-1, 0])


@dataclass(frozen=True)
class RoadGeometry:
    """All lanes of a scenario; lane ``i`` is ``lanes[i]``."""

    lanes: tuple[Lane, ...]
    parallel_x: bool = field(init=False, default=False)  # all lanes straight along +x

    def __len__(self) -> int:
        return len(self.lanes)

    def __post_init__(self) -> None:
        lanes = self.lanes
        parallel = all(ln.is_straight and abs(ln.seg_dir[0, 1]) < 1e-12 and ln.seg_dir[0, 0] > 0
                       for ln in lanes)
        object.__setattr__(self, "parallel_x", parallel)
        object.__setattr__(self, "_x0", np.array([ln.points[0, 0] for ln in lanes]))
        object.__setattr__(self, "_x1", np.array([ln.points[-1, 0] for ln in lanes]))
        object.__setattr__(self, "_y0", np.array([ln.points[0, 1] for ln in lanes]))
        object.__setattr__(self, "_w", np.array([ln.width for ln in lanes]))
        object.__setattr__(self, "_ends", np.array([ln.ends for ln in lanes]))

    @property
    def speed_limits(self) -> np.ndarray:
        return np.array([ln.speed_limit for ln in self.lanes])

    @property
    def widths(self) -> np.ndarray:
        return np.array([ln.width for ln in self.lanes])

    @property
    def left_ids(self) -> np.ndarray:
        return np.array([ln.left for ln in self.lanes], dtype=np.int64)

    @property
    def right_ids(self) -> np.ndarray:
        return np.array([ln.right for ln in self.lanes], dtype=np.int64)


def straight_highway(
    lanes_count: int = 4,
    length: float = 10000.0,
    width: float = LANE_WIDTH,
    speed_limit: float = 30.0,
) -> RoadGeometry:
    """Parallel straight lanes: lane i runs from (0, i*width) to (length, i*width), as in
    highway-env's ``RoadNetwork.straight_road_network``."""
    lanes = []
    for i in range(lanes_count):
        lanes.append(
            Lane(
                points=np.array([[0.0, i * width], [length, i * width]]),
                width=width,
                speed_limit=speed_limit,
                left=i - 1 if i > 0 else -1,
                right=i + 1 if i < lanes_count - 1 else -1,
            )
        )
    return RoadGeometry(tuple(lanes))
