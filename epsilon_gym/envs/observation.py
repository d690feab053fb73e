"""The ``kinematics`` observation, in numpy (no pandas).

A (V, F) float32 array clipped to [-1, 1]: row 0 the ego, rows 1.. the V-1 vehicles nearest to
it within ``x_range``, absent rows zero; features and their scales: docs/design/envs.md.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


class KinematicsObservation:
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
