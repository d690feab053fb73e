"""Observation types under highway-env's names: spaces, documented values on a hand-made scene,
and the same numbers as highway-env's own observation classes reading the env's mirrors."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from highway_env.envs.common import observation as hobs
from highway_env.vehicle.controller import MDPVehicle
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from epsilon_gym.traffic.neighbours import lane_frame

ENV = "epsilon_gym/Highway-v0"
GRAY = {"type": "GrayscaleObservation", "observation_shape": [64, 32], "stack_size": 3,
        "weights": [0.2989, 0.5870, 0.1140]}
ALL_FEATURES = ["presence", "x", "y", "vx", "vy", "heading", "cos_h", "sin_h", "cos_d", "sin_d",
                "long_off", "lat_off", "ang_off"]
CONFIGS = [
    {"type": "Kinematics"},
    {"type": "Kinematics", "features": ALL_FEATURES, "vehicles_count": 8, "see_behind": True},
    {"type": "Kinematics", "absolute": True, "normalize": False, "order": "shuffled"},
    {"type": "OccupancyGrid"},
    {"type": "OccupancyGrid", "as_image": True, "align_to_vehicle_axes": True,
     "grid_size": [[-40, 40], [-12, 12]], "grid_step": [4, 3]},
    {"type": "TimeToCollision", "horizon": 5},
    {"type": "LidarObservation"},
    {"type": "LidarObservation", "cells": 32, "maximum_range": 80, "normalize": False},
    GRAY,
]
SHAPES = [(5, 5), (8, 13), (5, 5), (4, 11, 11), (4, 20, 8), (3, 3, 10), (16, 2), (32, 2),
          (3, 64, 32)]
REFERENCE = {"Kinematics": hobs.KinematicObservation,
             "OccupancyGrid": hobs.OccupancyGridObservation,
             "LidarObservation": hobs.LidarObservation}
EGO_X = 600.0  # [m]


def make(observation: dict, **config):
    env = gym.make(ENV, config={"observation": observation, "duration": 3, **config})
    env.reset(seed=0)
    return env, env.unwrapped


def place(u, cars) -> np.ndarray:
    """Keep the ego and ``cars`` [(dx, lane, speed)]: the ego at x = 600 m in lane 1 at 25 m/s,
    each car dx [m] ahead of it, heading along the road; every other vehicle inactive. Returns
    the observation of the scene."""
    tr = u.traffic
    lane_y = [float(ln.points[0, 1]) for ln in u.geometry.lanes]
    tr.active[:] = False
    for i, (dx, lane, speed) in enumerate([(0.0, 1, 25.0), *cars]):
        tr.active[i] = True
        tr.x[i], tr.y[i], tr.heading[i], tr.speed[i] = EGO_X + dx, lane_y[lane], 0.0, speed
        tr.length[i], tr.width[i] = 5.0, 2.0
    tr.crashed[:] = False
    u._frame = lane_frame(u.geometry, tr)
    return u.observation_type.observe()


@pytest.mark.parametrize("config, shape", list(zip(CONFIGS, SHAPES, strict=True)))
def test_builds_steps_and_stays_in_its_space(config, shape):
    env, _ = make(config)
    obs, _ = env.reset(seed=1)
    assert obs.shape == shape and env.observation_space.shape == shape
    assert obs.dtype == env.observation_space.dtype
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("config", [CONFIGS[0], CONFIGS[3], CONFIGS[5], CONFIGS[6], GRAY],
                         ids=lambda c: c["type"])
def test_env_checkers_pass(config):
    env, u = make(config, duration=2)
    gym_check_env(u, skip_render_check=True)
    sb3_check_env(make(config, duration=2)[0], warn=False)


def test_kinematics_rows_on_a_hand_made_scene():
    _, u = make({"type": "Kinematics"})
    obs = place(u, [(20.0, 1, 20.0), (-30.0, 2, 30.0)])
    # ego: absolute x (clipped), y and vx over highway-env's default ranges
    assert obs[0] == pytest.approx([1.0, 1.0, -1 + (4 + 16) / 16, 25 / 80, 0.0])
    # the car 20 m ahead, relative; the one behind is not seen (see_behind false)
    assert obs[1] == pytest.approx([1.0, 20 / 200, 0.0, -5 / 80, 0.0])
    assert not obs[2:].any()
    _, u = make({"type": "Kinematics", "see_behind": True, "absolute": True, "normalize": False})
    obs = place(u, [(20.0, 1, 20.0), (-30.0, 2, 30.0)])
    assert obs[1] == pytest.approx([1.0, EGO_X + 20, 4.0, 20.0, 0.0])
    assert obs[2] == pytest.approx([1.0, EGO_X - 30, 8.0, 30.0, 0.0])  # nearest first


@pytest.mark.parametrize("config, speeds", [
    ({"type": "kinematics"}, [21.0, 22.0, 23.0, 24.0]),
    ({"type": "Kinematics"}, [21.0, 23.0, 24.0]),  # car 2, 30 m behind, is not seen
], ids=["kinematics", "Kinematics"])
def test_kinematics_lists_vehicles_at_equal_distance_by_index(config, speeds):
    # cars 1 and 2 are exactly as far from the ego, and cars 3 and 4: the lower index first
    _, u = make({**config, "vehicles_count": 5, "features": ["presence", "x", "vx"]})
    obs = place(u, [(30.0, 1, 21.0), (-30.0, 1, 22.0), (40.0, 2, 23.0), (40.0, 0, 24.0)])
    scale = 40.0 if config["type"] == "kinematics" else 80.0  # speed_range / vx range
    assert obs[1:1 + len(speeds), 2] == pytest.approx([(v - 25.0) / scale for v in speeds])
    assert not obs[1 + len(speeds):].any()


def test_kinematics_ranges_clip_and_shuffle():
    _, u = make({"type": "Kinematics", "features": ["x", "vx"], "clip": False,
                 "features_range": {"x": [-10, 10]}})
    obs = place(u, [(20.0, 1, 20.0)])
    assert obs[1] == pytest.approx([2.0, -5.0])  # x mapped unclipped; vx raw (not in the range)
    _, u = make({"type": "Kinematics", "order": "shuffled", "vehicles_count": 6})
    obs = place(u, [(10.0, 1, 20.0), (20.0, 2, 20.0), (30.0, 0, 20.0)])
    _, v = make({"type": "Kinematics", "vehicles_count": 6})
    ref = place(v, [(10.0, 1, 20.0), (20.0, 2, 20.0), (30.0, 0, 20.0)])
    assert (obs[0] == ref[0]).all()
    assert sorted(map(tuple, obs[1:])) == sorted(map(tuple, ref[1:]))


def test_occupancy_grid_cells_on_a_hand_made_scene():
    _, u = make({"type": "OccupancyGrid"})
    obs = place(u, [(20.0, 1, 20.0), (-15.0, 2, 30.0)])
    presence, vx, _, on_road = obs
    # cell (i, j) covers x in [-27.5 + 5 i, -27.5 + 5 (i + 1)), y likewise (y grows right)
    assert set(zip(*np.nonzero(presence), strict=True)) == {(5, 5), (9, 5), (2, 6)}
    assert vx[9, 5] == pytest.approx(-5 / 80) and vx[2, 6] == pytest.approx(5 / 80)
    assert vx[5, 5] == 0.0
    assert (on_road[:, [4, 5, 6, 7]] == 1).all() and not on_road[:, [0, 1, 2, 3, 8, 9, 10]].any()


def test_time_to_collision_on_a_hand_made_scene():
    _, u = make({"type": "TimeToCollision"})
    obs = place(u, [(20.0, 1, 20.0), (-15.0, 2, 30.0)])
    assert obs.shape == (3, 3, 20)  # speeds 20, 25, 30 m/s; lanes 0, 1, 2; 0.5 s steps
    hits = {tuple(int(k) for k in idx): float(obs[tuple(idx)]) for idx in np.argwhere(obs)}
    # at 25 m/s the car ahead (20 m, 20 m/s) is reached in 4 s, its bumpers in 3 s and 5 s;
    # the car behind in lane 2 (15 m, 30 m/s) reaches the ego in 3 s (bumpers 2 s and 4 s)
    assert hits == {(1, 1, 8): 1.0, (1, 1, 6): 0.5, (1, 1, 10): 0.5,
                    (2, 1, 4): 1.0, (2, 1, 3): 0.5, (2, 1, 5): 0.5,
                    (1, 2, 6): 1.0, (1, 2, 4): 0.5, (1, 2, 8): 0.5,
                    (0, 2, 3): 1.0, (0, 2, 2): 0.5, (0, 2, 4): 0.5}


def test_lidar_on_a_hand_made_scene():
    _, u = make({"type": "LidarObservation"})
    obs = place(u, [(20.0, 1, 20.0), (-15.0, 2, 30.0)])
    assert obs[0] == pytest.approx([17.5 / 60, -5 / 60])  # the rear face, 20 - 2.5 m ahead
    behind = np.arctan2(4.0, -15.0)  # sector 7 of 16 (centred on 157.5 deg)
    assert obs[7, 0] < 15.6 / 60
    assert obs[7, 1] == pytest.approx(5 * np.cos(7 * np.pi / 8) / 60)
    assert abs(behind - 7 * np.pi / 8) < np.pi / 16
    empty = [k for k in range(16) if k not in (0, 7)]
    assert (obs[empty] == 1.0).all()


@pytest.mark.parametrize("config", [c for c in CONFIGS if c["type"] in REFERENCE]
                         + [{"type": "OccupancyGrid", "grid_step": [2, 2],
                             "features": ["presence", "x", "vx", "on_road"],
                             "features_range": {"x": [-30, 30], "vx": [-20, 20]}}],
                         ids=lambda c: c["type"])
@pytest.mark.parametrize("env_id", [ENV, "epsilon_gym/Merge-v0"])
def test_same_numbers_as_highway_env(env_id, config):
    env = gym.make(env_id, config={"observation": config, "duration": 3})
    u = env.unwrapped
    obs, _ = env.reset(seed=2)
    options = {k: v for k, v in config.items() if k != "type"}
    for _ in range(3):
        if config.get("order") != "shuffled":
            np.testing.assert_allclose(obs, REFERENCE[config["type"]](u, **options).observe(),
                                       atol=1e-6)
        obs, *_ = env.step(1)
    _, u = make(config)
    obs = place(u, [(20.0, 1, 20.0), (-15.0, 2, 30.0), (8.0, 0, 28.0)])
    if config.get("order") != "shuffled":
        np.testing.assert_allclose(obs, REFERENCE[config["type"]](u, **options).observe(),
                                   atol=1e-6)


@pytest.mark.parametrize("env_id", [ENV, "epsilon_gym/Merge-v0"])
def test_time_to_collision_same_numbers_as_highway_env(env_id):
    env = gym.make(env_id, config={"observation": {"type": "TimeToCollision"}, "duration": 3,
                                   "action": {"type": "DiscreteMetaAction"}})
    u = env.unwrapped
    obs, _ = env.reset(seed=2)
    for action in (3, 1, 4):
        # highway-env reads the target speeds of an MDPVehicle ego: give the mirror those
        speeds = u.action_type.target_speeds
        ego = u.vehicle
        ego.target_speeds, ego.route = speeds, None
        current = float(u.action_type.current_target_speed())  # the ego's speed until set
        ego.speed_index = MDPVehicle.speed_to_index(ego, current)
        ego.index_to_speed = lambda i, speeds=speeds: speeds[i]
        np.testing.assert_array_equal(obs, hobs.TimeToCollisionObservation(u).observe())
        obs, *_ = env.step(action)


def test_grayscale_stacks_rendered_frames():
    env, _ = make(GRAY)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.uint8 and obs[-1].any()
    first = obs[-1].copy()
    for _ in range(2):
        obs, *_ = env.step(3)
    assert (obs[-2] != 0).any() and not np.array_equal(obs[-1], first)


def test_kinematics_default_is_unchanged():
    env = gym.make(ENV)
    assert env.observation_space == gym.spaces.Box(-1.0, 1.0, (7, 7), np.float32)


@pytest.mark.parametrize("observation, match", [
    ({"type": "Kinematic"}, "one of .*'Kinematics'.*'OccupancyGrid'"),
    ({"type": "MultiAgentObservation"}, "single-agent"),
    ({"type": "KinematicsGoal"}, "LidarObservation"),
    ({"type": "Kinematics", "absolut": True}, r"absolut.*allowed.*'absolute'"),
    ({"type": "Kinematics", "order": "random"}, "order.*'sorted', 'shuffled'"),
    ({"type": "Kinematics", "features": ["speed"]}, "features"),
    ({"type": "Kinematics", "features_range": {"x": [5, -5]}}, "features_range"),
    ({"type": "OccupancyGrid", "absolute": True}, "absolute"),
    ({"type": "OccupancyGrid", "grid_step": [0, 5]}, "grid_step"),
    ({"type": "TimeToCollision", "horizon": 0}, "horizon"),
    ({"type": "LidarObservation", "cells": 2.5}, "cells"),
    ({"type": "GrayscaleObservation", "stack_size": 4}, "observation_shape"),
    ({**GRAY, "weights": [1, 2]}, "weights"),
])
def test_bad_observation_configs_raise(observation, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV, config={"observation": observation})
