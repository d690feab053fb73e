"""Env configuration: defaults in highway-env's style and validation with clear errors.

Config keys follow highway-env's names wherever it has one (``lanes_count``, ``vehicles_count``,
``vehicles_density``, ``duration``, ``simulation_frequency``, ``policy_frequency``, ``action``,
``observation``, ``collision_reward``, ...). Unknown keys and bad values raise ``ValueError``
naming the key and what is allowed.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable

from ..traffic.drivers import STYLE_NAMES

ACTION_TYPES = ("semantic", "meta", "continuous")
OBSERVATION_TYPES = ("kinematics",)
KINEMATIC_FEATURES = ("presence", "x", "y", "vx", "vy", "cos_h", "sin_h", "heading")

# highway-env rendering / bookkeeping keys that AbstractEnv reads; accepted as they are.
RENDER_DEFAULTS = {
    "screen_width": 600,
    "screen_height": 150,
    "centering_position": [0.3, 0.5],
    "scaling": 5.5,
    "show_trajectories": False,
    "render_agent": True,
    "offscreen_rendering": None,
    "manual_control": False,
    "real_time_rendering": False,
    "neighbour_vehicles_connected_lanes": False,
}


def default_config() -> dict:
    """The defaults shared by every scenario (scenarios override some)."""
    return {
        "observation": {"type": "kinematics", "vehicles_count": 7,
                        "features": ["presence", "x", "y", "vx", "vy", "cos_h", "sin_h"],
                        "x_range": 100.0, "speed_range": 40.0},
        "action": {"type": "semantic"},
        "lanes_count": 4,
        "vehicles_count": 40,
        "vehicles_density": 1.0,
        "behind_fraction": 0.35,
        "initial_lane_id": None,
        "ego_speed": 25.0,
        "ego_desired_speed": 30.0,
        "speed_limit": 30.0,
        "driver_styles": {"timid": 0.25, "normal": 0.5, "aggressive": 0.25},
        "cut_in_rate": 0.0,
        "braking_rate": 0.0,
        "perception_noise": {"position_std": 0.0, "speed_std": 0.0, "heading_std": 0.0},
        "sensor_range": 150.0,
        "duration": 30.0,
        "simulation_frequency": 10,
        "policy_frequency": 2,
        "collision_reward": -1.0,
        "high_speed_reward": 0.4,
        "lane_change_reward": -0.05,
        "right_lane_reward": 0.0,
        "offroad_reward": -1.0,
        "reward_speed_range": [20.0, 30.0],
        "normalize_reward": True,
        "offroad_terminal": True,
        **RENDER_DEFAULTS,
    }


def _num(lo=None, hi=None, integer=False, lo_open=False) -> tuple[Callable, str]:
    def ok(v):
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            return False
        if integer and int(v) != v:
            return False
        if lo is not None and (v < lo or (lo_open and v == lo)):
            return False
        return hi is None or v <= hi
    kind = "an integer" if integer else "a number"
    lo_s = "" if lo is None else (f" > {lo}" if lo_open else f" >= {lo}")
    hi_s = "" if hi is None else f" <= {hi}"
    return ok, f"{kind}{lo_s}{hi_s}".replace(f"{lo_s}{hi_s}", f"{lo_s}{' and' if lo_s and hi_s else ''}{hi_s}")


def _bool():
    return (lambda v: isinstance(v, bool)), "true or false"


def _check_styles(v) -> bool:
    return (isinstance(v, dict) and v and set(v) <= set(STYLE_NAMES)
            and all(isinstance(w, numbers.Real) and w >= 0 for w in v.values()) and sum(v.values()) > 0)


def _pair(ordered: Callable[[float, float], bool]) -> Callable:
    """Check for a ``[low, high]`` pair of numbers with ``ordered(low, high)``."""
    return lambda v: (isinstance(v, (list, tuple)) and len(v) == 2
                      and all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in v)
                      and ordered(v[0], v[1]))


_check_range = _pair(lambda lo, hi: lo < hi)
_check_interval = _pair(lambda lo, hi: 0 <= lo <= hi)


VALIDATORS: dict[str, tuple[Callable, str]] = {
    "lanes_count": _num(2, 8, integer=True),
    "vehicles_count": _num(0, 200, integer=True),
    "vehicles_density": _num(0, 5, lo_open=True),
    "behind_fraction": _num(0, 0.9),
    "initial_lane_id": ((lambda v: v is None or (isinstance(v, int) and not isinstance(v, bool) and v >= 0)),
                        "null or a lane id >= 0 (below lanes_count)"),
    "ego_speed": _num(0, 40),
    "ego_desired_speed": _num(1, 40),
    "speed_limit": _num(5, 40),
    "driver_styles": (_check_styles, f"a dict of non-negative weights over {list(STYLE_NAMES)}"),
    "cut_in_rate": _num(0, 1),
    "braking_rate": _num(0, 1),
    "sensor_range": _num(10, 500),
    "duration": _num(0, 3600, lo_open=True),
    "simulation_frequency": _num(1, 100, integer=True),
    "policy_frequency": _num(0, 100, integer=False, lo_open=True),
    "collision_reward": _num(),
    "high_speed_reward": _num(),
    "lane_change_reward": _num(),
    "right_lane_reward": _num(),
    "offroad_reward": _num(),
    "reward_speed_range": (_check_range, "[low, high] with low < high (m/s)"),
    "normalize_reward": _bool(),
    "offroad_terminal": _bool(),
    "ramp_vehicles_count": _num(0, 20, integer=True),  # Merge-v0 only
    "merge_length": _num(40, 500),  # Merge-v0 only [m]
    "cut_in_gap": (_check_range, "[low, high] bumper gap with low < high (m)"),  # CutIn-v0 only
    "cut_in_hazard": _num(0, 100),  # CutIn-v0 only [1/s]
    "cut_in_max_speed_deficit": _num(0, 40),  # CutIn-v0 only [m/s]
    "cut_in_drift": (_check_interval, "[low, high] drift duration with 0 <= low <= high (s)"),  # CutIn-v0 only
    "cut_in_drift_speed": (_check_interval, "[low, high] lateral speed with 0 <= low <= high (m/s)"),  # CutIn-v0 only
}


def validate(config: dict, allowed: dict) -> None:
    """Raise ValueError for unknown keys or bad values in ``config`` (checked against the
    scenario's default config ``allowed``)."""
    unknown = sorted(set(config) - set(allowed))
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
    lanes = config.get("lanes_count", allowed.get("lanes_count"))
    lane_id = config.get("initial_lane_id")
    if lane_id is not None and lanes is not None and lane_id >= lanes:
        raise ValueError(f"config['initial_lane_id'] = {lane_id} is invalid: expected null or 0..{lanes - 1}")
    sim_f = config.get("simulation_frequency", allowed["simulation_frequency"])
    pol_f = config.get("policy_frequency", allowed["policy_frequency"])
    frames = sim_f / pol_f
    if abs(frames - round(frames)) > 1e-9 or round(frames) < 1:
        raise ValueError(
            f"config['simulation_frequency'] = {sim_f} must be a positive integer multiple of "
            f"config['policy_frequency'] = {pol_f} (e.g. 10 and 2)"
        )


def _validate_action(value) -> None:
    if not isinstance(value, dict) or value.get("type") not in ACTION_TYPES:
        raise ValueError(f"config['action'] = {value!r} is invalid: expected {{'type': one of {list(ACTION_TYPES)}}}")
    allowed = {"semantic": {"type"}, "meta": {"type", "target_speeds"}, "continuous": {"type"}}[value["type"]]
    extra = sorted(set(value) - allowed)
    if extra:
        raise ValueError(f"config['action'] has unknown key(s) {extra} for type {value['type']!r}; allowed: {sorted(allowed)}")
    speeds = value.get("target_speeds")
    if speeds is not None and not (isinstance(speeds, (list, tuple)) and len(speeds) >= 2
                                   and all(isinstance(s, numbers.Real) and 0 <= s <= 40 for s in speeds)
                                   and list(speeds) == sorted(speeds)):
        raise ValueError(f"config['action']['target_speeds'] = {speeds!r} is invalid: expected an increasing list of >= 2 speeds in [0, 40] m/s")


def _validate_observation(value) -> None:
    if not isinstance(value, dict) or value.get("type") not in OBSERVATION_TYPES:
        raise ValueError(f"config['observation'] = {value!r} is invalid: expected {{'type': one of {list(OBSERVATION_TYPES)}, ...}}")
    allowed = {"type", "vehicles_count", "features", "x_range", "speed_range"}
    extra = sorted(set(value) - allowed)
    if extra:
        raise ValueError(f"config['observation'] has unknown key(s) {extra}; allowed: {sorted(allowed)}")
    n = value.get("vehicles_count", 7)
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 64:
        raise ValueError(f"config['observation']['vehicles_count'] = {n!r} is invalid: expected an integer in 1..64")
    feats = value.get("features", ["presence"])
    if not isinstance(feats, (list, tuple)) or not feats or any(f not in KINEMATIC_FEATURES for f in feats):
        raise ValueError(f"config['observation']['features'] = {feats!r} is invalid: expected a non-empty list from {list(KINEMATIC_FEATURES)}")
    for key in ("x_range", "speed_range"):
        v = value.get(key, 1.0)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or v <= 0:
            raise ValueError(f"config['observation'][{key!r}] = {v!r} is invalid: expected a number > 0")


def _validate_noise(value) -> None:
    if not isinstance(value, dict) or set(value) - {"position_std", "speed_std", "heading_std"}:
        raise ValueError(f"config['perception_noise'] = {value!r} is invalid: expected a dict with keys among "
                         "'position_std' [m], 'speed_std' [m/s], 'heading_std' [rad]")
    for k, v in value.items():
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or v < 0:
            raise ValueError(f"config['perception_noise'][{k!r}] = {v!r} is invalid: expected a number >= 0")
