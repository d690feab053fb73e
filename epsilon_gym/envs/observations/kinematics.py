"""The kinematics observations, in numpy (no pandas): the project's ``kinematics`` and
highway-env's ``Kinematics``.

Both are (V, F) float32 arrays, row 0 the ego, absent rows zero; for a batch of worlds
(traffic ``(B, N)``) ``observe`` returns (B, V, F), each world as it would be alone (except
``order='shuffled'``'s draws). How they differ: docs/envs.md; batches: docs/design/envs.md.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ...traffic.bicycle import ACCEL_RANGE, STEER_RANGE
from ...traffic.route import route_lanes
from ...traffic.state import LEFT, RIGHT
from .vehicles import MAX_SPEED, ego_lane_distance, gather, lmap, vehicle_features

ROUTE_CHANGES_SCALE = 4.0  # [lane changes] route_changes is divided by this


def nearest_first(key: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The indices of the ``count`` smallest finite entries of ``key`` (``batch + (N,)``,
    ``inf`` where excluded) along the last axis, smallest first (ties: lower index first),
    shape ``batch + (min(count, N),)``, and which of them are finite (not excluded)."""
    order = np.argsort(key, axis=-1, kind="stable")[..., :count]
    return order, np.isfinite(np.take_along_axis(key, order, axis=-1))


class KinematicsObservation:
    """``kinematics``: the ego and its V-1 nearest vehicles within ``x_range`` [m], clipped to
    [-1, 1]; x, vx scaled by ``x_range`` and ``speed_range``, the route features by
    ``route_range`` [m] and ``ROUTE_CHANGES_SCALE``; features: docs/design/envs.md."""

    name = "kinematics"
    world_only = True  # a world's observation reads only its World (partial resets)

    def __init__(self, env, vehicles_count=7,
                 features=("presence", "x", "y", "vx", "vy", "cos_h", "sin_h"),
                 x_range=100.0, speed_range=40.0, route_range=1000.0, **_):
        self.env = env
        self.vehicles_count = int(vehicles_count)
        self.features = list(features)
        self.x_range = float(x_range)
        self.speed_range = float(speed_range)
        self.route_range = float(route_range)
        self._signed: tuple[object, object, np.ndarray] | None = None  # (route, road, table)

    def _signed_changes(self) -> np.ndarray | None:
        """Per lane id of the owner's road, the signed lane changes to the route's nearest goal
        lane (+ to the right, - to the left, 0 in a goal lane, ``ROUTE_CHANGES_SCALE`` where
        the lane links lead to none) over ``ROUTE_CHANGES_SCALE``; None without a route. Built
        once per route and road."""
        route, road = getattr(self.env, "_route", None), self.env.geometry
        if route is None:
            return None
        if self._signed is None or self._signed[0] != route or self._signed[1] is not road:
            lanes = route_lanes(route, road)
            sign = np.where(lanes.toward == RIGHT, 1.0,
                            np.where(lanes.toward == LEFT, -1.0, 0.0))
            n = lanes.changes.astype(float)
            table = np.where((sign == 0.0) & (n > 0), ROUTE_CHANGES_SCALE, sign * n)
            self._signed = (route, road, table / ROUTE_CHANGES_SCALE)
        return self._signed[2]

    def _route_changes(self, order: np.ndarray) -> np.ndarray:
        """``_signed_changes`` of each listed vehicle's nearest lane (0 without a route)."""
        table = self._signed_changes()
        if table is None:
            return np.zeros(order.shape)
        return table[gather(self.env._frame.nearest, order)]

    def _route_distance(self, x: np.ndarray, order: np.ndarray) -> np.ndarray:
        """Each listed vehicle's distance [m] along x to the route's end (negative past it, 0
        without a route) over ``route_range``."""
        route = getattr(self.env, "_route", None)
        if route is None:
            return np.zeros(order.shape)
        return (float(route.end_x) - gather(x, order)) / self.route_range

    def _lane_change(self, order: np.ndarray) -> np.ndarray:
        """Each listed vehicle's lane change under way: +1 into the lane on its right, -1 into
        the one on its left, 0 keeping its lane (its target lane is its nearest lane). For the
        ego: its last lateral command, until the change completes or is taken back."""
        road, near = self.env.geometry, self.env._frame.nearest
        target = self.env.traffic.target_lane
        on = near >= 0
        lane = np.where(on, near, 0)
        right = on & (target >= 0) & (target == road.right_ids[lane])
        left = on & (target >= 0) & (target == road.left_ids[lane])
        return gather(np.where(right, 1.0, np.where(left, -1.0, 0.0)), order)

    def space(self) -> spaces.Space:
        shape = (self.vehicles_count, len(self.features))
        return spaces.Box(-1.0, 1.0, shape=shape, dtype=np.float32)

    def observe(self) -> np.ndarray:
        tr = self.env.traffic
        x, y, h, v = tr.x, tr.y, tr.heading, tr.speed
        vx, vy = v * np.cos(h), v * np.sin(h)
        road_w = self.env.road_width
        dx, dy = x - x[..., :1], y - y[..., :1]
        dist = np.hypot(dx, dy)
        dist[..., 0] = -1.0
        visible = tr.active & (np.abs(dx) <= self.x_range)
        visible[..., 0] = True
        order, present = nearest_first(np.where(visible, dist, np.inf), self.vehicles_count)
        cols = {
            "presence": lambda: np.ones(order.shape),
            "x": lambda: gather(dx, order) / self.x_range,
            "y": lambda: gather(dy, order) / road_w,
            "vx": lambda: (gather(vx, order) - vx[..., :1]) / self.speed_range,
            "vy": lambda: (gather(vy, order) - vy[..., :1]) / self.speed_range,
            "cos_h": lambda: np.cos(gather(h, order)),
            "sin_h": lambda: np.sin(gather(h, order)),
            "heading": lambda: gather(h, order) / np.pi,
            "route_distance": lambda: self._route_distance(x, order),
            "route_changes": lambda: self._route_changes(order),
            "lane_change": lambda: self._lane_change(order),
            # what each vehicle applied on the last tick (the ego: its last command)
            "accel": lambda: gather(tr.accel, order) / ACCEL_RANGE,
            "steer": lambda: gather(tr.steer, order) / STEER_RANGE,
        }
        # ego row: absolute velocity and lateral position on the road
        ego = {"y": (y[..., 0] - self.env.road_center_y) / road_w,
               "vx": vx[..., 0] / self.speed_range, "vy": vy[..., 0] / self.speed_range}
        values = []
        for f in self.features:
            col = cols[f]()
            if f in ego:
                col[..., 0] = ego[f]
            values.append(col)
        obs = np.zeros(order.shape[:-1] + (self.vehicles_count, len(self.features)),
                       dtype=np.float32)
        rows = order.shape[-1]
        obs[..., :rows, :] = np.where(present[..., None], np.stack(values, axis=-1), 0.0)
        return np.clip(obs, -1.0, 1.0)


class Kinematics:
    """highway-env's ``Kinematics``: the ego (absolute features) and up to V-1 vehicles within
    200 m, ahead or beside it unless ``see_behind``, nearest first along the ego's lane (or in
    index order and shuffled with ``order='shuffled'``), relative to the ego unless
    ``absolute``; ``normalize`` maps each ``features_range`` [min, max] onto [-1, 1]."""

    name = "Kinematics"
    world_only = True  # a world's observation reads only its World (partial resets)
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
        road (the ego of world 0 in a batch), vx, vy within 2 MAX_SPEED."""
        y = 4.0 * self.side_lanes_count()
        v = 2.0 * MAX_SPEED
        return {"x": [-5.0 * MAX_SPEED, 5.0 * MAX_SPEED], "y": [-y, y], "vx": [-v, v],
                "vy": [-v, v]}

    def side_lanes_count(self) -> int:
        """The number of lanes of the road the ego of world 0 is on: highway-env's
        ``all_side_lanes`` of its closest lane where the owner has a highway-env ``road``,
        else the lanes linked to the ego's lane by left / right neighbours over the same x
        extent (the lanes of one highway-env edge)."""
        tr, env = self.env.traffic, self.env
        first = (0,) * (tr.x.ndim - 1)
        road = getattr(env, "road", None)
        if road is not None:
            lane = road.network.get_closest_lane_index(
                np.array([tr.x[first + (0,)], tr.y[first + (0,)]]),
                float(tr.heading[first + (0,)]))
            return len(road.network.all_side_lanes(lane))
        lanes = env.geometry.lanes
        ego = int(env._frame.nearest[first + (0,)])
        count = 1
        for step in ("left", "right"):
            side = getattr(lanes[ego], step)
            while side >= 0 and lanes[side].x_range == lanes[ego].x_range:
                count += 1
                side = getattr(lanes[side], step)
        return count

    def observed(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the observed vehicles, the ego first (``batch + (R,)``, R <= V), and
        which rows hold a vehicle (the others are absent)."""
        tr = self.env.traffic
        lane_dist = ego_lane_distance(self.env)
        reach = self.env.PERCEPTION_DISTANCE  # [m] highway-env's, 5 MAX_SPEED
        near = tr.active & (np.hypot(tr.x - tr.x[..., :1], tr.y - tr.y[..., :1]) < reach)
        if not self.see_behind:
            near &= lane_dist > -2.0 * np.asarray(tr.length, dtype=float)[..., :1]
        near[..., 0] = False
        key = np.abs(lane_dist) if self.order == "sorted" else np.zeros(lane_dist.shape)
        others, present = nearest_first(np.where(near, key, np.inf), self.vehicles_count - 1)
        ego = np.zeros(others.shape[:-1] + (1,), dtype=np.int64)
        return (np.concatenate([ego, others], axis=-1),
                np.concatenate([np.ones(ego.shape, dtype=bool), present], axis=-1))

    def observe(self) -> np.ndarray:
        rows, present = self.observed()
        cols = vehicle_features(self.env, rows, self.features)
        if not self.absolute:
            for f in set(cols) & {"x", "y", "vx", "vy"}:
                cols[f][..., 1:] -= cols[f][..., :1]
        if self.normalize:
            if not self.features_range:
                self.features_range = self.default_ranges()
            for f, (lo, hi) in self.features_range.items():
                if f in cols:
                    cols[f] = lmap(cols[f], (lo, hi), (-1.0, 1.0))
                    if self.clip:
                        cols[f] = np.clip(cols[f], -1.0, 1.0)
        obs = np.zeros(rows.shape[:-1] + (self.vehicles_count, len(self.features)))
        stacked = np.stack([cols[f] for f in self.features], axis=-1)
        obs[..., : rows.shape[-1], :] = np.where(present[..., None], stacked, 0.0)
        if self.order == "shuffled":
            self.shuffle(obs)
        return obs.astype(np.float32)

    def shuffle(self, obs: np.ndarray) -> None:
        """Shuffle the rows after the ego's in place, with the owner's ``np_random``: one
        world as highway-env does (``shuffle``), a batch with one independent permutation
        per world drawn at once (not the draws each world would make alone)."""
        rng = self.env.np_random
        if obs.ndim == 2:
            rng.shuffle(obs[1:])
            return
        others = obs[..., 1:, :]
        perm = rng.permuted(np.broadcast_to(np.arange(others.shape[-2]), others.shape[:-1]),
                            axis=-1)
        obs[..., 1:, :] = np.take_along_axis(others, perm[..., None], axis=-2)
