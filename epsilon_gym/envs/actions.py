"""Action types: ``semantic`` (default, ``Discrete(9)``), ``meta`` (highway-env's 5 meta-actions,
``Discrete(5)``), ``continuous`` (``Box(-1, 1, (2,))``: acceleration, steering), and highway-env's
``DiscreteMetaAction``, ``ContinuousAction`` and ``DiscreteAction`` with its options.
Each turns actions into commands on the ego (vehicle 0) of one world (``act``) or of a batch of
worlds (``act_batch``, one action per world) and rejects actions outside its space with a
``ValueError``. Options and spaces: docs/envs.md; design and batches: docs/design/envs.md.
"""

from __future__ import annotations

import itertools

import numpy as np
from gymnasium import spaces

from ..traffic.bicycle import ACCEL_RANGE, STEER_RANGE
from ..traffic.ego_control import apply_semantic
from ..traffic.sim import LANE_CHANGE_REACH
from ..traffic.state import LEFT, RIGHT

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
    a = _as_array(action)
    if (a is None or a.dtype.kind not in "fiu" or a.shape != (size,) or not np.all(np.isfinite(a))
            or (not clip and np.any(np.abs(a) > 1.0))):
        within = "finite numbers" if clip else "finite numbers in [-1, 1]"
        raise ValueError(f"{name} action must be {size} {within} (action space "
                         f"Box(-1.0, 1.0, ({size},), float32)), got {action!r}")
    return np.clip(a.astype(float), -1.0, 1.0) if clip else a.astype(float)


def _as_array(action) -> np.ndarray | None:
    """``action`` as an array if it is an array or a (non-ragged) sequence, else None."""
    try:
        return np.asarray(action) if isinstance(action, (np.ndarray, list, tuple)) else None
    except ValueError:  # ragged sequences
        return None


def _describe(actions) -> str:
    a = _as_array(actions)
    return f"an array of shape {a.shape} and dtype {a.dtype}" if a is not None else repr(actions)


def _first_world(bad: np.ndarray) -> int | tuple[int, ...]:
    """The index of the first world flagged in ``bad`` (an int for one batch axis)."""
    w = tuple(int(i) for i in np.argwhere(bad)[0])
    return w[0] if len(w) == 1 else w


def discrete_indices(actions, n: int, name: str, batch_shape: tuple[int, ...]) -> np.ndarray:
    """The int64 indices of a batch of ``Discrete(n)`` actions: an integer array (or sequence)
    of ``batch_shape``, every entry in 0..n-1; else ``ValueError`` (naming the first bad
    world for values out of range)."""
    a = _as_array(actions)
    if a is None or a.dtype.kind not in "iu" or a.shape != tuple(batch_shape):
        raise ValueError(f"{name} actions must be an integer array of shape {tuple(batch_shape)} "
                         f"(one action per world, each in 0..{n - 1}: action space "
                         f"Discrete({n})), got {_describe(actions)}")
    bad = (a < 0) | (a >= n)
    if np.any(bad):
        w = _first_world(bad)
        raise ValueError(f"{name} action of world {w} must be an integer in 0..{n - 1} "
                         f"(action space Discrete({n})), got {a[w].tolist()!r}")
    return a.astype(np.int64)


def continuous_batch(actions, size: int, name: str, batch_shape: tuple[int, ...],
                     clip: bool = False) -> np.ndarray:
    """The float64 values of a batch of ``Box(-1, 1, (size,))`` actions: a real array (or
    sequence) of shape ``batch_shape + (size,)``, finite, in [-1, 1] unless ``clip`` (then
    clipped); else ``ValueError`` (naming the first bad world for bad values)."""
    shape = tuple(batch_shape) + (size,)
    a = _as_array(actions)
    if a is None or a.dtype.kind not in "fiu" or a.shape != shape:
        raise ValueError(f"{name} actions must be a real array of shape {shape} (one action "
                         f"per world, action space Box(-1.0, 1.0, ({size},), float32)), got "
                         f"{_describe(actions)}")
    bad = ~np.all(np.isfinite(a), axis=-1)
    if not clip:
        bad |= np.any(np.abs(a) > 1.0, axis=-1)
    if np.any(bad):
        w = _first_world(bad)
        within = "finite numbers" if clip else "finite numbers in [-1, 1]"
        raise ValueError(f"{name} action of world {w} must be {size} {within} (action space "
                         f"Box(-1.0, 1.0, ({size},), float32)), got {a[w].tolist()!r}")
    return np.clip(a.astype(float), -1.0, 1.0) if clip else a.astype(float)


def highway_speed_indices(speed, target_speeds: np.ndarray) -> np.ndarray:
    """highway-env's ``MDPVehicle.speed_to_index`` (vectorised): the index of ``speed`` [m/s]
    rounded on the uniform grid of ``target_speeds`` (exact ties round half to even), clamped
    to the grid; int64 array of ``speed``'s shape."""
    x = (np.asarray(speed, dtype=float) - target_speeds[0]) / (target_speeds[-1]
                                                               - target_speeds[0])
    return np.clip(np.round(x * (target_speeds.size - 1)), 0,
                   target_speeds.size - 1).astype(np.int64)


def highway_speed_index(speed: float, target_speeds: np.ndarray) -> int:
    """``highway_speed_indices`` of one speed [m/s]."""
    return int(highway_speed_indices(speed, target_speeds))


class ActionType:
    """Base of the action types. ``env`` is the owner (the single env, or the vector env):
    it exposes ``traffic`` (fields ``batch + (N,)``, ego = vehicle 0), ``geometry``,
    ``ego_lane`` and ``reference_speed`` (of the batch shape). Each type defines ``space()``
    (one world's), ``check`` / ``check_batch`` (validate one action / one action per world)
    and ``command`` (apply checked values, batch-generically); ``tick`` runs every simulation
    tick; ``reset_worlds(mask)`` forgets the per-world state of the worlds in ``mask`` (a bool
    array of the batch shape)."""

    name = "action"

    def __init__(self, env) -> None:
        self.env = env

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.env.traffic.x.shape[:-1]

    def act(self, action) -> None:
        """Apply one action (single env; ``ValueError`` outside the action space)."""
        self.command(self.check(action))

    def act_batch(self, actions) -> None:
        """Apply one action per world: ``actions`` of shape ``batch`` (discrete spaces) or
        ``batch + (k,)`` (``Box((k,))``); ``ValueError`` naming the first bad world."""
        self.command(self.check_batch(actions))

    def tick(self) -> None:
        """Per simulation tick: nothing (the IDM and pure pursuit run in traffic.sim)."""

    def reset_worlds(self, mask) -> None:
        """Forget the per-world state of the worlds in ``mask`` (none here)."""


class SemanticAction(ActionType):
    name = "semantic"

    def __init__(self, env, **_):
        super().__init__(env)

    def space(self) -> spaces.Space:
        return spaces.Discrete(9)

    def check(self, action) -> int:
        return discrete_index(action, 9, self.name)

    def check_batch(self, actions) -> np.ndarray:
        return discrete_indices(actions, 9, self.name, self.batch_shape)

    def command(self, index) -> None:
        lat, lon = np.divmod(np.asarray(index), 3)
        env = self.env
        apply_semantic(env.traffic, 0, lat, lon, env.ego_lane, env.geometry.left_ids,
                       env.geometry.right_ids, env.reference_speed)
        left, right = side_lanes(env)
        tr = env.traffic
        tgt = tr.target_lane[..., 0]
        # no change into a lane that is not beside the ego here (before an exit lane begins)
        blocked = ((lat == LEFT) & (left < 0)) | ((lat == RIGHT) & (right < 0))
        tr.target_lane[..., 0] = np.where(blocked, env.ego_lane, tgt)


def side_lanes(env) -> tuple[np.ndarray, np.ndarray]:
    """The lane ids left and right of the ego's nearest lane that it can change into now
    (the lane extends to the ego's position and its centre is within
    ``LANE_CHANGE_REACH`` lane widths), -1 where none; shape ``batch``."""
    frame, geometry = env._frame, env.geometry
    lane = np.asarray(env.ego_lane)
    out = []
    for ids in (geometry.left_ids, geometry.right_ids):
        side = ids[lane]
        c = np.maximum(side, 0)[..., None]
        on = np.take_along_axis(frame.on[..., 0, :], c, axis=-1)[..., 0]
        d = np.take_along_axis(frame.d[..., 0, :], c, axis=-1)[..., 0]
        near = np.abs(d) < LANE_CHANGE_REACH * geometry.widths[np.maximum(side, 0)]
        out.append(np.where((side >= 0) & on & near, side, -1))
    return out[0], out[1]


class MetaAction(ActionType):
    """``meta``: ``target_speed`` [m/s] is per world (an array of the batch shape, NaN until
    the world's first action)."""

    name = "meta"

    def __init__(self, env, target_speeds=(20.0, 25.0, 30.0), **_):
        super().__init__(env)
        self.target_speeds = np.asarray(target_speeds, dtype=float)
        self.target_speed = np.full((), np.nan)
        self.actions = META_ACTIONS

    def space(self) -> spaces.Space:
        return spaces.Discrete(len(self.actions))

    def check(self, action) -> int:
        return discrete_index(action, len(self.actions), self.name)

    def check_batch(self, actions) -> np.ndarray:
        return discrete_indices(actions, len(self.actions), self.name, self.batch_shape)

    def speed_indices(self, speed) -> np.ndarray:
        """The index of the target speed nearest to ``speed`` [m/s] (ties: the lower), int64
        array of ``speed``'s shape."""
        speed = np.asarray(speed, dtype=float)
        return np.argmin(np.abs(self.target_speeds - speed[..., None]), axis=-1)

    def speed_index(self, speed: float) -> int:
        """``speed_indices`` of one speed [m/s]."""
        return int(self.speed_indices(speed))

    def current_target_speed(self) -> np.ndarray:
        """The target speed [m/s] per world, the ego's speed where none is set yet."""
        speed = self.env.traffic.speed[..., 0]
        return np.where(np.isnan(self.target_speed), speed, self.target_speed)

    def command(self, index) -> None:
        label = np.array([self.actions[i] for i in range(len(self.actions))])[index]
        env, tr = self.env, self.env.traffic
        speeds, top = self.target_speeds, len(self.target_speeds) - 1
        idx = self.speed_indices(tr.speed[..., 0])
        target = np.where(np.isnan(self.target_speed), speeds[idx], self.target_speed)
        target = np.where(label == "FASTER", speeds[np.minimum(idx + 1, top)], target)
        self.target_speed = np.where(label == "SLOWER", speeds[np.maximum(idx - 1, 0)], target)
        left, right = side_lanes(env)
        lanes = np.where((label == "LANE_LEFT") & (left >= 0), left, tr.target_lane[..., 0])
        tr.target_lane[..., 0] = np.where((label == "LANE_RIGHT") & (right >= 0), right, lanes)
        tr.mobil[..., 0] = False
        tr.steer_cmd[..., 0] = np.nan

    def tick(self) -> None:
        tr = self.env.traffic
        tr.accel_cmd[..., 0] = np.clip((self.current_target_speed() - tr.speed[..., 0]) / META_TAU,
                                       -META_MAX_ACCEL, META_MAX_ACCEL)

    def reset_worlds(self, mask) -> None:
        """Unset the target speed of the worlds in ``mask``."""
        self.target_speed = np.where(mask, np.nan, self.target_speed)


class DiscreteMetaAction(MetaAction):
    """highway-env's ``DiscreteMetaAction``: ``meta`` with highway-env's options and its speed
    index (``highway_speed_indices``); without ``lateral`` the actions are SLOWER, IDLE,
    FASTER, without ``longitudinal`` LANE_LEFT, IDLE, LANE_RIGHT (``Discrete(3)``)."""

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

    def speed_indices(self, speed) -> np.ndarray:
        return highway_speed_indices(speed, self.target_speeds)


class ContinuousAction(ActionType):
    name = "continuous"

    def __init__(self, env, **_):
        super().__init__(env)

    def space(self) -> spaces.Space:
        return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def check(self, action) -> np.ndarray:
        return continuous_values(action)

    def check_batch(self, actions) -> np.ndarray:
        return continuous_batch(actions, 2, self.name, self.batch_shape)

    def command(self, a: np.ndarray) -> None:
        tr = self.env.traffic
        tr.accel_cmd[..., 0] = ACCEL_RANGE * a[..., 0]
        tr.steer_cmd[..., 0] = STEER_RANGE * a[..., 1]
        tr.mobil[..., 0] = False

    def tick(self) -> None:
        # direct control declares no lane change: the ego's target lane is the lane it is in
        # (perceive() reports it; left at the spawn lane it read as a lane change back there)
        self.env.traffic.target_lane[..., 0] = self.env.ego_lane


class HighwayContinuousAction(ActionType):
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
        super().__init__(env)
        self.acceleration_range = tuple(acceleration_range or (-ACCEL_RANGE, ACCEL_RANGE))
        self.steering_range = tuple(steering_range or (-STEER_RANGE, STEER_RANGE))
        self.longitudinal, self.lateral, self.clip = bool(longitudinal), bool(lateral), clip
        self.size = 2 if longitudinal and lateral else 1

    def space(self) -> spaces.Space:
        return spaces.Box(-1.0, 1.0, shape=(self.size,), dtype=np.float32)

    def check(self, action):
        return continuous_values(action, self.size, self.name, clip=self.clip)

    def check_batch(self, actions) -> np.ndarray:
        return continuous_batch(actions, self.size, self.name, self.batch_shape, clip=self.clip)

    def commands(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Acceleration [m/s^2] and front-wheel angle [rad] of action values ``a`` (shape
        ``batch + (size,)``), each of the batch shape."""
        zero = np.zeros(a.shape[:-1])
        lo, hi = self.acceleration_range
        accel = lo + (a[..., 0] + 1.0) * (hi - lo) / 2.0 if self.longitudinal else zero
        lo, hi = self.steering_range
        steer = lo + (a[..., -1] + 1.0) * (hi - lo) / 2.0 if self.lateral else zero
        return accel, steer

    def command(self, a: np.ndarray) -> None:
        accel, steer = self.commands(a)
        tr = self.env.traffic
        tr.accel_cmd[..., 0], tr.steer_cmd[..., 0] = accel, steer
        tr.mobil[..., 0] = False

    def tick(self) -> None:
        # direct control declares no lane change (as ``continuous``)
        self.env.traffic.target_lane[..., 0] = self.env.ego_lane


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

    def check_batch(self, actions) -> np.ndarray:
        return discrete_indices(actions, len(self.grid), self.name, self.batch_shape)

    def command(self, index) -> None:
        super().command(self.grid[index])


ACTION_CLASSES = {"semantic": SemanticAction, "meta": MetaAction, "continuous": ContinuousAction,
                  "DiscreteMetaAction": DiscreteMetaAction,
                  "ContinuousAction": HighwayContinuousAction,
                  "DiscreteAction": HighwayDiscreteAction}


def make_action_type(env, config: dict) -> ActionType:
    """The action type named by ``config["type"]`` with the config's other keys as options
    (a config already checked by ``envs.config.validate``)."""
    kwargs = {k: v for k, v in config.items() if k != "type"}
    return ACTION_CLASSES[config["type"]](env, **kwargs)
