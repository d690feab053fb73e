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
    heading0: float = field(init=False, repr=False)  # [rad] world heading of segment 0
    kappa_s: np.ndarray = field(init=False, repr=False)  # segment mid arc lengths [m]
    kappa_world: np.ndarray = field(init=False, repr=False)  # [1/m] curvature there, +y-positive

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
        u = self.seg_dir
        object.__setattr__(self, "heading0", np.arctan2(u[0, 1], u[0, 0]))
        mid = self.s_cum[:-1] + 0.5 * seg_len
        kappa = np.zeros(len(seg_len))
        if len(seg_len) >= 2:  # heading change per arc length between segment midpoints
            kappa = np.gradient(np.unwrap(np.arctan2(u[:, 1], u[:, 0])), mid)
        object.__setattr__(self, "kappa_s", mid)
        object.__setattr__(self, "kappa_world", kappa)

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


def _frozen(values, dtype=float) -> np.ndarray:
    a = np.array(values, dtype=dtype)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class RoadGeometry:
    """All lanes of a scenario; lane ``i`` is ``lanes[i]``. The per-lane arrays (``widths``,
    ``speed_limits``, ``left_ids``, ``right_ids``, ``lengths``, ``ends``) are built once and
    read-only."""

    lanes: tuple[Lane, ...]
    parallel_x: bool = field(init=False, default=False)  # all lanes straight along +x

    def __len__(self) -> int:
        return len(self.lanes)

    def __post_init__(self) -> None:
        lanes = self.lanes
        parallel = all(ln.is_straight and abs(ln.seg_dir[0, 1]) < 1e-12 and ln.seg_dir[0, 0] > 0
                       for ln in lanes)
        ends = _frozen([ln.ends for ln in lanes], bool)
        x0 = _frozen([ln.points[0, 0] for ln in lanes])
        x1 = _frozen([ln.points[-1, 0] for ln in lanes])
        w = _frozen([ln.width for ln in lanes])
        arrays = dict(
            _x0=x0, _x1=x1, _y0=_frozen([ln.points[0, 1] for ln in lanes]), _w=w, _ends=ends,
            # lane extent along x that counts as "on" the lane, and half widths (lane_frame)
            _on_lo=_frozen(x0 - 1.0), _on_hi=_frozen(x1 + np.where(ends, 0.0, 1.0)),
            _half_w=_frozen(0.5 * w),
            _speed_limits=_frozen([ln.speed_limit for ln in lanes]),
            _left_ids=_frozen([ln.left for ln in lanes], np.int64),
            _right_ids=_frozen([ln.right for ln in lanes], np.int64),
            _lengths=_frozen([ln.length for ln in lanes]),
        )
        for k, v in arrays.items():
            object.__setattr__(self, k, v)
        object.__setattr__(self, "parallel_x", parallel)
        # parallel lanes starting at one x: every lane orders vehicles alike (one sort)
        object.__setattr__(self, "_one_order", parallel and bool(np.all(x0 == x0[0])))

    @property
    def speed_limits(self) -> np.ndarray:
        """(L,) [m/s]"""
        return self._speed_limits

    @property
    def widths(self) -> np.ndarray:
        """(L,) [m]"""
        return self._w

    @property
    def left_ids(self) -> np.ndarray:
        """(L,) id of the lane on the left, -1 if none"""
        return self._left_ids

    @property
    def right_ids(self) -> np.ndarray:
        """(L,) id of the lane on the right, -1 if none"""
        return self._right_ids

    @property
    def lengths(self) -> np.ndarray:
        """(L,) arc lengths [m]"""
        return self._lengths

    @property
    def ends(self) -> np.ndarray:
        """(L,) lanes that stop at their end (bool)"""
        return self._ends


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
