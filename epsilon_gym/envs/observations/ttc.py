"""highway-env's ``TimeToCollision`` observation in numpy: a (3, 3, T) float32 grid, T = horizon
x policy_frequency; axes: the ego's target speed index - 1, itself, + 1 (clamped to the target
speeds); lanes left, own, right (1 off the road); predicted-collision time in steps of one policy
period. An entry is 1 where driving at that speed reaches a vehicle's centre on that lane then,
0.5 where it reaches its front or rear bumper, 0 where it reaches none (vehicles off the main
road, on a ramp, are not counted).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ..actions import highway_speed_index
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

    def ego_speeds(self) -> tuple[np.ndarray, int]:
        """The ego's target speeds [m/s] and current index: those of a meta action type, else
        highway-env's defaults with the index nearest to the current speed."""
        action = self.env.action_type
        speeds = getattr(action, "target_speeds", None)
        speeds = np.asarray(DEFAULT_TARGET_SPEEDS if speeds is None else speeds, dtype=float)
        target = getattr(action, "target_speed", None)
        current = float(self.env.traffic.speed[0]) if target is None else float(target)
        return speeds, highway_speed_index(current, speeds)

    def grid(self, speeds: np.ndarray) -> np.ndarray:
        """The (speeds, lanes, T) cost grid over every target speed and main-road lane."""
        env, tr = self.env, self.env.traffic
        lanes = env.main_lanes_count
        grid = np.zeros((speeds.size, lanes, self.steps))
        others = np.flatnonzero(tr.active)
        others = others[others != 0]
        dist = ego_lane_distance(env)[others]
        proj = tr.speed[others] * np.cos(tr.heading[others] - tr.heading[0])
        margin = 0.5 * (tr.length[others] + tr.length[0])
        offsets = np.stack([np.zeros_like(margin), -margin, margin], axis=-1)  # (M, 3)
        costs = np.array([1.0, 0.5, 0.5])
        closing = speeds[:, None] - proj[None, :]  # (S, M)
        closing = np.where(np.abs(closing) > MIN_CLOSING_SPEED, closing,
                           np.where(closing >= 0, MIN_CLOSING_SPEED, -MIN_CLOSING_SPEED))
        ttc = (dist[None, :, None] + offsets[None]) / closing[..., None]  # (S, M, 3)
        valid = (ttc >= 0) & (speeds[:, None, None] != tr.speed[others][None, :, None])
        lane = env._frame.nearest[others]
        period = 1.0 / env.config["policy_frequency"]
        s_idx, m_idx, p_idx = np.nonzero(valid)
        t = ttc[s_idx, m_idx, p_idx] / period
        for step in (t.astype(np.int64), np.ceil(t).astype(np.int64)):
            ok = (step >= 0) & (step < self.steps) & (lane[m_idx] < lanes)
            np.maximum.at(grid, (s_idx[ok], lane[m_idx[ok]], step[ok]), costs[p_idx[ok]])
        return grid

    def observe(self) -> np.ndarray:
        speeds, index = self.ego_speeds()
        grid = self.grid(speeds)
        lanes = np.arange(-1, 2) + int(self.env.ego_lane)
        rows = np.clip(np.arange(-1, 2) + index, 0, speeds.size - 1)
        obs = np.ones((3, 3, self.steps))
        on = (lanes >= 0) & (lanes < grid.shape[1])
        obs[:, on] = grid[rows][:, lanes[on]]
        return obs.astype(np.float32)
