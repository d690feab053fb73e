"""highway-env's ``TimeToCollision`` observation in numpy: a (3, 3, T) float32 grid, T = horizon
x policy_frequency; axes: the ego's target speed index - 1, itself, + 1 (clamped to the target
speeds); lanes left, own, right (1 off the road); predicted-collision time in steps of one policy
period. An entry is 1 where driving at that speed reaches a vehicle's centre on that lane then,
0.5 where it reaches its front or rear bumper, 0 where it reaches none (vehicles off the main
road, on a ramp, are not counted). Batch-generic: traffic ``(B, N)`` gives (B, 3, 3, T).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ..actions import highway_speed_indices
from .vehicles import ego_lane_distance

DEFAULT_TARGET_SPEEDS = (20.0, 25.0, 30.0)  # [m/s] highway-env's MDPVehicle default
MIN_CLOSING_SPEED = 1e-2  # [m/s] highway-env's utils.not_zero


class TimeToCollision:
    name = "TimeToCollision"

    def __init__(self, env, horizon: int = 10) -> None:
        self.env = env
        self.horizon = horizon

    @property
    def steps(self) -> int:
        return int(self.horizon / (1.0 / self.env.config["policy_frequency"]))

    def space(self) -> spaces.Space:
        return spaces.Box(0.0, 1.0, shape=(3, 3, self.steps), dtype=np.float32)

    def ego_speeds(self) -> tuple[np.ndarray, np.ndarray]:
        """The ego's target speeds [m/s] and current index per world (batch shape): those of
        a meta action type, else highway-env's defaults with the index nearest to the
        current speed."""
        action = self.env.action_type
        speeds = getattr(action, "target_speeds", None)
        speeds = np.asarray(DEFAULT_TARGET_SPEEDS if speeds is None else speeds, dtype=float)
        target = getattr(action, "current_target_speed", None)  # meta action types
        current = self.env.traffic.speed[..., 0] if target is None else target()
        return speeds, highway_speed_indices(current, speeds)

    def grid(self, speeds: np.ndarray) -> np.ndarray:
        """The ``batch + (speeds, lanes, T)`` cost grid over every target speed and main-road
        lane."""
        env, tr = self.env, self.env.traffic
        lanes = env.main_lanes_count
        batch, n = tr.x.shape[:-1], tr.n
        others = np.asarray(tr.active) & (np.arange(n) != 0)
        dist = ego_lane_distance(env)
        proj = tr.speed * np.cos(tr.heading - tr.heading[..., :1])
        length = np.broadcast_to(tr.length, tr.x.shape)
        margin = 0.5 * (length + length[..., :1])
        offsets = np.stack([np.zeros_like(margin), -margin, margin], axis=-1)  # batch+(N, 3)
        costs = np.array([1.0, 0.5, 0.5])
        closing = speeds[:, None] - proj[..., None, :]  # batch + (S, N)
        closing = np.where(np.abs(closing) > MIN_CLOSING_SPEED, closing,
                           np.where(closing >= 0, MIN_CLOSING_SPEED, -MIN_CLOSING_SPEED))
        ttc = (dist[..., None, :, None] + offsets[..., None, :, :]) / closing[..., None]
        valid = ((ttc >= 0) & (speeds[:, None, None] != tr.speed[..., None, :, None])
                 & others[..., None, :, None])  # batch + (S, N, 3)
        lane = np.broadcast_to(env._frame.nearest[..., None, :, None], valid.shape)
        period = 1.0 / env.config["policy_frequency"]
        t = np.where(valid, ttc / period, -1.0)
        w = np.broadcast_to(np.arange(int(np.prod(batch))).reshape(batch + (1, 1, 1)),
                            valid.shape)
        s_idx = np.broadcast_to(np.arange(speeds.size)[:, None, None], valid.shape)
        cost = np.broadcast_to(costs, valid.shape)
        grid = np.zeros((int(np.prod(batch)), speeds.size, lanes, self.steps))
        for step in (t.astype(np.int64), np.ceil(t).astype(np.int64)):
            ok = valid & (step >= 0) & (step < self.steps) & (lane < lanes)
            np.maximum.at(grid, (w[ok], s_idx[ok], lane[ok], step[ok]), cost[ok])
        return grid.reshape(batch + grid.shape[1:])

    def observe(self) -> np.ndarray:
        """(3, 3, T) for one world, ``batch + (3, 3, T)`` for a batch."""
        speeds, index = self.ego_speeds()
        grid = self.grid(speeds)  # batch + (S, L, T)
        offsets = np.arange(-1, 2)
        lanes = offsets + np.asarray(self.env.ego_lane)[..., None]  # batch + (3,)
        rows = np.clip(offsets + index[..., None], 0, speeds.size - 1)
        on = (lanes >= 0) & (lanes < grid.shape[-2])
        picked = np.take_along_axis(grid, rows[..., :, None, None], axis=-3)
        picked = np.take_along_axis(picked, np.clip(lanes, 0, grid.shape[-2] - 1)[..., None, :,
                                                                                  None], axis=-2)
        return np.where(on[..., None, :, None], picked, 1.0).astype(np.float32)
