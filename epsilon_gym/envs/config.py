"""Env configuration: defaults (each with its unit) and validation with clear errors.

Keys follow highway-env's names wherever it has one. Every key the env accepts is checked
(scenario, reward, perception, observation, action and highway-env's rendering keys): unknown
keys and bad values (wrong type, NaN, inf, out of range) raise ``ValueError`` naming the key and
what is allowed.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable

from ..traffic.bicycle import MAX_STEER
from ..traffic.drivers import STYLE_NAMES

KINEMATIC_FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h", "heading",
                      "route_distance", "route_changes", "lane_change", "accel", "steer")
# highway-env's Vehicle.to_dict features (the Kinematics and OccupancyGrid observations)
HIGHWAY_FEATURES = ("presence", "x", "y", "vx", "vy", "heading", "cos_h", "sin_h", "cos_d",
                    "sin_d", "long_off", "lat_off", "ang_off")
# perception noise std keys: (unit, largest value)
NOISE_KEYS = {"position_std": ("m", 50.0), "speed_std": ("m/s", 20.0),
              "heading_std": ("rad", math.pi)}
MAX_REWARD_WEIGHT = 1e6  # |reward weight| bound, keeps every reward sum finite
MIN_POLICY_FREQUENCY = 0.1  # [Hz] one policy step simulates at most 10 s

# highway-env's rendering / bookkeeping keys (AbstractEnv.default_config) that its viewer reads
RENDER_DEFAULTS = {
    "screen_width": 600,  # [px] rendered frame width
    "screen_height": 150,  # [px] rendered frame height
    "centering_position": [0.3, 0.5],  # ego position on the frame, fractions of width, height
    "scaling": 5.5,  # [px/m] zoom
    "show_trajectories": False,  # draw the vehicles' past positions
    "render_agent": True,  # draw the agent's observation panel (human mode)
    "offscreen_rendering": None,  # null: render off screen unless render_mode is "human"
    "manual_control": False,  # highway-env's keyboard control (ignored by these envs)
    "real_time_rendering": False,  # human mode: pace frames at the simulation frequency
    "neighbour_vehicles_connected_lanes": False,  # highway-env road lookup (unused here)
}


def default_config() -> dict:
    """The defaults shared by every scenario (scenarios override some)."""
    return {
        # observation: the ego and its vehicles_count - 1 nearest vehicles; x, vx scaled by
        # x_range [m] and speed_range [m/s]; other types: envs/observations/, docs/envs.md
        "observation": {"type": "kinematics", "vehicles_count": 7,
                        "features": ["presence", "x", "y", "vx", "vy", "cos_h", "sin_h"],
                        "x_range": 100.0, "speed_range": 40.0},
        # semantic | meta (+ target_speeds [m/s]) | continuous, or highway-env's
        # DiscreteMetaAction | ContinuousAction | DiscreteAction (docs/envs.md)
        "action": {"type": "semantic"},
        "lanes_count": 4,  # main-road lanes
        "vehicles_count": 40,  # other vehicles on the main road (the ego excluded)
        "vehicles_density": 1.0,  # traffic density factor: mean spawn gap (10 + 0.9 v_lim) / it
        "behind_fraction": 0.35,  # fraction of each lane's vehicles spawned behind the ego
        "initial_lane_id": None,  # the ego's start lane id; null: drawn uniformly
        "ego_speed": 25.0,  # [m/s] the ego's initial speed
        "ego_desired_speed": 30.0,  # [m/s] the ego's desired speed (capped by the speed limit)
        "speed_limit": 30.0,  # [m/s] every lane's speed limit
        "driver_styles": {"timid": 0.25, "normal": 0.5, "aggressive": 0.25},  # style weights
        "cut_in_rate": 0.0,  # fraction of drivers who cut in (CutIn-v0)
        "braking_rate": 0.0,  # fraction of drivers who brake hard at random (StopAndGo-v0)
        # perception noise stds: position [m], speed [m/s], heading [rad]
        "perception_noise": {"position_std": 0.0, "speed_std": 0.0, "heading_std": 0.0},
        "sensor_range": 150.0,  # [m] distance within which other vehicles are perceived
        "duration": 30.0,  # [s] simulated time until the episode is truncated
        "simulation_frequency": 10,  # [Hz] traffic ticks per second
        "policy_frequency": 2,  # [Hz] agent decisions per second
        "collision_reward": -1.0,  # weight of the ego-crashed term (0 or 1)
        "high_speed_reward": 0.4,  # weight of the forward-speed term (0..1 over the range below)
        "lane_change_reward": -0.05,  # weight of the lane-changed-this-step term (0 or 1)
        "right_lane_reward": 0.0,  # weight of the lane term (lane id / (lanes - 1), 0..1)
        "offroad_reward": -1.0,  # weight of the off-road term (0 or 1)
        "route_reward": 0.0,  # weight of the route-completed-this-step term (0 or 1)
        "route_failure_reward": 0.0,  # weight of the route-failed-this-step term (0 or 1)
        "route_progress_reward": 0.0,  # weight of the route-progress term (per 100 m to the goal)
        "reward_speed_range": [20.0, 30.0],  # [m/s] forward speeds mapped to 0..1
        "normalize_reward": True,  # map the weighted sum linearly onto [0, 1]
        "offroad_terminal": True,  # terminate when the ego leaves the road
        **RENDER_DEFAULTS,
    }


def _real(v) -> bool:
    """A finite real number (bools are not numbers here)."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _integer(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _num(lo=None, hi=None, integer=False, lo_open=False) -> tuple[Callable, str]:
    """A finite number (an integer if ``integer``) in [lo, hi] (lo excluded if ``lo_open``)."""
    def ok(v):
        if not (_integer(v) if integer else _real(v)):
            return False
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return False
        return hi is None or v <= hi
    bounds = []
    if lo is not None:
        bounds.append(f"> {lo}" if lo_open else f">= {lo}")
    if hi is not None:
        bounds.append(f"<= {hi}")
    kind = "an integer" if integer else "a finite number"
    return ok, " ".join([kind, " and ".join(bounds)]).strip()


def _bool() -> tuple[Callable, str]:
    return (lambda v: isinstance(v, bool)), "true or false"


def _check_styles(v) -> bool:
    return (isinstance(v, dict) and bool(v) and all(isinstance(k, str) for k in v)
            and set(v) <= set(STYLE_NAMES)
            and all(_real(w) and 0 <= w <= 1e6 for w in v.values()) and sum(v.values()) > 0)


def _pair(lo: float, hi: float, ordered: Callable[[float, float], bool]) -> Callable:
    """Check for a ``[low, high]`` pair of finite numbers in [lo, hi], ``ordered(low, high)``."""
    return lambda v: (isinstance(v, (list, tuple)) and len(v) == 2 and all(_real(x) for x in v)
                      and lo <= v[0] <= hi and lo <= v[1] <= hi and ordered(v[0], v[1]))


def _range(lo: float, hi: float, what: str) -> tuple[Callable, str]:
    return (_pair(lo, hi, lambda a, b: a < b),
            f"[low, high] {what} with {lo} <= low < high <= {hi}")


def _interval(lo: float, hi: float, what: str) -> tuple[Callable, str]:
    return (_pair(lo, hi, lambda a, b: a <= b),
            f"[low, high] {what} with {lo} <= low <= high <= {hi}")


def _weight() -> tuple[Callable, str]:
    return _num(-MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT)


VALIDATORS: dict[str, tuple[Callable, str]] = {
    "lanes_count": _num(2, 8, integer=True),
    "vehicles_count": _num(0, 200, integer=True),
    "vehicles_density": _num(0, 5, lo_open=True),
    "behind_fraction": _num(0, 0.9),
    "initial_lane_id": ((lambda v: v is None or (_integer(v) and v >= 0)),
                        "null or a lane id >= 0 (below lanes_count)"),
    "ego_speed": _num(0, 40),
    "ego_desired_speed": _num(1, 40),
    "speed_limit": _num(5, 40),
    "driver_styles": (_check_styles,
                      f"a dict of finite weights >= 0 (not all 0) over {list(STYLE_NAMES)}"),
    "cut_in_rate": _num(0, 1),
    "braking_rate": _num(0, 1),
    "sensor_range": _num(10, 500),
    "duration": _num(0, 3600, lo_open=True),
    "simulation_frequency": _num(1, 100, integer=True),
    "policy_frequency": _num(MIN_POLICY_FREQUENCY, 100),
    "collision_reward": _weight(),
    "high_speed_reward": _weight(),
    "lane_change_reward": _weight(),
    "right_lane_reward": _weight(),
    "offroad_reward": _weight(),
    "route_reward": _weight(),
    "route_failure_reward": _weight(),
    "route_progress_reward": _weight(),
    "reward_speed_range": _range(0, 100, "speed (m/s)"),
    "normalize_reward": _bool(),
    "offroad_terminal": _bool(),
    # Merge-v0 only
    "ramp_vehicles_count": _num(0, 20, integer=True),
    "merge_length": _num(40, 500),  # [m]
    # CutIn-v0 only
    "cut_in_gap": _range(0, 200, "bumper gap (m)"),
    "cut_in_hazard": _num(0, 100),  # [1/s]
    "cut_in_max_speed_deficit": _num(0, 40),  # [m/s]
    "cut_in_drift": _interval(0, 10, "drift duration (s)"),
    "cut_in_drift_speed": _interval(0, 2, "lateral speed (m/s)"),
    # route scenarios (Exit-v0, LaneDrop-v0, RampMerge-v0)
    "truck_rate": _num(0, 1),  # share of the right lanes' vehicles that are trucks
    "truck_length": _range(5, 30, "truck length (m)"),
    "truck_speed": _interval(1, 40, "truck desired speed (m/s)"),
    "assertive_rate": _num(0, 1),
    "incident_rate": _num(0, 1),  # probability per episode of a driver who stops
    "incident_distance": _interval(0, 1000, "distance (m)"),
    "exit_distance": _interval(50, 5000, "distance (m)"),
    "deceleration_length": _num(20, 1000),  # [m]
    "exit_rate": _num(0, 1),
    "closure_distance": _interval(50, 5000, "distance (m)"),
    "start_in_closing_lane": _num(0, 1),  # probability
    "ramp_distance": _interval(0, 5000, "distance (m)"),
    "yield_rate": _num(0, 1),
    # highway-env rendering keys
    "screen_width": _num(1, 4096, integer=True),
    "screen_height": _num(1, 4096, integer=True),
    "centering_position": (_pair(0, 1, lambda a, b: True),
                           "[x, y]: two finite fractions of the frame in [0, 1]"),
    "scaling": _num(0, 100, lo_open=True),
    "show_trajectories": _bool(),
    "render_agent": _bool(),
    "offscreen_rendering": ((lambda v: v is None or isinstance(v, bool)), "null, true or false"),
    "manual_control": _bool(),
    "real_time_rendering": _bool(),
    "neighbour_vehicles_connected_lanes": _bool(),
}


def validate(config: dict, allowed: dict) -> None:
    """Raise ValueError for unknown keys or bad values in ``config`` (checked against the
    scenario's default config ``allowed``)."""
    if not isinstance(config, dict):
        raise ValueError(f"config = {config!r} is invalid: expected a dict of config keys")
    unknown = sorted(map(str, set(config) - set(allowed)))
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown}; allowed keys: {sorted(allowed)}")
    for key, value in config.items():
        if key in VALIDATORS:
            ok, what = VALIDATORS[key]
            if not ok(value):
                raise ValueError(f"config[{key!r}] = {value!r} is invalid: expected {what}")
        elif key == "action":
            _validate_action(value)
        elif key == "observation":
            _validate_observation(value)
        elif key == "perception_noise":
            _validate_noise(value)
    _validate_cross(config, allowed)


def _validate_cross(config: dict, allowed: dict) -> None:
    """Checks between keys: the ego's lane exists; whole simulation ticks per policy step; a
    policy step no longer than the episode."""
    lanes = config.get("lanes_count", allowed.get("lanes_count"))
    lane_id = config.get("initial_lane_id")
    if lane_id is not None and lanes is not None and lane_id >= lanes:
        raise ValueError(f"config['initial_lane_id'] = {lane_id} is invalid: "
                         f"expected null or 0..{lanes - 1} (lanes_count = {lanes})")
    sim_f = config.get("simulation_frequency", allowed["simulation_frequency"])
    pol_f = config.get("policy_frequency", allowed["policy_frequency"])
    frames = sim_f / pol_f
    if abs(frames - round(frames)) > 1e-9 or round(frames) < 1:
        raise ValueError(
            f"config['simulation_frequency'] = {sim_f} must be a positive integer multiple of "
            f"config['policy_frequency'] = {pol_f} (e.g. 10 and 2)"
        )
    duration = config.get("duration", allowed["duration"])
    if 1.0 / pol_f > duration + 1e-9:
        raise ValueError(
            f"config['policy_frequency'] = {pol_f} Hz gives a policy step of {1.0 / pol_f:g} s, "
            f"longer than config['duration'] = {duration} s: expected policy_frequency >= "
            f"1 / duration"
        )


def _names(allowed: tuple[str, ...]) -> tuple[Callable, str]:
    """A non-empty list of names from ``allowed``."""
    return ((lambda v: isinstance(v, (list, tuple)) and 0 < len(v) <= 64
             and all(isinstance(f, str) and f in allowed for f in v)),
            f"a non-empty list from {list(allowed)}")


def _choice(*allowed) -> tuple[Callable, str]:
    return (lambda v: isinstance(v, str) and v in allowed), f"one of {list(allowed)}"


def _feature_ranges(allowed: tuple[str, ...]) -> tuple[Callable, str]:
    """A dict mapping features of ``allowed`` to ``[min, max]`` ranges, min < max."""
    pair = _pair(-1e6, 1e6, lambda a, b: a < b)
    return ((lambda v: v is None or (isinstance(v, dict) and all(
                isinstance(k, str) and k in allowed and pair(r) for k, r in v.items()))),
            f"null or a dict mapping features of {list(allowed)} to [min, max] with "
            "-1e6 <= min < max <= 1e6")


def _target_speeds() -> tuple[Callable, str]:
    return ((lambda v: v is None or (isinstance(v, (list, tuple)) and 2 <= len(v) <= 64 and all(
                _real(s) and 0 <= s <= 40 for s in v) and list(v) == sorted(v))),
            "an increasing list of 2 to 64 speeds in [0, 40] m/s")


def _grid_size() -> tuple[Callable, str]:
    pair = _pair(-1000, 1000, lambda a, b: a < b)
    return ((lambda v: isinstance(v, (list, tuple)) and len(v) == 2 and all(map(pair, v))),
            "[[min_x, max_x], [min_y, max_y]] in m, each min < max within [-1000, 1000]")


def _grid_step() -> tuple[Callable, str]:
    return ((lambda v: isinstance(v, (list, tuple)) and len(v) == 2
             and all(_real(x) and 0.1 <= x <= 1000 for x in v)),
            "[step_x, step_y]: two cell sizes in [0.1, 1000] m")


def _image_shape() -> tuple[Callable, str]:
    return ((lambda v: isinstance(v, (list, tuple)) and len(v) == 2
             and all(_integer(x) and 8 <= x <= 1024 for x in v)),
            "[width, height]: two integers in 8..1024 (pixels)")


def _weights() -> tuple[Callable, str]:
    return ((lambda v: isinstance(v, (list, tuple)) and len(v) == 3
             and all(_real(x) and 0 <= x <= 1 for x in v)),
            "3 RGB weights in [0, 1]")


def _optional(check: tuple[Callable, str]) -> tuple[Callable, str]:
    ok, what = check
    return (lambda v: v is None or ok(v)), f"null or {what}"


_ACCEL_RANGE = _range(-20.0, 20.0, "acceleration (m/s^2)")
_STEER_RANGE = _range(-MAX_STEER, MAX_STEER, "front-wheel angle (rad, the model's limit)")
_CONTINUOUS_OPTIONS = {"acceleration_range": _optional(_ACCEL_RANGE),
                       "steering_range": _optional(_STEER_RANGE), "longitudinal": _bool(),
                       "lateral": _bool(), "clip": _bool(),
                       "dynamical": ((lambda v: v is False),
                                     "false (the ego follows a kinematic bicycle model)"),
                       "speed_range": ((lambda v: v is None),
                                       "null (speeds are bounded by the model's 0..40 m/s)")}
# every action type's options (beyond "type"): name -> (check, what is allowed)
ACTION_OPTIONS: dict[str, dict[str, tuple[Callable, str]]] = {
    "semantic": {},
    "meta": {"target_speeds": _target_speeds()},
    "continuous": {},
    "DiscreteMetaAction": {"target_speeds": _optional(_target_speeds()),
                           "longitudinal": _bool(), "lateral": _bool()},
    "ContinuousAction": _CONTINUOUS_OPTIONS,
    "DiscreteAction": {**_CONTINUOUS_OPTIONS, "actions_per_axis": _num(2, 15, integer=True)},
}
ACTION_TYPES = tuple(ACTION_OPTIONS)
MULTI_AGENT_TYPES = ("MultiAgentAction", "MultiAgentObservation")

KINEMATICS_OPTIONS = {"vehicles_count": _num(1, 64, integer=True),
                      "features": _names(HIGHWAY_FEATURES),
                      "features_range": _feature_ranges(HIGHWAY_FEATURES), "absolute": _bool(),
                      "order": _choice("sorted", "shuffled"), "normalize": _bool(),
                      "clip": _bool(), "see_behind": _bool(), "observe_intentions": _bool(),
                      "include_obstacles": _bool()}
# every observation type's options (beyond "type")
OBSERVATION_OPTIONS: dict[str, dict[str, tuple[Callable, str]]] = {
    "kinematics": {"vehicles_count": _num(1, 64, integer=True),
                   "features": _names(KINEMATIC_FEATURES),
                   "x_range": _num(1.0, 1000.0),  # [m]
                   "speed_range": _num(1.0, 200.0),  # [m/s]
                   "route_range": _num(1.0, 10000.0)},  # [m]
    "Kinematics": KINEMATICS_OPTIONS,
    "OccupancyGrid": {"features": _names((*HIGHWAY_FEATURES, "on_road")),
                      "grid_size": _optional(_grid_size()),
                      "grid_step": _optional(_grid_step()),
                      "features_range": _feature_ranges(HIGHWAY_FEATURES),
                      "absolute": ((lambda v: v is False),
                                   "false (cells are relative to the ego)"),
                      "align_to_vehicle_axes": _bool(), "clip": _bool(), "as_image": _bool()},
    "TimeToCollision": {"horizon": _num(1, 60, integer=True)},
    "LidarObservation": {"cells": _num(1, 360, integer=True),
                         "maximum_range": _num(1, 1000), "normalize": _bool()},
    "GrayscaleObservation": {"observation_shape": _image_shape(),
                             "stack_size": _num(1, 16, integer=True), "weights": _weights(),
                             "scaling": _optional(_num(0, 100, lo_open=True)),
                             "centering_position": _optional(
                                 (_pair(0, 1, lambda a, b: True), "[x, y] fractions in [0, 1]"))},
}
OBSERVATION_TYPES = tuple(OBSERVATION_OPTIONS)
REQUIRED_OPTIONS = {"GrayscaleObservation": ("observation_shape", "stack_size", "weights")}


def _check_type(value, key: str, types: tuple[str, ...]) -> str:
    """The ``type`` of ``config[key]``; ``ValueError`` naming the allowed types otherwise."""
    kind = value.get("type") if isinstance(value, dict) else None
    if kind in MULTI_AGENT_TYPES:
        raise ValueError(f"config[{key!r}]['type'] = {kind!r} is not supported: these envs are "
                         f"single-agent (one ego); allowed types: {list(types)}")
    if not isinstance(kind, str) or kind not in types:
        raise ValueError(f"config[{key!r}] = {value!r} is invalid: "
                         f"expected {{'type': one of {list(types)}, ...}}")
    return kind


def _check_options(value: dict, key: str, options: dict[str, tuple[Callable, str]]) -> None:
    """Unknown, missing required and bad options of ``config[key]`` raise ``ValueError``."""
    kind = value["type"]
    extra = sorted(map(str, set(value) - {"type", *options}))
    if extra:
        raise ValueError(f"config[{key!r}] has unknown key(s) {extra} for type {kind!r}; "
                         f"allowed: {sorted({'type', *options})}")
    missing = [k for k in REQUIRED_OPTIONS.get(kind, ()) if k not in value]
    if missing:
        raise ValueError(f"config[{key!r}] of type {kind!r} needs the key(s) {missing}")
    for name, v in value.items():
        if name != "type" and not options[name][0](v):
            raise ValueError(f"config[{key!r}][{name!r}] = {v!r} is invalid for type "
                             f"{kind!r}: expected {options[name][1]}")


def _validate_action(value) -> None:
    kind = _check_type(value, "action", ACTION_TYPES)
    _check_options(value, "action", ACTION_OPTIONS[kind])
    if value.get("longitudinal", True) is False and value.get("lateral", True) is False:
        raise ValueError(f"config['action'] of type {kind!r}: 'longitudinal' and 'lateral' "
                         "are both false; at least one must be true")


def _validate_observation(value) -> None:
    kind = _check_type(value, "observation", OBSERVATION_TYPES)
    _check_options(value, "observation", OBSERVATION_OPTIONS[kind])


def _validate_noise(value) -> None:
    if not isinstance(value, dict) or set(value) - set(NOISE_KEYS):
        raise ValueError(f"config['perception_noise'] = {value!r} is invalid: expected a dict "
                         "with keys among 'position_std' [m], 'speed_std' [m/s], "
                         "'heading_std' [rad]")
    for k, v in value.items():
        unit, hi = NOISE_KEYS[k]
        if not _real(v) or not 0 <= v <= hi:
            raise ValueError(f"config['perception_noise'][{k!r}] = {v!r} is invalid: "
                             f"expected a finite number in [0, {hi:g}] ({unit})")
