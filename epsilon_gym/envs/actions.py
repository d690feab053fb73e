"""Action types: ``semantic`` (default), ``meta`` (highway-env's 5) and ``continuous``.

Each turns an agent's action into commands on the ego (vehicle 0 of the traffic arrays):

- ``semantic`` — ``Discrete(9)``, index ``3 * lateral + longitudinal``, lateral {0 keep,
  1 left, 2 right} x longitudinal {0 accelerate, 1 maintain, 2 decelerate}; executed by
  ``traffic.ego_control`` (IDM car following + pure pursuit), the controller EUDM's rollouts
  assume. See that module for exactly what each does.
- ``meta`` — ``Discrete(5)``: highway-env's {0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER,
  4 SLOWER} over ``target_speeds`` (default [20, 25, 30] m/s); as highway-env's MDPVehicle the
  speed is a P-controller a = (v* - v) / 0.6 s (clipped to [-6, 6] m/s^2) with **no car
  following**; FASTER/SLOWER index from the current speed. Lateral: pure pursuit to the target lane.
- ``continuous`` — ``Box(-1, 1, (2,))``: [acceleration, steering], acceleration = 5 a m/s^2,
  front-wheel steering = (pi/4) delta rad (positive turns toward +y, highway-env's convention),
  held for the whole policy step. No lane keeping: the agent steers.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ..traffic.bicycle import ACCEL_RANGE, STEER_RANGE
from ..traffic.ego_control import apply_semantic, split_action

META_ACTIONS = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
META_TAU = 0.6  # [s] highway-env's TAU_ACC


class SemanticAction:
    name = "semantic"

    def __init__(self, env, **_):
        self.env = env
        self.last_action = None

    def space(self) -> spaces.Space:
        return spaces.Discrete(9)

    def act(self, action) -> None:
        lat, lon = split_action(int(np.asarray(action).reshape(())) if np.ndim(action) else action)
        env = self.env
        apply_semantic(env.traffic, 0, lat, lon, env.ego_lane, env.geometry.left_ids,
                       env.geometry.right_ids, env.reference_speed)
        self.last_action = int(np.asarray(action))

    def tick(self) -> None:
        """Per simulation tick: nothing (the IDM and pure pursuit run in traffic.sim)."""


class MetaAction:
    name = "meta"

    def __init__(self, env, target_speeds=(20.0, 25.0, 30.0), **_):
        self.env = env
        self.target_speeds = np.asarray(target_speeds, dtype=float)
        self.target_speed = None

    def space(self) -> spaces.Space:
        return spaces.Discrete(5)

    def act(self, action) -> None:
        a = int(np.asarray(action))
        if a not in META_ACTIONS:
            raise ValueError(f"meta action must be an integer in 0..4, got {action!r}")
        env, tr = self.env, self.env.traffic
        v = float(tr.speed[0])
        idx = int(np.argmin(np.abs(self.target_speeds - v)))
        if self.target_speed is None:
            self.target_speed = self.target_speeds[idx]
        if a == 3:
            self.target_speed = self.target_speeds[min(idx + 1, len(self.target_speeds) - 1)]
        elif a == 4:
            self.target_speed = self.target_speeds[max(idx - 1, 0)]
        lane = env.ego_lane
        g = env.geometry
        if a == 0 and g.left_ids[lane] >= 0:
            tr.target_lane[0] = g.left_ids[lane]
        elif a == 2 and g.right_ids[lane] >= 0:
            tr.target_lane[0] = g.right_ids[lane]
        tr.mobil[0] = False
        tr.steer_cmd[0] = np.nan

    def tick(self) -> None:
        tr = self.env.traffic
        target = self.target_speed if self.target_speed is not None else tr.speed[0]
        tr.accel_cmd[0] = np.clip((target - tr.speed[0]) / META_TAU, -6.0, 6.0)


class ContinuousAction:
    name = "continuous"

    def __init__(self, env, **_):
        self.env = env

    def space(self) -> spaces.Space:
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def act(self, action) -> None:
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"continuous action must be 2 finite numbers in [-1, 1], got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        tr = self.env.traffic
        tr.accel_cmd[0] = ACCEL_RANGE * a[0]
        tr.steer_cmd[0] = STEER_RANGE * a[1]
        tr.mobil[0] = False

    def tick(self) -> None:
        # direct control declares no lane change: the ego's target lane is the lane it is in
        # (perceive() reports it; left at the spawn lane it read as a lane change back there)
        self.env.traffic.target_lane[0] = self.env.ego_lane


ACTION_CLASSES = {"semantic": SemanticAction, "meta": MetaAction, "continuous": ContinuousAction}


def make_action_type(env, config: dict):
    kwargs = {k: v for k, v in config.items() if k != "type"}
    return ACTION_CLASSES[config["type"]](env, **kwargs)
