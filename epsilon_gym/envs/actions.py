"""Action types: ``semantic`` (default, ``Discrete(9)``), ``meta`` (highway-env's 5 meta-actions,
``Discrete(5)``) and ``continuous`` (``Box(-1, 1, (2,))``: acceleration, steering).

Each turns an agent's action into commands on the ego (vehicle 0 of the traffic arrays) and
rejects actions outside its space with a ``ValueError``. What each action does, and how it
compares with highway-env's, is in docs/design/envs.md.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ..traffic.bicycle import ACCEL_RANGE, STEER_RANGE
from ..traffic.ego_control import apply_semantic, split_action

META_ACTIONS = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
META_TAU = 0.6  # [s] highway-env's TAU_ACC
META_MAX_ACCEL = 6.0  # [m/s^2] bound of the meta action's speed P-controller


def discrete_index(action, n: int, name: str) -> int:
    """The index of a ``Discrete(n)`` action: a Python or numpy integer, or a 0-d integer
    array (what SB3's ``predict`` returns), in 0..n-1; anything else raises ``ValueError``."""
    is_int = isinstance(action, (int, np.integer)) and not isinstance(action, bool)
    is_int_array = (isinstance(action, np.ndarray) and action.shape == ()
                    and np.issubdtype(action.dtype, np.integer))
    if not (is_int or is_int_array) or not 0 <= int(action) < n:
        raise ValueError(f"{name} action must be an integer in 0..{n - 1} (action space "
                         f"Discrete({n}); a Python or numpy integer or a 0-d integer array), "
                         f"got {action!r}")
    return int(action)


def continuous_values(action) -> np.ndarray:
    """The float64 values of a ``Box(-1, 1, (2,))`` action: an array or sequence of 2 finite
    real numbers in [-1, 1]; anything else (other shapes, types, out-of-range values) raises
    ``ValueError`` (values are never clipped)."""
    try:
        a = np.asarray(action) if isinstance(action, (np.ndarray, list, tuple)) else None
    except ValueError:  # ragged sequences
        a = None
    if (a is None or a.dtype.kind not in "fiu" or a.shape != (2,) or not np.all(np.isfinite(a))
            or np.any(np.abs(a) > 1.0)):
        raise ValueError("continuous action must be 2 finite numbers in [-1, 1] (action space "
                         f"Box(-1.0, 1.0, (2,), float32)), got {action!r}")
    return a.astype(float)


class SemanticAction:
    name = "semantic"

    def __init__(self, env, **_):
        self.env = env

    def space(self) -> spaces.Space:
        return spaces.Discrete(9)

    def check(self, action) -> int:
        return discrete_index(action, 9, self.name)

    def act(self, action) -> None:
        index = self.check(action)
        lat, lon = split_action(index)
        env = self.env
        apply_semantic(env.traffic, 0, lat, lon, env.ego_lane, env.geometry.left_ids,
                       env.geometry.right_ids, env.reference_speed)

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

    def check(self, action) -> int:
        return discrete_index(action, len(META_ACTIONS), self.name)

    def act(self, action) -> None:
        a = self.check(action)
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
        tr.accel_cmd[0] = np.clip((target - tr.speed[0]) / META_TAU,
                                  -META_MAX_ACCEL, META_MAX_ACCEL)


class ContinuousAction:
    name = "continuous"

    def __init__(self, env, **_):
        self.env = env

    def space(self) -> spaces.Space:
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def check(self, action) -> np.ndarray:
        return continuous_values(action)

    def act(self, action) -> None:
        a = self.check(action)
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
