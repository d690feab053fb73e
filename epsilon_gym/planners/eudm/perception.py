"""The planner's picture of the world: per-vehicle features, tracking across calls, key-vehicle
selection and the imagined (unbatched) traffic the rollouts tile.

Everything comes from the ``Scene`` (noisy perception) and the planner's own memory; hidden driver
parameters are never read (except by ``oracle_world``, for the ``eudm-oracle`` ablation).
Frenet d is left-positive (``traffic.frenet``); ``ds`` is measured along the ego's lane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.from_scene import traffic_from_scene
from ...traffic.neighbours import LaneFrame, lane_frame, take_lane
from ...traffic.road import RoadGeometry
from ...traffic.scene import Scene
from ...traffic.state import KEEP, LEFT, RIGHT, Traffic
from .config import EudmConfig


@dataclass
class Perception:
    """Features of the scene's vehicles (scene order, shape (n,)): ``lane`` nearest lane id,
    ``d`` [m] offset from its centre (left-positive), ``d_dot`` [m/s] lateral speed (heading
    based, fused with tracked offset differences), ``d_dot_std`` [m/s] its uncertainty,
    ``ds`` [m] arc length ahead of the ego along the ego's lane, ``speed`` [m/s], ``accel``
    [m/s^2] (tracked estimate, 0 if unknown), ``lane_age`` [s] time since it arrived in its
    lane (inf if unknown or untracked), ``left_ok``/``right_ok`` (a lane exists on that side).
    ``world``/``frame``: the full imagined traffic (ego = 0, vehicle i = i + 1) and its lane
    frame."""

    lane: np.ndarray
    d: np.ndarray
    d_dot: np.ndarray
    d_dot_std: np.ndarray
    ds: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    lane_age: np.ndarray
    left_ok: np.ndarray
    right_ok: np.ndarray
    world: Traffic
    frame: LaneFrame


class Tracker:
    """Memory of the previous observation of every tracked id (time, lane, offset d, speed,
    smoothed acceleration, the time it was first seen in its current lane), to estimate
    accelerations and lateral speeds by differences and how long ago a vehicle arrived in its
    lane."""

    def __init__(self, max_gap: float = 1.5, smoothing: float = 0.5) -> None:
        self.max_gap = max_gap  # [s] older observations are forgotten
        self.smoothing = smoothing  # weight of the newest acceleration difference
        self.reset()

    def reset(self) -> None:
        self.ids = np.zeros(0, dtype=np.int64)
        self.data = np.zeros((0, 6))  # columns: time, lane, d, speed, accel, arrived

    def update(self, scene: Scene, lane: np.ndarray, d: np.ndarray,
               speed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns per scene vehicle (accel [m/s^2], d_dot_diff [m/s], dt [s], lane_age [s]);
        dt = 0 where the id is new, stale or changed lane (d_dot_diff then 0); lane_age: time
        since it was first seen in its current lane after a lane switch (inf for a new or
        stale track, which is assumed settled)."""
        ids = np.asarray(scene.ids, dtype=np.int64)
        n = len(ids)
        accel = np.zeros(n)
        d_dot = np.zeros(n)
        dt = np.zeros(n)
        arrived = np.full(n, -np.inf)
        if len(self.ids) and n:
            pos = np.clip(np.searchsorted(self.ids, ids), 0, len(self.ids) - 1)
            prev = self.data[pos]
            gap = scene.time - prev[:, 0]
            same = (self.ids[pos] == ids) & (gap >= 0) & (gap <= self.max_gap)  # a live track
            seen = same & (gap > 1e-3)  # ... observed at an earlier time
            safe_gap = np.where(seen, gap, 1.0)
            a_raw = (speed - prev[:, 3]) / safe_gap
            accel = np.where(seen, self.smoothing * a_raw + (1.0 - self.smoothing) * prev[:, 4], 0.0)
            same_lane = seen & (prev[:, 1] == lane)
            d_dot = np.where(same_lane, (d - prev[:, 2]) / safe_gap, 0.0)
            dt = np.where(same_lane, gap, 0.0)
            arrived = np.where(same & (prev[:, 1] == lane), prev[:, 5],
                               np.where(same, scene.time, -np.inf))
        order = np.argsort(ids)
        self.ids = ids[order]
        self.data = np.column_stack([np.full(n, scene.time), lane, d, speed, accel, arrived])[order]
        return accel, d_dot, dt, scene.time - arrived


def perceive(scene: Scene, config: EudmConfig, tracker: Tracker | None = None) -> Perception:
    """Features of every perceived vehicle (see ``Perception``)."""
    world = traffic_from_scene(scene, config.agent_params)
    frame = lane_frame(scene.road, world)
    lane = frame.nearest[1:]
    d = take_lane(frame.d, frame.nearest)[1:]
    dpsi = take_lane(frame.dpsi, frame.nearest)[1:]
    speed = np.asarray(scene.speed, dtype=float)
    d_dot = speed * np.sin(dpsi)
    var_inst = speed**2 * (scene.heading_std**2 + config.cfb_heading_std**2) + 1e-9
    accel = np.zeros(scene.n)
    lane_age = np.full(scene.n, np.inf)
    d_dot_std = np.sqrt(var_inst)
    if tracker is not None and scene.n:
        accel, d_dot_diff, dt, lane_age = tracker.update(scene, lane, d, speed)
        tracked = dt > 0
        if np.any(tracked) and scene.position_std > 0:
            var_diff = 2.0 * scene.position_std**2 / np.maximum(dt, 1e-3) ** 2
            w = np.where(tracked, var_diff / (var_diff + var_inst), 1.0)  # weight of the instant
            d_dot = w * d_dot + (1.0 - w) * d_dot_diff
            d_dot_std = np.where(tracked, np.sqrt(var_inst * var_diff / (var_inst + var_diff)), d_dot_std)
    ego_lane = int(frame.nearest[0])
    ds = frame.s[1:, ego_lane] - frame.s[0, ego_lane]
    road = scene.road
    return Perception(lane=lane, d=d, d_dot=d_dot, d_dot_std=d_dot_std, ds=ds, speed=speed,
                      accel=accel, lane_age=lane_age, left_ok=road.left_ids[lane] >= 0,
                      right_ok=road.right_ids[lane] >= 0, world=world, frame=frame)


def select_key_vehicles(scene: Scene, p: Perception, config: EudmConfig,
                        toward_prob: np.ndarray | None = None) -> np.ndarray:
    """Indices (into the scene) of the key vehicles, at most ``max_key_vehicles``.

    As EPSILON: vehicles on the ego lane and its neighbour lanes, within the front range
    clamp(v t_comfort + 100, 30, 170) m and the rear range max(20, 5 |v_other|) m, minus the
    ego lane's vehicles behind the ego. Added: vehicles two lanes over whose probability of
    moving toward the ego side (``toward_prob``) is at least ``key_second_lane_prob``.
    Ranking: the nearest vehicle of each (lane, ahead/behind) group first, then the next ones,
    ties by distance.
    """
    if scene.n == 0:
        return np.zeros(0, dtype=np.int64)
    road = scene.road
    ego_lane = int(p.frame.nearest[0])
    v = scene.ego.speed
    t_comfort = max(config.key_comfort_min, v / config.key_comfort_div)
    front = np.clip(v * t_comfort + config.key_front_base, config.key_front_min, config.key_front_max)
    rear = np.maximum(config.key_rear_min, np.abs(p.speed) * config.key_rear_time)
    left, right = road.left_ids[ego_lane], road.right_ids[ego_lane]
    near_lanes = [ego_lane] + [ln for ln in (left, right) if ln >= 0]
    in_lanes = np.isin(p.lane, near_lanes)
    if toward_prob is not None:
        second = np.zeros(scene.n, dtype=bool)
        if left >= 0 and road.left_ids[left] >= 0:  # two lanes left, moving right
            second |= (p.lane == road.left_ids[left]) & (toward_prob[:, RIGHT] >= config.key_second_lane_prob)
        if right >= 0 and road.right_ids[right] >= 0:  # two lanes right, moving left
            second |= (p.lane == road.right_ids[right]) & (toward_prob[:, LEFT] >= config.key_second_lane_prob)
        in_lanes |= second
    ok = in_lanes & (p.ds <= front) & (p.ds >= -rear)
    ok &= ~((p.lane == ego_lane) & (p.ds < -0.5 * (scene.ego.length + scene.length)))
    idx = np.flatnonzero(ok)
    if len(idx) <= config.max_key_vehicles:
        return idx
    group = p.lane[idx] * 2 + (p.ds[idx] < 0)
    dist = np.abs(p.ds[idx])
    order = np.lexsort((dist, group))
    rank = np.empty(len(idx), dtype=np.int64)
    g_sorted = group[order]
    starts = np.r_[0, np.flatnonzero(np.diff(g_sorted)) + 1]
    first_of = np.repeat(starts, np.diff(np.r_[starts, len(idx)]))
    rank[order] = np.arange(len(idx)) - first_of
    keep = np.lexsort((dist, rank))[: config.max_key_vehicles]
    return np.sort(idx[keep])


def agent_desired_speed(speed: np.ndarray, accel: np.ndarray, config: EudmConfig) -> np.ndarray:
    """EPSILON's agent desired speed: v if a >= 0 else max(0, v + a * horizon) [m/s], with
    small |a| estimates treated as 0."""
    a = np.where(np.abs(accel) < config.agent_accel_deadband, 0.0, accel)
    return np.where(a >= 0, speed, np.maximum(0.0, speed + a * config.agent_decel_horizon))


def key_world(p: Perception, key: np.ndarray, config: EudmConfig) -> Traffic:
    """The unbatched imagined traffic of the ego (index 0) and the key vehicles (index k + 1
    for key[k]): estimated parameters, EPSILON desired speeds, lane keeping, MOBIL off."""
    tr = p.world.select(np.concatenate([[0], key + 1]))
    tr.v0[1:] = agent_desired_speed(p.speed[key], p.accel[key], config)
    return tr


def oracle_world(scene: Scene, oracle_state: dict, p: Perception, key: np.ndarray) -> tuple[Traffic, np.ndarray]:
    """The key vehicles with their TRUE states, parameters and current lane targets (their
    hidden intentions: cut-ins and lane changes under way) from the env's ``oracle_state()``
    (``eudm-oracle`` only); the ego from the scene. MOBIL stays off: a MOBIL decision taken
    in a world of only the key vehicles would differ from the env's (it sees all traffic),
    and predicting vehicles that move out of the way makes the ego cut in. Returns the world
    and the true intentions of the key vehicles."""
    true = oracle_state["traffic"]
    ids = scene.ids[key]
    tr = p.world.select(np.concatenate([[0], key + 1]))
    for name in ("v0", "a", "b", "T", "s0", "delta", "b_max", "gap_offset", "politeness",
                 "lc_threshold", "b_safe", "lookahead_time", "lc_delay"):
        getattr(tr, name)[1:] = np.asarray(getattr(true, name))[ids]
    for name in ("x", "y", "heading", "speed", "accel", "target_lane", "accel_cmd", "lane"):
        getattr(tr, name)[1:] = np.asarray(getattr(true, name))[ids]
    tr.mobil[1:] = False
    intentions = np.asarray(oracle_state["intentions"])[ids]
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


def intention_targets(lane: np.ndarray, intention: np.ndarray, road) -> np.ndarray:
    """Target lane ids of vehicles on ``lane`` with lateral ``intention`` (keep if no lane)."""
    left, right = road.left_ids[lane], road.right_ids[lane]
    tgt = np.where((intention == LEFT) & (left >= 0), left, lane)
    return np.where((intention == RIGHT) & (right >= 0), right, tgt)


__all__ = ["KEEP", "LEFT", "RIGHT", "Perception", "Tracker", "perceive", "select_key_vehicles",
           "agent_desired_speed", "key_world", "oracle_world", "intention_targets", "planning_road"]
