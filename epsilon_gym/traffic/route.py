"""Lane changes left from every lane to a route's goal lanes (through the road's left/right
links) and the side toward them: shared by the env's route observation features and the
planners (``planners/route.py``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .road import RoadGeometry
from .scene import Route
from .state import KEEP, LEFT, RIGHT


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
