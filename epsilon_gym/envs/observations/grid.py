"""highway-env's ``OccupancyGrid`` observation in numpy: a (F, nx, ny) grid of cells around the
ego, cell (i, j) covering relative x in [x_min + i step_x, x_min + (i+1) step_x) [m] (world or
ego axes), and likewise y; vehicle features of the lowest-index vehicle in each cell, 0 where
empty; ``on_road`` is 1 in the cells crossed by a lane centre line within 100 m of the ego.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ...traffic.frenet import to_cartesian, to_frenet
from .vehicles import MAX_SPEED, lmap, vehicle_features

ROAD_PERCEPTION = 100.0  # [m] lane centre lines are drawn this far along each lane from the ego


class OccupancyGrid:
    name = "OccupancyGrid"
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
        """Cell indices of points at (dx, dy) [m] from the ego (may lie outside the grid)."""
        if self.align_to_vehicle_axes:
            h = float(self.env.traffic.heading[0])
            c, s = np.cos(h), np.sin(h)
            dx, dy = c * dx + s * dy, -s * dx + c * dy
        i = np.floor((dx - self.grid_size[0, 0]) / self.grid_step[0]).astype(np.int64)
        j = np.floor((dy - self.grid_size[1, 0]) / self.grid_step[1]).astype(np.int64)
        return i, j

    def _inside(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        return (i >= 0) & (i < self.shape[1]) & (j >= 0) & (j < self.shape[2])

    def road_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """Cells crossed by lane centre lines, sampled every min(grid_step) m along each lane
        within ``ROAD_PERCEPTION`` m of the ego's projection, clipped to the lane's ends."""
        tr = self.env.traffic
        x0, y0 = float(tr.x[0]), float(tr.y[0])
        spacing = float(np.amin(self.grid_step))
        xs, ys = [], []
        for lane in self.env.geometry.lanes:
            origin = float(to_frenet(lane, x0, y0)[0])
            s = np.arange(origin - ROAD_PERCEPTION, origin + ROAD_PERCEPTION, spacing)
            x, y, _ = to_cartesian(lane, np.clip(s, 0.0, lane.length), np.zeros(len(s)))
            xs.append(x)
            ys.append(y)
        return self.cells(np.concatenate(xs) - x0, np.concatenate(ys) - y0)

    def observe(self) -> np.ndarray:
        tr = self.env.traffic
        grid = np.full(self.shape, np.nan)
        rows = np.flatnonzero(tr.active)
        rows = np.concatenate([[0], rows[rows != 0]])
        names = [f for f in self.features if f != "on_road"]
        cols = vehicle_features(self.env, rows, sorted({*names, "x", "y"}))
        for f in {"x", "y", "vx", "vy"} & set(cols):
            cols[f] = cols[f] - cols[f][0]
        i, j = self.cells(cols["x"], cols["y"])
        keep = self._inside(i, j)
        # the lowest-index vehicle in a cell wins: ``rows`` ascends (the ego, vehicle 0, first),
        # so that is each cell's first occurrence
        flat = np.where(keep, i * self.shape[2] + j, -1)
        _, first = np.unique(flat, return_index=True)
        first = first[flat[first] >= 0]
        for layer, f in enumerate(self.features):
            if f == "on_road":
                ri, rj = self.road_cells()
                inside = self._inside(ri, rj)
                grid[layer, ri[inside], rj[inside]] = 1.0
                continue
            values = cols[f]
            if f in self.features_range:
                values = lmap(values, tuple(self.features_range[f]), (-1.0, 1.0))
            grid[layer, i[first], j[first]] = values[first]
        if self.clip or self.as_image:
            grid = np.clip(grid, -1.0, 1.0)
        if self.as_image:
            return np.where(np.isnan(grid), 0, (grid + 1.0) / 2.0 * 255).astype(np.uint8)
        return np.nan_to_num(grid).astype(np.float32)
