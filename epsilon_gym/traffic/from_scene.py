"""Build an imagined traffic world from what the ego perceives (``Scene``)."""

from __future__ import annotations

import numpy as np

from .drivers import PLANNER_DEFAULT_AGENT
from .ego_control import EGO_PARAMS
from .neighbours import lane_frame
from .scene import Scene
from .state import Traffic, make_traffic


def traffic_from_scene(scene: Scene, agent_params: dict | None = None,
                       select: np.ndarray | None = None) -> Traffic:
    """An unbatched world: the ego (index 0, ``EGO_PARAMS``, desired speed capped by the speed
    limit, MOBIL off) and the perceived vehicles ``select`` (indices into the scene's arrays;
    default all) with *estimated* driver parameters ``agent_params`` (default
    ``PLANNER_DEFAULT_AGENT``; desired speed = perceived speed), keeping their nearest lane
    and MOBIL off. Never reads hidden parameters: the scene has none.
    """
    idx = np.arange(scene.n) if select is None else np.asarray(select, dtype=int)
    p = dict(PLANNER_DEFAULT_AGENT if agent_params is None else agent_params)
    e = scene.ego
    m = len(idx)
    cat = lambda ego_value, arr: np.concatenate([[ego_value], np.broadcast_to(arr, (m,))])  # noqa: E731
    v_ref = min(scene.desired_speed, scene.speed_limit)
    tr = make_traffic(
        m + 1,
        x=cat(e.x, scene.x[idx]), y=cat(e.y, scene.y[idx]),
        heading=cat(e.heading, scene.heading[idx]),
        speed=cat(e.speed, scene.speed[idx]), accel=cat(e.accel, 0.0),
        length=cat(e.length, scene.length[idx]), width=cat(e.width, scene.width[idx]),
        lane=cat(e.lane, 0), target_lane=cat(e.target_lane, 0),
        v0=cat(v_ref, p.pop("v0", scene.speed[idx])), mobil=False,
        **{k: cat(EGO_PARAMS[k], v) for k, v in p.items() if k in EGO_PARAMS},
    )
    frame = lane_frame(scene.road, tr)
    tr.lane = frame.nearest.copy()
    tr.target_lane[1:] = tr.lane[1:]
    return tr
