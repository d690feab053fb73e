"""The ego's route as the planners see it: lane changes left to a goal lane per lane id (through
the road's left/right links), the side toward it, how urgent reaching it is from the distance
left to the route's end, and where a lane change is geometrically open. Shared by EUDM, MPDM,
the EPSILON pipeline and the ``idm`` baseline (docs/design/eudm.md, "Route")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..traffic.road import RoadGeometry
from ..traffic.scene import Route
from ..traffic.state import KEEP, LEFT, RIGHT

END_MARGIN = 10.0  # [m] no lane change into an ending lane this close to its end
ADJACENT_TOLERANCE = 0.25  # [m] lanes whose edges are at most this far apart touch
SETTLE_TIME = 5.0  # [s] a lane change counts as under way this long after it starts


@dataclass(frozen=True)
class RouteLanes:
    """``route`` on a road of L lanes: ``changes`` (L,) lane changes from each lane to the
    nearest goal lane (L where none is reachable), ``toward`` (L,) the lateral action one change
    closer (KEEP in a goal lane or where none is reachable)."""

    route: Route
    changes: np.ndarray
    toward: np.ndarray

    def distance(self, x: float) -> float:
        """Distance [m] along x from ``x`` to the route's end (>= 0)."""
        return self.route.distance_to_goal(x)


def route_lanes(route: Route, road: RoadGeometry) -> RouteLanes:
    """Breadth-first over the lane links from the goal lanes (a handful of lanes, no vehicles)."""
    n = len(road)
    bad = [g for g in route.goal_lanes if not 0 <= int(g) < n]
    if bad or not route.goal_lanes:
        raise ValueError(f"route.goal_lanes must be lane ids in 0..{n - 1}, "
                         f"got {route.goal_lanes!r}")
    changes = np.full(n, n, dtype=np.int64)
    toward = np.full(n, KEEP, dtype=np.int64)
    frontier = sorted({int(g) for g in route.goal_lanes})
    changes[frontier] = 0
    depth = 0
    while frontier:
        depth += 1
        nxt = []
        for lane in frontier:
            for nb, action in ((road.lanes[lane].left, RIGHT), (road.lanes[lane].right, LEFT)):
                if nb >= 0 and changes[nb] > depth:  # nb reaches ``lane`` by ``action``
                    changes[nb], toward[nb] = depth, action
                    nxt.append(nb)
        frontier = nxt
    return RouteLanes(route, changes, toward)


def settles_before_end(lanes: RouteLanes, lane: np.ndarray, target: np.ndarray,
                       x: np.ndarray, speed: float) -> np.ndarray:
    """False for a change from ``lane`` to ``target`` (lane ids) starting at world x [m] at
    ``speed`` [m/s] that brings the ego no closer to the goal and would still be under way
    (``SETTLE_TIME``) when it passes the route's end, where it must be inside a goal lane."""
    x = np.asarray(x, dtype=float)
    end = lanes.route.end_x
    under_way = (x < end) & (x + speed * SETTLE_TIME >= end)
    closer = lanes.changes[target] < lanes.changes[lane]
    return ~(under_way & ~closer & (np.asarray(target) != np.asarray(lane)))


def urgency(distance: np.ndarray | float, changes: np.ndarray | int, lc_distance: float,
            horizon: float, cap: float) -> np.ndarray:
    """How pressing the remaining ``changes`` lane changes are with ``distance`` [m] left:
    0 while the slack distance - changes * ``lc_distance`` [m] exceeds ``horizon`` [m], rising
    linearly to 1 at zero slack and on to ``cap`` behind schedule; 0 in a goal lane."""
    slack = np.asarray(distance, dtype=float) - np.asarray(changes) * lc_distance
    u = np.clip(1.0 - slack / horizon, 0.0, cap)
    return np.where(np.asarray(changes) > 0, u, 0.0)


def lane_change_open(road: RoadGeometry, lane: np.ndarray, target: np.ndarray,
                     x: np.ndarray) -> np.ndarray:
    """Whether a change from ``lane`` to its neighbour ``target`` (lane ids, same shapes) can
    start at world x [m]: the target lane exists there (an ending one at least ``END_MARGIN``
    before its end) and touches the current lane (edges at most ``ADJACENT_TOLERANCE`` apart,
    so the ego never crosses off-road, e.g. from a ramp still converging). True where
    ``target == lane`` (no change)."""
    lane, target, x = np.broadcast_arrays(np.asarray(lane), np.asarray(target),
                                          np.asarray(x, dtype=float))
    shape = lane.shape
    lane, target, x = lane.ravel(), target.ravel(), x.ravel()
    ok = np.ones(lane.shape, dtype=bool)
    pairs = np.unique(np.stack([lane.ravel(), target.ravel()], axis=1), axis=0)
    for a, b in pairs:  # per pair of lane ids (a handful), not per vehicle
        if a == b or a < 0 or b < 0:
            continue
        m = (lane == a) & (target == b)
        la, lb = road.lanes[int(a)], road.lanes[int(b)]
        x0, x1 = lb.x_range
        xm = x[m]
        exists = (xm >= x0) & (xm <= x1 - (END_MARGIN if lb.ends else 0.0))
        gap = np.abs(np.interp(xm, lb.points[:, 0], lb.points[:, 1])
                     - np.interp(xm, la.points[:, 0], la.points[:, 1]))
        ok[m] = exists & (gap <= 0.5 * (la.width + lb.width) + ADJACENT_TOLERANCE)
    return ok.reshape(shape)
