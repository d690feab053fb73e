"""Hand-built ``Scene``s for tests and examples (no env): vehicles placed by lane, arc length,
lateral offset and lateral speed on a straight highway."""

from __future__ import annotations

import numpy as np

from ...traffic.frenet import to_cartesian
from ...traffic.road import RoadGeometry, straight_highway
from ...traffic.scene import EgoState, Scene


def make_scene(agents: list[dict] = (), ego_lane: int = 1, ego_s: float = 500.0, ego_speed: float = 25.0,
               lanes: int = 3, time: float = 0.0, road: RoadGeometry | None = None,
               desired_speed: float = 30.0, position_std: float = 0.0,
               ego_target_lane: int | None = None, heading_std: float = 0.0) -> Scene:
    """A scene on ``straight_highway(lanes)``. Each agent is a dict with ``lane``, ``ds`` [m]
    (centre ahead of the ego along the road), ``speed`` [m/s] and optional ``d`` [m] (offset
    from its lane centre, left-positive), ``d_dot`` [m/s] (lateral speed, left-positive),
    ``id``, ``length``, ``width``. ``position_std`` [m] and ``heading_std`` [rad] are the noise
    levels the scene reports (no noise is added)."""
    road = road or straight_highway(lanes)
    ex, ey, eh = (float(v) for v in to_cartesian(road.lanes[ego_lane], ego_s, 0.0))
    ego = EgoState(x=ex, y=ey, heading=eh, speed=ego_speed, accel=0.0, length=5.0, width=2.0,
                   lane=ego_lane, target_lane=ego_lane if ego_target_lane is None else ego_target_lane)
    xs, ys, hs, vs, ids, ls, ws = [], [], [], [], [], [], []
    for k, a in enumerate(agents):
        x, y, h = to_cartesian(road.lanes[a["lane"]], ego_s + a["ds"], a.get("d", 0.0))
        v = float(a["speed"])
        dpsi = np.arcsin(np.clip(a.get("d_dot", 0.0) / max(v, 1e-6), -1.0, 1.0))
        xs.append(float(x))
        ys.append(float(y))
        hs.append(float(h) - float(dpsi))  # world heading = lane heading - left-positive offset
        vs.append(v)
        ids.append(int(a.get("id", k + 1)))
        ls.append(float(a.get("length", 5.0)))
        ws.append(float(a.get("width", 2.0)))
    arr = lambda v, dt=float: np.array(v, dtype=dt)  # noqa: E731
    return Scene(time=time, ego=ego, road=road, speed_limit=road.lanes[ego_lane].speed_limit,
                 desired_speed=desired_speed, ids=arr(ids, np.int64), x=arr(xs), y=arr(ys),
                 heading=arr(hs), speed=arr(vs), length=arr(ls), width=arr(ws),
                 position_std=position_std, heading_std=heading_std)
