"""highway-env's ``LidarObservation`` in numpy: ``cells`` angular sectors around the ego, sector
k centred on the world angle 2 pi k / cells [rad] (0: +x, then towards +y); per sector the
distance [m] to the nearest vehicle body along its centre ray (``maximum_range`` if none) and
that vehicle's velocity relative to the ego along the ray [m/s] (``maximum_range`` if none);
both divided by ``maximum_range`` if ``normalize``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


def _interval_distance(min_a, max_a, min_b, max_b):
    """Gap between intervals [min_a, max_a] and [min_b, max_b] (negative if they overlap)."""
    return np.where(min_a < min_b, min_b - max_a, min_a - max_b)


def ray_box_distances(directions: np.ndarray, reach: float, corners: np.ndarray) -> np.ndarray:
    """Distance [m] from the origin along each ray (C, 2) of length ``reach`` to each box of
    corners (M, 4, 2) given relative to the origin, inf where the ray misses: shape (M, C)."""
    a, b, d = corners[:, None, 0], corners[:, None, 1], corners[:, None, 3]  # (M, 1, 2)
    u = (b - a) / np.linalg.norm(b - a, axis=-1, keepdims=True)
    v = (d - a) / np.linalg.norm(d - a, axis=-1, keepdims=True)
    q = reach * directions[None]  # (1, C, 2)
    rqu, rqv = np.sum(q * u, axis=-1), np.sum(q * v, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        i1 = np.stack([np.sum(a * u, -1) / rqu, np.sum(b * u, -1) / rqu])
        i2 = np.stack([np.sum(a * v, -1) / rqv, np.sum(d * v, -1) / rqv])
    i1 = np.where(rqu >= 0, i1, i1[::-1])
    i2 = np.where(rqv >= 0, i2, i2[::-1])
    hit = ((_interval_distance(i1[0], i1[1], i2[0], i2[1]) <= 0)
           & (_interval_distance(0.0, 1.0, i1[0], i1[1]) <= 0)
           & (_interval_distance(0.0, 1.0, i2[0], i2[1]) <= 0))
    return np.where(hit, np.maximum(i1[0], i2[0]) * reach, np.inf)


def box_corners(dx, dy, length, width, heading) -> np.ndarray:
    """Corners (M, 4, 2) [m] of boxes centred at (dx, dy): rear-left-of-axis first, in
    highway-env's ``rect_corners`` order."""
    hl, hw = 0.5 * np.asarray(length), 0.5 * np.asarray(width)
    lon = np.stack([-hl, -hl, hl, hl], axis=-1)
    lat = np.stack([-hw, hw, hw, -hw], axis=-1)
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    return np.stack([dx[:, None] + c * lon - s * lat, dy[:, None] + s * lon + c * lat], axis=-1)


class LidarObservation:
    name = "LidarObservation"

    def __init__(self, env, cells: int = 16, maximum_range: float = 60.0,
                 normalize: bool = True) -> None:
        self.env = env
        self.cells, self.maximum_range, self.normalize = int(cells), float(maximum_range), normalize
        self.angle = 2.0 * np.pi / self.cells
        theta = np.arange(self.cells) * self.angle
        self.directions = np.stack([np.cos(theta), np.sin(theta)], axis=-1)

    def space(self) -> spaces.Space:
        high = 1.0 if self.normalize else self.maximum_range
        return spaces.Box(-high, high, shape=(self.cells, 2), dtype=np.float32)

    def _index(self, dx, dy) -> np.ndarray:
        angle = np.arctan2(dy, dx) + 0.5 * self.angle
        return np.floor(angle / self.angle).astype(np.int64) % self.cells, angle

    def sectors(self, corners: np.ndarray) -> np.ndarray:
        """(M, C) mask of the sectors each box's corners span (wrapping through pi or 0)."""
        _, angles = self._index(corners[..., 0], corners[..., 1])
        lo, hi = angles.min(axis=-1), angles.max(axis=-1)
        wrap = (lo < -np.pi / 2) & (hi > np.pi / 2)
        lo, hi = np.where(wrap, hi, lo), np.where(wrap, lo + 2 * np.pi, hi)
        start = np.floor(lo / self.angle).astype(np.int64) % self.cells
        end = np.floor(hi / self.angle).astype(np.int64) % self.cells
        k = np.arange(self.cells)[None]
        inside = (k >= start[:, None]) & (k <= end[:, None])
        around = (k >= start[:, None]) | (k <= end[:, None])
        return np.where((start < end)[:, None], inside, around)

    def trace(self) -> np.ndarray:
        """(cells, 2) float64 distances [m] and relative velocities [m/s]."""
        tr = self.env.traffic
        dx, dy = tr.x - tr.x[0], tr.y - tr.y[0]
        centre = np.hypot(dx, dy)
        m = np.flatnonzero(tr.active & (centre <= self.maximum_range))
        m = m[m != 0]
        grid = np.full((self.cells, 2), self.maximum_range)  # both columns, as highway-env
        if not len(m):
            return grid
        vel = tr.speed[:, None] * np.stack([np.cos(tr.heading), np.sin(tr.heading)], axis=-1)
        rel = vel[m] - vel[0]
        corners = box_corners(dx[m], dy[m], tr.length[m], tr.width[m], tr.heading[m])
        dist = np.where(self.sectors(corners),
                        ray_box_distances(self.directions, self.maximum_range, corners), np.inf)
        index, _ = self._index(dx[m], dy[m])
        rows = np.arange(len(m))
        dist[rows, index] = np.minimum(dist[rows, index], centre[m] - 0.5 * tr.width[m])
        # the nearest vehicle per sector; on a tie the later one (highway-env's update order)
        nearest = len(m) - 1 - np.argmin(dist[::-1], axis=0)
        best = dist[nearest, np.arange(self.cells)]
        hit = best <= self.maximum_range
        grid[hit, 0] = best[hit]
        grid[hit, 1] = np.sum(rel[nearest[hit]] * self.directions[hit], axis=-1)
        return grid

    def observe(self) -> np.ndarray:
        obs = self.trace().astype(np.float32)
        if self.normalize:
            obs /= np.float32(self.maximum_range)
        return obs
