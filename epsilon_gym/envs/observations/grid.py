"""highway-env's ``OccupancyGrid`` observation in numpy: a (F, nx, ny) grid of cells around the
ego, cell (i, j) covering relative x in [x_min + i step_x, x_min + (i+1) step_x) [m] (world or
ego axes), and likewise y; vehicle features of the lowest-index vehicle in each cell, 0 where
empty; ``on_road`` is 1 in the cells crossed by a lane centre line within 100 m of the ego.
Batch-generic: a batch of worlds (traffic ``(B, N)``) gives (B, F, nx, ny).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ...traffic.frenet import to_cartesian, to_frenet
from .vehicles import MAX_SPEED, lmap, vehicle_features

ROAD_PERCEPTION = 100.0  # [m] lane centre lines are drawn this far along each lane from the ego


class OccupancyGrid:
    name = "OccupancyGrid"
    world_only = True  # a world's observation reads only its World (partial resets)
    FEATURES = ("presence", "vx", "vy", "on_road")
    GRID_SIZE = ((-27.5, 27.5), (-27.5, 27.5))  # [m]
    GRID_STEP = (5.0, 5.0)  # [m]

    def __init__(self, env, features=None, grid_size=None, grid_step=None, features_range=None,
                 absolute: bool = False, align_to_vehicle_axes: bool = False, clip: bool = True,
                 as_image: bool = False) -> None:
        self.env = env
        self.features = list(features if features is not None else self.FEATURES)
        self.grid_size = np.array(grid_size if grid_size is not None else self.GRID_SIZE,
                                  dtype=float)
        self.grid_step = np.array(grid_step if grid_step is not None else self.GRID_STEP,
                                  dtype=float)
        shape = np.floor((self.grid_size[:, 1] - self.grid_size[:, 0]) / self.grid_step)
        self.shape = (len(self.features), *shape.astype(np.intp))
        self.features_range = dict(features_range) if features_range else {
            "vx": [-2.0 * MAX_SPEED, 2.0 * MAX_SPEED], "vy": [-2.0 * MAX_SPEED, 2.0 * MAX_SPEED]}
        self.align_to_vehicle_axes = bool(align_to_vehicle_axes)
        self.clip, self.as_image = bool(clip), bool(as_image)

    def space(self) -> spaces.Space:
        if self.as_image:
            return spaces.Box(0, 255, shape=self.shape, dtype=np.uint8)
        return spaces.Box(-np.inf, np.inf, shape=self.shape, dtype=np.float32)

    def cells(self, dx: np.ndarray, dy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell indices of points at (dx, dy) [m] from the ego (``batch + (K,)``; may lie
        outside the grid)."""
        if self.align_to_vehicle_axes:
            h = self.env.traffic.heading[..., :1]
            c, s = np.cos(h), np.sin(h)
            dx, dy = c * dx + s * dy, -s * dx + c * dy
        i = np.floor((dx - self.grid_size[0, 0]) / self.grid_step[0]).astype(np.int64)
        j = np.floor((dy - self.grid_size[1, 0]) / self.grid_step[1]).astype(np.int64)
        return i, j

    def _inside(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        return (i >= 0) & (i < self.shape[1]) & (j >= 0) & (j < self.shape[2])

    def road_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """Cells (``batch + (K,)`` flat cell indices, -1 where none) crossed by lane centre
        lines, sampled every min(grid_step) m along each lane within ``ROAD_PERCEPTION`` m of
        the ego's projection (``np.arange``'s samples), clipped to the lane's ends."""
        tr = self.env.traffic
        x0, y0 = tr.x[..., :1], tr.y[..., :1]
        spacing = float(np.amin(self.grid_step))
        out = []
        for lane in self.env.geometry.lanes:
            origin = to_frenet(lane, x0, y0)[0]
            s, valid = arange_rows(origin - ROAD_PERCEPTION, origin + ROAD_PERCEPTION, spacing)
            x, y, _ = to_cartesian(lane, np.clip(s, 0.0, lane.length), np.zeros(s.shape))
            i, j = self.cells(x - x0, y - y0)
            out.append(np.where(valid & self._inside(i, j), i * self.shape[2] + j, -1))
        return np.concatenate(out, axis=-1)

    def observe(self) -> np.ndarray:
        """(F, nx, ny) for one world, ``batch + (F, nx, ny)`` for a batch."""
        tr = self.env.traffic
        batch, n = tr.x.shape[:-1], tr.n
        worlds, cells = int(np.prod(batch)), self.shape[1] * self.shape[2]
        rows = np.broadcast_to(np.arange(n), tr.x.shape)
        seen = np.asarray(tr.active) | (rows == 0)  # the ego, and the other active vehicles
        names = [f for f in self.features if f != "on_road"]
        cols = vehicle_features(self.env, rows, sorted({*names, "x", "y"}))
        for f in {"x", "y", "vx", "vy"} & set(cols):
            cols[f] = cols[f] - cols[f][..., :1]
        i, j = self.cells(cols["x"], cols["y"])
        keep = (self._inside(i, j) & seen).reshape(worlds, n)
        # the lowest-index vehicle in a cell wins (the ego, vehicle 0, first)
        world = np.broadcast_to(np.arange(worlds)[:, None], keep.shape)
        winner = np.full((worlds, cells), n)
        np.minimum.at(winner, (world[keep], (i * self.shape[2] + j).reshape(worlds, n)[keep]),
                      rows.reshape(worlds, n)[keep])
        filled = winner < n
        winner = np.minimum(winner, n - 1)
        grid = np.full((worlds, len(self.features), cells), np.nan)
        for layer, f in enumerate(self.features):
            if f == "on_road":
                road = self.road_cells().reshape(worlds, -1)
                w = np.broadcast_to(np.arange(worlds)[:, None], road.shape)
                grid[w[road >= 0], layer, road[road >= 0]] = 1.0
                continue
            values = cols[f]
            if f in self.features_range:
                values = lmap(values, tuple(self.features_range[f]), (-1.0, 1.0))
            picked = np.take_along_axis(values.reshape(worlds, n), winner, axis=-1)
            grid[:, layer] = np.where(filled, picked, np.nan)
        grid = grid.reshape(batch + self.shape)
        if self.clip or self.as_image:
            grid = np.clip(grid, -1.0, 1.0)
        if self.as_image:
            return np.where(np.isnan(grid), 0, (grid + 1.0) / 2.0 * 255).astype(np.uint8)
        return np.nan_to_num(grid).astype(np.float32)


def arange_rows(start: np.ndarray, stop: np.ndarray, step: float) -> tuple[np.ndarray,
                                                                             np.ndarray]:
    """``np.arange(start, stop, step)`` of every row (``start``, ``stop``: ``batch + (1,)``)
    at once, bit for bit (numpy fills ``start + k (start + step - start)`` from the third
    sample on): samples ``batch + (K,)`` with K the longest row, and which are in their row."""
    count = np.ceil((stop - start) / step).astype(np.int64)
    k = np.arange(max(int(count.max(initial=0)), 2))
    s = start + k * ((start + step) - start)
    s[..., :1] = start
    s[..., 1:2] = start + step
    return s, k < count
