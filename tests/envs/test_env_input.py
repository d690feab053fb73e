"""Bad env input (config values, actions, stepping after the end) raises clear errors."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import epsilon_gym

ENV_IDS = list(epsilon_gym.ENV_IDS)
NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("key, value", [
    ("collision_reward", NAN), ("high_speed_reward", INF), ("offroad_reward", -INF),
    ("lane_change_reward", 1e300), ("reward_speed_range", [NAN, 30.0]),
    ("reward_speed_range", [20.0, INF]), ("duration", NAN), ("ego_speed", NAN),
    ("vehicles_density", INF), ("driver_styles", {"timid": INF}),
])
def test_nan_and_inf_config_values_raise(key, value):
    with pytest.raises(ValueError, match=key):
        gym.make("epsilon_gym/Highway-v0", config={key: value})


@pytest.mark.parametrize("noise", [{"position_std": NAN}, {"speed_std": INF}, {"heading_std": 1e9}])
def test_nan_and_inf_perception_noise_raise(noise):
    with pytest.raises(ValueError, match=next(iter(noise))):
        gym.make("epsilon_gym/Highway-v0", config={"perception_noise": noise})


@pytest.mark.parametrize("key", ["x_range", "speed_range"])
@pytest.mark.parametrize("value", [NAN, INF, 0.0, 1e12])
def test_bad_observation_ranges_raise(key, value):
    obs = {"type": "kinematics", key: value}
    with pytest.raises(ValueError, match=key):
        gym.make("epsilon_gym/Highway-v0", config={"observation": obs})


@pytest.mark.parametrize("key, value", [
    ("vehicles_count", INF), ("vehicles_count", NAN), ("vehicles_count", 40.0),
    ("lanes_count", 3.0), ("simulation_frequency", INF), ("initial_lane_id", 1.0),
    ("ramp_vehicles_count", NAN),
])
def test_integer_keys_reject_floats_nan_and_inf(key, value):
    env_id = "epsilon_gym/Merge-v0" if key == "ramp_vehicles_count" else "epsilon_gym/Highway-v0"
    with pytest.raises(ValueError, match=key):
        gym.make(env_id, config={key: value})


def test_policy_step_is_bounded_by_the_duration():
    with pytest.raises(ValueError, match="policy_frequency"):
        gym.make("epsilon_gym/Highway-v0", config={"policy_frequency": 0.001})
    with pytest.raises(ValueError, match="policy_frequency"):
        gym.make("epsilon_gym/Highway-v0", config={"policy_frequency": 0.2, "duration": 4})
    env = gym.make("epsilon_gym/Highway-v0", config={"policy_frequency": 0.25, "duration": 4})
    env.reset(seed=0)
    _, _, _, truncated, info = env.step(4)
    assert truncated and info["time"] == pytest.approx(4.0)


@pytest.mark.parametrize("key, value", [
    ("scaling", 0), ("scaling", NAN), ("screen_width", -1), ("screen_width", 600.5),
    ("screen_height", 10**9), ("centering_position", []), ("centering_position", [0.3, INF]),
    ("show_trajectories", "yes"), ("offscreen_rendering", 1), ("real_time_rendering", None),
    ("render_agent", 0), ("manual_control", "no"), ("neighbour_vehicles_connected_lanes", 1),
])
def test_bad_rendering_keys_raise(key, value):
    with pytest.raises(ValueError, match=key):
        gym.make("epsilon_gym/Highway-v0", config={key: value}, render_mode="rgb_array")


@pytest.mark.parametrize("action", [3.7, None, "3", np.array([3]), np.float32(2.0), True, 9, -1,
                                    np.array(3.0)])
def test_discrete_actions_outside_the_space_raise(action):
    env = gym.make("epsilon_gym/Highway-v0", config={"duration": 4})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"Discrete\(9\)"):
        env.step(action)
    obs, *_ = env.step(4)  # the env is still usable after the rejected action
    assert np.all(np.isfinite(obs))


@pytest.mark.parametrize("action", [np.array([1.5, 0.0]), np.array([0.0, -1.01]), [0.1],
                                    np.zeros((1, 2)), np.array([NAN, 0.0]), "ab", None,
                                    [0.1, [0.2]], np.array([True, False])])
def test_continuous_actions_outside_the_box_raise(action):
    env = gym.make("epsilon_gym/Highway-v0", config={"duration": 4,
                                                     "action": {"type": "continuous"}})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"Box\(-1.0, 1.0"):
        env.step(action)


def test_sb3_and_numpy_actions_are_accepted():
    env = gym.make("epsilon_gym/Highway-v0", config={"duration": 4})
    env.reset(seed=0)
    for action in (4, np.int64(4), np.array(4), np.array(4, dtype=np.int32)):
        env.step(action)
    env = gym.make("epsilon_gym/Highway-v0", config={"duration": 4,
                                                     "action": {"type": "continuous"}})
    for action in (np.array([1.0, -1.0], dtype=np.float32), np.array([0.2, 0.0]), [0.0, 0.0]):
        env.reset(seed=0)
        env.step(action)


def test_step_after_the_end_raises_until_reset():
    env = gym.make("epsilon_gym/Highway-v0", config={"duration": 1})
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(4)
        done = terminated or truncated
    with pytest.raises(ResetNeeded, match="reset"):
        env.step(4)
    env.reset(seed=1)
    env.step(4)


@pytest.mark.parametrize("config", [
    {"vehicles_count": 200, "lanes_count": 2},
    {"vehicles_count": 40, "vehicles_density": 0.01},
])
def test_vehicles_count_that_cannot_fit_raises_for_every_seed(config):
    with pytest.raises(ValueError, match="vehicles_count.*at most"):
        gym.make("epsilon_gym/Highway-v0", config=config)


def test_vehicles_count_that_fits_is_honoured_on_every_seed():
    """Near the capacity some lanes draw more than their share; every vehicle still spawns."""
    config = {"vehicles_count": 160, "lanes_count": 4, "duration": 1}
    env = gym.make("epsilon_gym/Highway-v0", config=config)
    for seed in range(20):
        env.reset(seed=seed)
        tr = env.unwrapped.traffic
        assert tr.n == 161 and np.all(tr.x > 10.0)


# ---- property test: any config either runs or raises a ValueError naming its key ---------
ANY = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=3),
                st.lists(st.floats(-100, 100), max_size=3))
FRACTION = st.floats(0.0, 1.0)
VALID = {
    "lanes_count": st.integers(2, 5),
    "vehicles_count": st.integers(0, 40),
    "vehicles_density": st.floats(0.5, 3.0),
    "behind_fraction": st.floats(0.0, 0.9),
    "ego_speed": st.floats(0.0, 40.0),
    "speed_limit": st.floats(5.0, 40.0),
    "driver_styles": st.fixed_dictionaries({"timid": FRACTION, "normal": st.floats(0.1, 1.0)}),
    "duration": st.floats(1.0, 3.0),
    "simulation_frequency": st.sampled_from([5, 10, 20]),
    "policy_frequency": st.sampled_from([1, 5]),
    "collision_reward": st.floats(-1e6, 1e6),
    "high_speed_reward": st.floats(-1e6, 1e6),
    "reward_speed_range": st.tuples(st.floats(0, 20), st.floats(21, 100)).map(list),
    "perception_noise": st.fixed_dictionaries({"position_std": st.floats(0, 50)}),
    "observation": st.fixed_dictionaries({"type": st.just("kinematics"),
                                          "x_range": st.floats(1, 1000),
                                          "vehicles_count": st.integers(1, 10)}),
    "action": st.sampled_from([{"type": "semantic"}, {"type": "meta"},
                               {"type": "continuous"}]),
    "scaling": st.floats(0.5, 20.0),
    "screen_width": st.integers(50, 400),
    "centering_position": st.tuples(FRACTION, FRACTION).map(list),
    "show_trajectories": st.booleans(),
    "offscreen_rendering": st.sampled_from([None, True]),
}


def _value(key: str) -> st.SearchStrategy:
    """A valid value of ``key`` three times in four, else anything."""
    return st.integers(0, 3).flatmap(lambda i: ANY if i == 0 else VALID[key])


CONFIGS = st.dictionaries(st.sampled_from(sorted(VALID)), st.none(), max_size=4).flatmap(
    lambda keys: st.fixed_dictionaries({k: _value(k) for k in keys}))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(env_id=st.sampled_from(ENV_IDS), config=CONFIGS, seed=st.integers(0, 2**31 - 1))
def test_any_config_runs_or_raises_a_value_error_naming_its_key(env_id, config, seed):
    try:
        env = gym.make(env_id, config={"duration": 2, **config}, render_mode="rgb_array")
    except ValueError as e:
        assert any(repr(k) in str(e) or k in str(e) for k in config), str(e)
        return
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    assert np.all(np.isfinite(obs))
    for _ in range(3):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if terminated or truncated:
            break
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3
    env.close()
