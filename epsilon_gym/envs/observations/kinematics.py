"""The kinematics observations, in numpy (no pandas): the project's ``kinematics`` and
highway-env's ``Kinematics``.

Both are (V, F) float32 arrays, row 0 the ego, absent rows zero; how they differ: docs/envs.md.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from .vehicles import MAX_SPEED, ego_lane_distance, lmap, vehicle_features


class KinematicsObservation:
    """``kinematics``: the ego and its V-1 nearest vehicles within ``x_range`` [m], clipped to
    [-1, 1]; x, vx scaled by ``x_range`` and ``speed_range``; features: docs/design/envs.md."""

    name = "kinematics"

    def __init__(self, env, vehicles_count=7,
                 features=("presence", "x", "y", "vx", "vy", "cos_h", "sin_h"),
                 x_range=100.0, speed_range=40.0, **_):
        self.env = env
        self.vehicles_count = int(vehicles_count)
        self.features = list(features)
        self.x_range = float(x_range)
        self.speed_range = float(speed_range)

    def space(self) -> spaces.Space:
        shape = (self.vehicles_count, len(self.features))
        return spaces.Box(-1.0, 1.0, shape=shape, dtype=np.float32)

    def observe(self) -> np.ndarray:
        tr = self.env.traffic
        x, y, h, v = tr.x, tr.y, tr.heading, tr.speed
        vx, vy = v * np.cos(h), v * np.sin(h)
        road_w = self.env.road_width
        dx, dy = x - x[0], y - y[0]
        dist = np.hypot(dx, dy)
        dist[0] = -1.0
        visible = tr.active & (np.abs(dx) <= self.x_range)
        visible[0] = True
        order = np.argsort(np.where(visible, dist, np.inf))[: self.vehicles_count]
        order = order[visible[order]]
        cols = {
            "presence": np.ones(len(order)),
            "x": dx[order] / self.x_range,
            "y": dy[order] / road_w,
            "vx": (vx[order] - vx[0]) / self.speed_range,
            "vy": (vy[order] - vy[0]) / self.speed_range,
            "cos_h": np.cos(h[order]),
            "sin_h": np.sin(h[order]),
            "heading": h[order] / np.pi,
        }
        # ego row: absolute velocity and lateral position on the road
        cols["y"][0] = (y[0] - self.env.road_center_y) / road_w
        cols["vx"][0] = vx[0] / self.speed_range
        cols["vy"][0] = vy[0] / self.speed_range
        obs = np.zeros((self.vehicles_count, len(self.features)), dtype=np.float32)
        obs[: len(order)] = np.stack([cols[f] for f in self.features], axis=-1)
        return np.clip(obs, -1.0, 1.0)


class Kinematics:
    """highway-env's ``Kinematics``: the ego (absolute features) and up to V-1 vehicles within
    200 m, ahead or beside it unless ``see_behind``, nearest first along the ego's lane (or in
    index order and shuffled with ``order='shuffled'``), relative to the ego unless
    ``absolute``; ``normalize`` maps each ``features_range`` [min, max] onto [-1, 1]."""

    name = "Kinematics"
    FEATURES = ("presence", "x", "y", "vx", "vy")

    def __init__(self, env, features=None, vehicles_count: int = 5, features_range=None,
                 absolute: bool = False, order: str = "sorted", normalize: bool = True,
                 clip: bool = True, see_behind: bool = False, observe_intentions: bool = False,
                 include_obstacles: bool = True) -> None:
        self.env = env
        self.features = list(features or self.FEATURES)
        self.vehicles_count = int(vehicles_count)
        self.features_range = dict(features_range) if features_range else None
        self.absolute, self.order, self.normalize = bool(absolute), order, bool(normalize)
        self.clip, self.see_behind = bool(clip), bool(see_behind)
        # no vehicle has a destination and the road has no obstacles: both are no-ops here
        self.observe_intentions, self.include_obstacles = observe_intentions, include_obstacles

    def space(self) -> spaces.Space:
        shape = (self.vehicles_count, len(self.features))
        return spaces.Box(-np.inf, np.inf, shape=shape, dtype=np.float32)

    def default_ranges(self) -> dict[str, list[float]]:
        """highway-env's ranges: x within 5 MAX_SPEED, y within 4 m per lane of the ego's
        road, vx, vy within 2 MAX_SPEED."""
        road, tr = self.env.road, self.env.traffic
        lane = road.network.get_closest_lane_index(np.array([tr.x[0], tr.y[0]]),
                                                   float(tr.heading[0]))
        y = 4.0 * len(road.network.all_side_lanes(lane))
        v = 2.0 * MAX_SPEED
        return {"x": [-5.0 * MAX_SPEED, 5.0 * MAX_SPEED], "y": [-y, y], "vx": [-v, v],
                "vy": [-v, v]}

    def observed(self) -> np.ndarray:
        """Indices of the observed vehicles, the ego first."""
        tr = self.env.traffic
        lane_dist = ego_lane_distance(self.env)
        reach = self.env.PERCEPTION_DISTANCE  # [m] highway-env's, 5 MAX_SPEED
        near = tr.active & (np.hypot(tr.x - tr.x[0], tr.y - tr.y[0]) < reach)
        if not self.see_behind:
            near &= lane_dist > -2.0 * float(tr.length[0])
        near[0] = False
        idx = np.flatnonzero(near)
        if self.order == "sorted":
            idx = idx[np.argsort(np.abs(lane_dist[idx]), kind="stable")]
        return np.concatenate([[0], idx[: self.vehicles_count - 1]]).astype(np.int64)

    def observe(self) -> np.ndarray:
        rows = self.observed()
        cols = vehicle_features(self.env, rows, self.features)
        if not self.absolute:
            for f in set(cols) & {"x", "y", "vx", "vy"}:
                cols[f][1:] -= cols[f][0]
        if self.normalize:
            if not self.features_range:
                self.features_range = self.default_ranges()
            for f, (lo, hi) in self.features_range.items():
                if f in cols:
                    cols[f] = lmap(cols[f], (lo, hi), (-1.0, 1.0))
                    if self.clip:
                        cols[f] = np.clip(cols[f], -1.0, 1.0)
        obs = np.zeros((self.vehicles_count, len(self.features)))
        obs[: len(rows)] = np.stack([cols[f] for f in self.features], axis=-1)
        if self.order == "shuffled":
            self.env.np_random.shuffle(obs[1:])
        return obs.astype(np.float32)
