"""Action types under highway-env's names: DiscreteMetaAction, ContinuousAction, DiscreteAction
(spaces, options, the commands they give the ego) next to the project's meta and continuous."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import epsilon_gym

ENV = "epsilon_gym/Highway-v0"
assert ENV in epsilon_gym.ENV_IDS  # importing the package registers the envs


def make(action: dict, **config):
    env = gym.make(ENV, config={"action": action, "duration": 3, **config})
    env.reset(seed=0)
    return env, env.unwrapped


def commands(u, action) -> tuple[float, float]:
    u.action_type.act(action)
    return float(u.traffic.accel_cmd[0]), float(u.traffic.steer_cmd[0])


@pytest.mark.parametrize("action, space", [
    ({"type": "DiscreteMetaAction"}, gym.spaces.Discrete(5)),
    ({"type": "DiscreteMetaAction", "lateral": False}, gym.spaces.Discrete(3)),
    ({"type": "DiscreteMetaAction", "longitudinal": False}, gym.spaces.Discrete(3)),
    ({"type": "ContinuousAction"}, gym.spaces.Box(-1.0, 1.0, (2,), np.float32)),
    ({"type": "ContinuousAction", "lateral": False}, gym.spaces.Box(-1.0, 1.0, (1,), np.float32)),
    ({"type": "DiscreteAction"}, gym.spaces.Discrete(9)),
    ({"type": "DiscreteAction", "longitudinal": False, "actions_per_axis": 5},
     gym.spaces.Discrete(5)),
])
def test_builds_steps_with_its_space(action, space):
    env, _ = make(action)
    assert env.action_space == space
    env.action_space.seed(0)
    for _ in range(2):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break


@pytest.mark.parametrize("action", ["DiscreteMetaAction", "ContinuousAction", "DiscreteAction"])
def test_env_checkers_pass(action):
    env, u = make({"type": action}, duration=2)
    gym_check_env(u, skip_render_check=True)
    sb3_check_env(make({"type": action}, duration=2)[0], warn=False)


def _episode(action: dict, actions) -> list[np.ndarray]:
    env, _ = make(action)
    obs, _ = env.reset(seed=3)
    out = [obs]
    for a in actions:
        obs, *_ = env.step(a)
        out.append(obs)
    return out


def test_discrete_meta_action_is_meta():
    actions = [3, 0, 1, 4, 2, 1]
    for a, b in zip(_episode({"type": "DiscreteMetaAction"}, actions),
                    _episode({"type": "meta"}, actions), strict=True):
        np.testing.assert_array_equal(a, b)


def test_discrete_meta_action_options():
    _, u = make({"type": "DiscreteMetaAction", "lateral": False, "target_speeds": [10, 20, 30]})
    lane = int(u.traffic.target_lane[0])
    # highway-env's speed index of 25 m/s on [10, 20, 30] rounds 1.5 to 2: FASTER gives 30,
    # SLOWER 20 (the project's meta takes the nearest, ties the lower: 30 and 10)
    u.action_type.act(2)  # FASTER
    assert u.action_type.target_speed == 30.0
    u.action_type.act(0)  # SLOWER
    assert u.action_type.target_speed == 20.0
    assert int(u.traffic.target_lane[0]) == lane
    _, u = make({"type": "DiscreteMetaAction", "longitudinal": False})
    lane = u.ego_lane
    u.action_type.act(2)  # LANE_RIGHT
    assert int(u.traffic.target_lane[0]) == u.geometry.right_ids[lane] or \
        u.geometry.right_ids[lane] < 0


def test_continuous_action_maps_onto_its_ranges():
    _, u = make({"type": "ContinuousAction"})
    accel, steer = commands(u, np.array([0.5, -0.2]))
    assert accel == pytest.approx(2.5) and steer == pytest.approx(-0.2 * np.pi / 4)
    _, u = make({"type": "ContinuousAction", "acceleration_range": [-2, 4],
                 "steering_range": [-0.1, 0.3]})
    assert commands(u, [0.0, 0.0]) == pytest.approx((1.0, 0.1))
    assert commands(u, [1.0, -1.0]) == pytest.approx((4.0, -0.1))
    _, u = make({"type": "ContinuousAction", "lateral": False})
    assert commands(u, [-1.0]) == pytest.approx((-5.0, 0.0))
    _, u = make({"type": "ContinuousAction", "longitudinal": False})
    assert commands(u, [1.0]) == pytest.approx((0.0, np.pi / 4))


def test_continuous_action_clips_unless_told_not_to():
    env, u = make({"type": "ContinuousAction"})
    assert commands(u, [3.0, -7.0]) == pytest.approx((5.0, -np.pi / 4))
    env.step(np.array([3.0, 0.0]))
    env, u = make({"type": "ContinuousAction", "clip": False})
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        env.step(np.array([1.5, 0.0]))
    with pytest.raises(ValueError, match="finite"):
        make({"type": "ContinuousAction"})[0].step(np.array([np.nan, 0.0]))


def test_continuous_action_follows_continuous():
    actions = [np.array([0.4, 0.02]), np.array([-0.3, -0.01]), np.array([0.0, 0.0])]
    for a, b in zip(_episode({"type": "ContinuousAction"}, actions),
                    _episode({"type": "continuous"}, actions), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_discrete_action_grid():
    _, u = make({"type": "DiscreteAction"})
    assert commands(u, 0) == pytest.approx((-5.0, -np.pi / 4))
    assert commands(u, 4) == pytest.approx((0.0, 0.0))
    assert commands(u, 5) == pytest.approx((0.0, np.pi / 4))  # last axis fastest
    assert commands(u, 8) == pytest.approx((5.0, np.pi / 4))
    env, u = make({"type": "DiscreteAction", "lateral": False, "actions_per_axis": 5})
    assert commands(u, 3) == pytest.approx((2.5, 0.0))
    with pytest.raises(ValueError, match="0..4"):
        env.step(5)


@pytest.mark.parametrize("action, match", [
    ({"type": "DiscreteMeta"}, "one of .*'DiscreteMetaAction'.*'ContinuousAction'"),
    ({"type": "MultiAgentAction"}, "single-agent"),
    ({"type": "DiscreteMetaAction", "lateral": False, "longitudinal": False}, "at least one"),
    ({"type": "DiscreteMetaAction", "target_speeds": [30, 20]}, "target_speeds"),
    ({"type": "ContinuousAction", "speed_range": [0, 20]}, "speed_range"),
    ({"type": "ContinuousAction", "dynamical": True}, "dynamical.*kinematic"),
    ({"type": "ContinuousAction", "steering_range": [-1.0, 1.0]}, "steering_range.*limit"),
    ({"type": "ContinuousAction", "acceleration_range": [3, -3]}, "acceleration_range"),
    ({"type": "ContinuousAction", "actions_per_axis": 3}, "actions_per_axis.*allowed"),
    ({"type": "DiscreteAction", "actions_per_axis": 1}, "actions_per_axis"),
    ({"type": "meta", "lateral": False}, "lateral.*allowed"),
])
def test_bad_action_configs_raise(action, match):
    with pytest.raises(ValueError, match=match):
        gym.make(ENV, config={"action": action})


def test_meta_target_speed_is_unset_until_the_first_action_and_after_reset_worlds():
    env, u = make({"type": "meta"})
    at = u.action_type
    assert at.target_speed.shape == () and np.isnan(at.target_speed)
    assert at.current_target_speed() == u.traffic.speed[0]
    env.step(3)  # FASTER
    assert at.target_speed == 30.0 and at.current_target_speed() == 30.0
    assert 3 not in u.get_available_actions()  # already at the highest target speed
    at.reset_worlds(np.array(False))
    assert at.target_speed == 30.0
    at.reset_worlds(np.array(True))
    assert np.isnan(at.target_speed)
    env.reset(seed=1)
    assert np.isnan(u.action_type.target_speed)
