"""Perception: per-vehicle features of a ``Scene`` (noisy, as perceived) and a tracker that
carries observations across calls; hidden driver parameters are never read here. Frenet d is
left-positive (``traffic.frenet``); ``ds`` is measured along the ego's lane."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.from_scene import traffic_from_scene
from ...traffic.neighbours import LaneFrame, lane_frame, take_lane
from ...traffic.scene import Scene
from ...traffic.state import Traffic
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
            accel = np.where(seen, self.smoothing * a_raw + (1.0 - self.smoothing) * prev[:, 4],
                             0.0)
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
    world = traffic_from_scene(scene, config.agents.params)
    frame = lane_frame(scene.road, world)
    lane = frame.nearest[1:]
    d = take_lane(frame.d, frame.nearest)[1:]
    dpsi = take_lane(frame.dpsi, frame.nearest)[1:]
    speed = np.asarray(scene.speed, dtype=float)
    d_dot = speed * np.sin(dpsi)
    var_inst = speed**2 * (scene.heading_std**2 + config.cfb.heading_std**2) + 1e-9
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
            d_dot_std = np.where(tracked, np.sqrt(var_inst * var_diff / (var_inst + var_diff)),
                                 d_dot_std)
    ego_lane = int(frame.nearest[0])
    ds = frame.s[1:, ego_lane] - frame.s[0, ego_lane]
    road = scene.road
    return Perception(lane=lane, d=d, d_dot=d_dot, d_dot_std=d_dot_std, ds=ds, speed=speed,
                      accel=accel, lane_age=lane_age, left_ok=road.left_ids[lane] >= 0,
                      right_ok=road.right_ids[lane] >= 0, world=world, frame=frame)


__all__ = ["Perception", "Tracker", "perceive"]
