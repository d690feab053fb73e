"""Action types: ``semantic`` (default, ``Discrete(9)``), ``meta`` (highway-env's 5 meta-actions,
``Discrete(5)``), ``continuous`` (``Box(-1, 1, (2,))``: acceleration, steering), and highway-env's
``DiscreteMetaAction``, ``ContinuousAction`` and ``DiscreteAction`` with its options.
Each turns an agent's action into commands on the ego (vehicle 0 of the traffic arrays) and
rejects actions outside its space with a ``ValueError``. Options and spaces: docs/envs.md; how
each compares with highway-env's: docs/design/envs.md.
"""

from __future__ import annotations

import itertools

import numpy as np
from gymnasium import spaces

from ..traffic.bicycle import ACCEL_RANGE, STEER_RANGE
from ..traffic.ego_control import apply_semantic, split_action

META_ACTIONS = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
META_LONGITUDINAL = {0: "SLOWER", 1: "IDLE", 2: "FASTER"}  # DiscreteMetaAction, lateral off
META_LATERAL = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT"}  # DiscreteMetaAction, longitudinal off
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


def continuous_values(action, size: int = 2, name: str = "continuous",
                      clip: bool = False) -> np.ndarray:
    """The float64 values of a ``Box(-1, 1, (size,))`` action: an array or sequence of ``size``
    finite real numbers in [-1, 1] (any finite numbers, clipped to [-1, 1], if ``clip``);
    anything else (other shapes, types, out-of-range values) raises ``ValueError``."""
    try:
        a = np.asarray(action) if isinstance(action, (np.ndarray, list, tuple)) else None
    except ValueError:  # ragged sequences
        a = None
    if (a is None or a.dtype.kind not in "fiu" or a.shape != (size,) or not np.all(np.isfinite(a))
            or (not clip and np.any(np.abs(a) > 1.0))):
        within = "finite numbers" if clip else "finite numbers in [-1, 1]"
        raise ValueError(f"{name} action must be {size} {within} (action space "
                         f"Box(-1.0, 1.0, ({size},), float32)), got {action!r}")
    return np.clip(a.astype(float), -1.0, 1.0) if clip else a.astype(float)


def highway_speed_index(speed: float, target_speeds: np.ndarray) -> int:
    """highway-env's ``MDPVehicle.speed_to_index``: the index of ``speed`` [m/s] rounded on the
    uniform grid of ``target_speeds`` (exact ties round half to even), clamped to the grid."""
    x = (speed - target_speeds[0]) / (target_speeds[-1] - target_speeds[0])
    return int(np.clip(np.round(x * (target_speeds.size - 1)), 0, target_speeds.size - 1))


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
        self.actions = META_ACTIONS

    def space(self) -> spaces.Space:
        return spaces.Discrete(len(self.actions))

    def check(self, action) -> int:
        return discrete_index(action, len(self.actions), self.name)

    def speed_index(self, speed: float) -> int:
        """The index of the target speed nearest to ``speed`` [m/s] (ties: the lower)."""
        return int(np.argmin(np.abs(self.target_speeds - speed)))

    def act(self, action) -> None:
        label = self.actions[self.check(action)]
        env, tr = self.env, self.env.traffic
        idx = self.speed_index(float(tr.speed[0]))
        if self.target_speed is None:
            self.target_speed = self.target_speeds[idx]
        if label == "FASTER":
            self.target_speed = self.target_speeds[min(idx + 1, len(self.target_speeds) - 1)]
        elif label == "SLOWER":
            self.target_speed = self.target_speeds[max(idx - 1, 0)]
        lane = env.ego_lane
        g = env.geometry
        if label == "LANE_LEFT" and g.left_ids[lane] >= 0:
            tr.target_lane[0] = g.left_ids[lane]
        elif label == "LANE_RIGHT" and g.right_ids[lane] >= 0:
            tr.target_lane[0] = g.right_ids[lane]
        tr.mobil[0] = False
        tr.steer_cmd[0] = np.nan

    def tick(self) -> None:
        tr = self.env.traffic
        target = self.target_speed if self.target_speed is not None else tr.speed[0]
        tr.accel_cmd[0] = np.clip((target - tr.speed[0]) / META_TAU,
                                  -META_MAX_ACCEL, META_MAX_ACCEL)


class DiscreteMetaAction(MetaAction):
    """highway-env's ``DiscreteMetaAction``: ``meta`` with highway-env's options and its speed
    index (``highway_speed_index``); without ``lateral`` the actions are SLOWER, IDLE, FASTER,
    without ``longitudinal`` LANE_LEFT, IDLE, LANE_RIGHT (``Discrete(3)``)."""

    name = "DiscreteMetaAction"

    def __init__(self, env, longitudinal: bool = True, lateral: bool = True,
                 target_speeds=None) -> None:
        super().__init__(env, **({} if target_speeds is None else
                                 {"target_speeds": target_speeds}))
        if not (longitudinal or lateral):
            raise ValueError("DiscreteMetaAction: longitudinal and lateral are both false; "
                             "at least one must be true")
        self.actions = (META_ACTIONS if longitudinal and lateral
                        else META_LONGITUDINAL if longitudinal else META_LATERAL)

    def speed_index(self, speed: float) -> int:
        return highway_speed_index(speed, self.target_speeds)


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


class HighwayContinuousAction:
    """highway-env's ``ContinuousAction``: ``Box(-1, 1, (2,))`` (acceleration, steering), or
    ``(1,)`` with only one of ``longitudinal`` / ``lateral`` (the other command 0), mapped
    linearly onto ``acceleration_range`` [m/s^2] and ``steering_range`` [rad] (front wheels);
    with ``clip`` any finite action is clipped to [-1, 1], else values outside raise."""

    name = "ContinuousAction"

    def __init__(self, env, acceleration_range=None, steering_range=None,
                 longitudinal: bool = True, lateral: bool = True, clip: bool = True,
                 dynamical: bool = False, speed_range=None) -> None:
        if dynamical or speed_range is not None or not (longitudinal or lateral):
            raise ValueError(f"{self.name}: dynamical must be false, speed_range null and at "
                             "least one of longitudinal / lateral true")
        self.env = env
        self.acceleration_range = tuple(acceleration_range or (-ACCEL_RANGE, ACCEL_RANGE))
        self.steering_range = tuple(steering_range or (-STEER_RANGE, STEER_RANGE))
        self.longitudinal, self.lateral, self.clip = bool(longitudinal), bool(lateral), clip
        self.size = 2 if longitudinal and lateral else 1

    def space(self) -> spaces.Space:
        return spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)

    def check(self, action):
        return continuous_values(action, self.size, self.name, clip=self.clip)

    def commands(self, a: np.ndarray) -> tuple[float, float]:
        """Acceleration [m/s^2] and front-wheel angle [rad] of action values ``a``."""
        lo, hi = self.acceleration_range
        accel = lo + (a[0] + 1.0) * (hi - lo) / 2.0 if self.longitudinal else 0.0
        lo, hi = self.steering_range
        steer = lo + (a[-1] + 1.0) * (hi - lo) / 2.0 if self.lateral else 0.0
        return float(accel), float(steer)

    def values(self, action) -> np.ndarray:
        """The action's values in [-1, 1] per axis (after ``check``)."""
        return self.check(action)

    def act(self, action) -> None:
        accel, steer = self.commands(self.values(action))
        tr = self.env.traffic
        tr.accel_cmd[0], tr.steer_cmd[0] = accel, steer
        tr.mobil[0] = False

    def tick(self) -> None:
        # direct control declares no lane change (as ``continuous``)
        self.env.traffic.target_lane[0] = self.env.ego_lane


class HighwayDiscreteAction(HighwayContinuousAction):
    """highway-env's ``DiscreteAction``: ``Discrete(actions_per_axis ** size)``, index k the
    k-th of the grid of ``actions_per_axis`` evenly spaced values in [-1, 1] per axis
    (itertools.product order, the last axis fastest) of ``ContinuousAction``."""

    name = "DiscreteAction"

    def __init__(self, env, actions_per_axis: int = 3, **options) -> None:
        super().__init__(env, **options)
        self.actions_per_axis = int(actions_per_axis)
        axis = np.linspace(-1.0, 1.0, self.actions_per_axis)
        self.grid = np.array(list(itertools.product(*[axis] * self.size)))

    def space(self) -> spaces.Space:
        return spaces.Discrete(len(self.grid))

    def check(self, action) -> int:
        return discrete_index(action, len(self.grid), self.name)

    def values(self, action) -> np.ndarray:
        return self.grid[self.check(action)]


ACTION_CLASSES = {"semantic": SemanticAction, "meta": MetaAction, "continuous": ContinuousAction,
                  "DiscreteMetaAction": DiscreteMetaAction,
                  "ContinuousAction": HighwayContinuousAction,
                  "DiscreteAction": HighwayDiscreteAction}


def make_action_type(env, config: dict):
    """The action type named by ``config["type"]`` with the config's other keys as options
    (a config already checked by ``envs.config.validate``)."""
    kwargs = {k: v for k, v in config.items() if k != "type"}
    return ACTION_CLASSES[config["type"]](env, **kwargs)
