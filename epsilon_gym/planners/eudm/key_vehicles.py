"""Key vehicles and the worlds the rollouts tile: EPSILON's key-vehicle selection, the imagined
(unbatched) key-vehicle traffic from perception (or, for ``eudm-oracle``, from the env's true
state) and the planning road trimmed to the lanes the simulated vehicles can reach."""

from __future__ import annotations

import numpy as np

from ...traffic.road import RoadGeometry
from ...traffic.scene import OracleState, Scene
from ...traffic.state import LEFT, RIGHT, Traffic
from .config import EudmConfig
from .perception import Perception


def select_key_vehicles(scene: Scene, p: Perception, config: EudmConfig,
                        toward_prob: np.ndarray | None = None) -> np.ndarray:
    """Indices (into the scene) of the key vehicles, at most ``key_vehicles.max_count``.

    As EPSILON: vehicles on the ego lane and its neighbour lanes, within the front range
    clamp(v t_comfort + 100, 30, 170) m and the rear range max(20, 5 |v_other|) m, minus the
    ego lane's vehicles behind the ego. Added: vehicles two lanes over whose probability of
    moving toward the ego side (``toward_prob``) is at least ``key_vehicles.second_lane_prob``.
    Ranking: the nearest vehicle of each (lane, ahead/behind) group first, then the next ones,
    ties by distance.
    """
    if scene.n == 0:
        return np.zeros(0, dtype=np.int64)
    road = scene.road
    ego_lane = int(p.frame.nearest[0])
    v = scene.ego.speed
    kv = config.key_vehicles
    t_comfort = max(kv.comfort_min, v / kv.comfort_div)
    front = np.clip(v * t_comfort + kv.front_base, kv.front_min, kv.front_max)
    rear = np.maximum(kv.rear_min, np.abs(p.speed) * kv.rear_time)
    left, right = road.left_ids[ego_lane], road.right_ids[ego_lane]
    near_lanes = [ego_lane] + [ln for ln in (left, right) if ln >= 0]
    in_lanes = np.isin(p.lane, near_lanes)
    if toward_prob is not None:
        second = np.zeros(scene.n, dtype=bool)
        if left >= 0 and road.left_ids[left] >= 0:  # two lanes left, moving right
            second |= ((p.lane == road.left_ids[left])
                       & (toward_prob[:, RIGHT] >= kv.second_lane_prob))
        if right >= 0 and road.right_ids[right] >= 0:  # two lanes right, moving left
            second |= ((p.lane == road.right_ids[right])
                       & (toward_prob[:, LEFT] >= kv.second_lane_prob))
        in_lanes |= second
    ok = in_lanes & (p.ds <= front) & (p.ds >= -rear)
    ok &= ~((p.lane == ego_lane) & (p.ds < -0.5 * (scene.ego.length + scene.length)))
    idx = np.flatnonzero(ok)
    if len(idx) <= kv.max_count:
        return idx
    group = p.lane[idx] * 2 + (p.ds[idx] < 0)
    dist = np.abs(p.ds[idx])
    order = np.lexsort((dist, group))
    rank = np.empty(len(idx), dtype=np.int64)
    g_sorted = group[order]
    starts = np.r_[0, np.flatnonzero(np.diff(g_sorted)) + 1]
    first_of = np.repeat(starts, np.diff(np.r_[starts, len(idx)]))
    rank[order] = np.arange(len(idx)) - first_of
    keep = np.lexsort((dist, rank))[: kv.max_count]
    return np.sort(idx[keep])


def agent_desired_speed(speed: np.ndarray, accel: np.ndarray, config: EudmConfig) -> np.ndarray:
    """EPSILON's agent desired speed: v if a >= 0 else max(0, v + a * horizon) [m/s], with
    small |a| estimates treated as 0."""
    a = np.where(np.abs(accel) < config.agents.accel_deadband, 0.0, accel)
    return np.where(a >= 0, speed, np.maximum(0.0, speed + a * config.agents.decel_horizon))


def key_world(p: Perception, key: np.ndarray, config: EudmConfig) -> Traffic:
    """The unbatched imagined traffic of the ego (index 0) and the key vehicles (index k + 1
    for key[k]): estimated parameters, EPSILON desired speeds, lane keeping, MOBIL off."""
    tr = p.world.select(np.concatenate([[0], key + 1]))
    tr.v0[1:] = agent_desired_speed(p.speed[key], p.accel[key], config)
    return tr


def oracle_world(scene: Scene, oracle_state: OracleState, p: Perception,
                 key: np.ndarray) -> tuple[Traffic, np.ndarray]:
    """The key vehicles with their TRUE states, parameters and current lane targets (their
    hidden intentions: cut-ins and lane changes under way) from the env's ``oracle_state()``
    (``eudm-oracle`` only); the ego from the scene. MOBIL stays off: a MOBIL decision taken
    in a world of only the key vehicles would differ from the env's (it sees all traffic),
    and predicting vehicles that move out of the way makes the ego cut in. Returns the world
    and the true intentions of the key vehicles."""
    true = oracle_state.traffic
    ids = scene.ids[key]
    tr = p.world.select(np.concatenate([[0], key + 1]))
    for name in ("v0", "a", "b", "T", "s0", "delta", "b_max", "gap_offset", "politeness",
                 "lc_threshold", "b_safe", "lookahead_time", "lc_delay"):
        getattr(tr, name)[1:] = np.asarray(getattr(true, name))[ids]
    for name in ("x", "y", "heading", "speed", "accel", "target_lane", "accel_cmd", "lane"):
        getattr(tr, name)[1:] = np.asarray(getattr(true, name))[ids]
    tr.mobil[1:] = False
    intentions = np.asarray(oracle_state.intentions)[ids]
    return tr, intentions


def planning_road(road: RoadGeometry, lanes_used: np.ndarray, cache: dict) -> RoadGeometry:
    """``road`` without its trailing lanes that no simulated vehicle can reach from its lane
    through left/right links (e.g. an on-ramp nobody is on any more): the rollouts then project
    on fewer lanes, and a road whose remaining lanes are straight takes ``lane_frame``'s fast
    path.
    Lane ids are unchanged. ``cache`` keeps the trimmed roads across calls."""
    n = len(road)
    todo = [int(v) for v in np.unique(lanes_used)]
    reach: set[int] = set()
    while todo:  # every lane reachable through left/right links stays (MOBIL may chain)
        ln = todo.pop()
        if 0 <= ln < n and ln not in reach:
            reach.add(ln)
            todo += [road.lanes[ln].left, road.lanes[ln].right]
    keep = max(reach) + 1 if reach else n
    if keep >= n:
        return road
    k = (id(road), keep)
    if k not in cache:
        cache[k] = (road, RoadGeometry(road.lanes[:keep]))
    return cache[k][1]


__all__ = ["agent_desired_speed", "key_world", "oracle_world", "planning_road",
           "select_key_vehicles"]
