"""The ego's route as the planners see it, beyond the lane changes left per lane
(``traffic/route.py``): how urgent reaching the goal is from the distance left to the route's
end, and where a lane change is geometrically open. Shared by EUDM, MPDM, the EPSILON pipeline
and the ``idm`` baseline (docs/design/eudm.md, "Route")."""

from __future__ import annotations

import numpy as np

from ..traffic.road import RoadGeometry
from ..traffic.route import RouteLanes

END_MARGIN = 10.0  # [m] no lane change into an ending lane this close to its end
ADJACENT_TOLERANCE = 0.25  # [m] lanes whose edges are at most this far apart touch
SETTLE_TIME = 5.0  # [s] a lane change counts as under way this long after it starts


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
