"""The native vector env: world k behaves as the single env seeded seed + k, autoreset
follows gymnasium's next-step mode, bad input raises."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import epsilon_gym  # noqa: F401  (registers the ids)
from epsilon_gym.envs.vector import EpsilonVectorEnv
from epsilon_gym.envs.world import dataclass_arrays

IDS = [i for i in epsilon_gym.ENV_IDS]
ACTIONS = [{"type": "semantic"}, {"type": "meta"}, {"type": "continuous"},
           {"type": "DiscreteMetaAction"}, {"type": "ContinuousAction"},
           {"type": "DiscreteAction"}]


def _same(a, b, what):
    if isinstance(a, dict):
        assert set(a) == set(b), what
        for k in a:
            _same(a[k], b[k], f"{what}.{k}")
        return
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=what)


def _row(info: dict, k: int) -> dict:
    """World k's entries of a vector info dict (the masked keys dropped)."""
    return {key: (_row(v, k) if isinstance(v, dict) else v[k])
            for key, v in info.items() if not key.startswith("_")}


def _compare(env_id: str, config: dict, num_envs: int, steps: int, seed: int) -> int:
    """Step the vector env and num_envs single envs with the same actions; every output of
    world k must equal single env k's (across autoresets). Returns the number of resets."""
    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                       config=config)
    singles = [gym.make(env_id, config=config).unwrapped for _ in range(num_envs)]
    obs, info = vec.reset(seed=seed)
    for k, env in enumerate(singles):
        o, i = env.reset(seed=seed + k)
        _same(obs[k], o, f"{env_id} reset obs world {k}")
        row = _row(info, k)
        row.pop("action"), i.pop("action")
        _same(row, i, f"{env_id} reset info world {k}")
    space = vec.single_action_space
    space.seed(seed)
    resets, pending = 0, [False] * num_envs
    for t in range(steps):
        actions = np.stack([np.asarray(space.sample()) for _ in range(num_envs)])
        obs, rew, term, trunc, info = vec.step(actions)
        for k, env in enumerate(singles):
            if pending[k]:  # the vector world autoresets now: the single env resets
                o, i = env.reset()
                pending[k] = False
                resets += 1
                assert rew[k] == 0.0 and not term[k] and not trunc[k]
                _same(obs[k], o, f"{env_id} autoreset obs world {k} step {t}")
                continue
            o, r, te, tr, i = env.step(actions[k])
            what = f"{env_id} world {k} step {t}"
            _same(obs[k], o, what + " obs")
            assert (rew[k], term[k], trunc[k]) == (r, te, tr), what
            row = _row(info, k)
            row.pop("action"), i.pop("action")
            _same(row, i, what + " info")
            pending[k] = bool(te or tr)
    vec.close()
    return resets


@pytest.mark.parametrize("env_id", IDS)
def test_world_k_is_the_single_env_seeded_seed_plus_k(env_id):
    resets = _compare(env_id, {"duration": 4.0}, num_envs=3, steps=12, seed=5)
    assert resets >= 3  # every world timed out once and was reset


@pytest.mark.parametrize("action", ACTIONS, ids=[a["type"] for a in ACTIONS])
def test_every_action_type_batches(action):
    _compare("epsilon_gym/Highway-v0", {"duration": 3.0, "action": action}, num_envs=2,
             steps=7, seed=1)


@pytest.mark.parametrize("obs", ["Kinematics", "OccupancyGrid", "TimeToCollision"])
def test_highway_env_observations_batch(obs):
    config = {"duration": 3.0, "observation": {"type": obs},
              "action": {"type": "DiscreteMetaAction"}}
    _compare("epsilon_gym/Merge-v0", config, num_envs=2, steps=4, seed=2)


def test_spaces_shapes_and_info_masks():
    vec = gym.make_vec("epsilon_gym/CutIn-v0", num_envs=4,
                       vectorization_mode="vector_entry_point")
    assert isinstance(vec, EpsilonVectorEnv)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (4, 7, 7) and obs.dtype == np.float32
    assert vec.observation_space.shape == (4, 7, 7) and vec.action_space.shape == (4,)
    obs, rew, term, trunc, info = vec.step(vec.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (4,)
    assert info["_speed"].all() and info["rewards"]["_collision_reward"].all()
    assert info["distance_to_goal"].shape == (4,)


def test_autoreset_next_step():
    vec = gym.make_vec("epsilon_gym/Highway-v0", num_envs=2,
                       vectorization_mode="vector_entry_point", config={"duration": 1.0})
    vec.reset(seed=3)
    _, _, _, trunc, _ = vec.step(np.array([1, 1]))
    assert not trunc.any()
    _, _, _, trunc, _ = vec.step(np.array([1, 1]))
    assert trunc.all()
    obs, rew, term, trunc, info = vec.step(np.array([1, 1]))
    assert (rew == 0).all() and not term.any() and not trunc.any()
    assert (info["time"] == 0).all()  # the reset worlds


def test_reset_mask_resets_only_those_worlds():
    vec = gym.make_vec("epsilon_gym/Highway-v0", num_envs=3,
                       vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    vec.step(np.array([1, 1, 1]))
    _, info = vec.reset(options={"reset_mask": np.array([False, True, False])})
    assert info["_time"].tolist() == [False, True, False]
    assert vec.unwrapped.world.time.tolist() == [0.5, 0.0, 0.5]


@pytest.mark.parametrize("env_id", ["epsilon_gym/CutIn-v0", "epsilon_gym/Merge-v0",
                                    "epsilon_gym/LaneDrop-v0"])
def test_partial_reset_of_several_rows_spawns_the_single_env_worlds(env_id):
    """Rows reset together (padded, one lane frame for them) hold exactly the single env's
    world of that seed (padding slots inert); the other rows are untouched."""
    vec = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point").unwrapped
    vec.reset(seed=0)
    vec.step(vec.action_space.sample())
    before = copy.deepcopy(vec.world)
    mask = np.array([True, False, True, True])
    vec.reset(seed=[7, None, 9, 12], options={"reset_mask": mask})
    w = vec.world
    for k, seed in ((0, 7), (2, 9), (3, 12)):
        env = gym.make(env_id).unwrapped
        env.reset(seed=seed)
        single, m = env.world, env.world.traffic.n
        for name, arr in dataclass_arrays(single.traffic).items():
            _same(getattr(w.traffic, name)[k, :m], arr, f"{env_id} world {k} traffic.{name}")
        assert not w.traffic.active[k, m:].any()
        for name, arr in dataclass_arrays(single.frame).items():
            if isinstance(arr, np.ndarray):
                _same(getattr(w.frame, name)[k, :m], arr, f"{env_id} world {k} frame.{name}")
        _same(w.styles[k, :m], single.styles, f"{env_id} world {k} styles")
        _same(w.intentions[k, :m], single.intentions, f"{env_id} world {k} intentions")
        if single.scenario is not None:
            for name, arr in dataclass_arrays(single.scenario).items():
                _same(getattr(w.scenario, name)[k, :m], arr, f"{env_id} world {k} {name}")
        assert w.key[k] == single.key and w.time[k] == 0.0 and w.ticks[k] == 0
    for name, arr in dataclass_arrays(before.traffic).items():
        _same(getattr(w.traffic, name)[1], arr[1], f"{env_id} untouched world traffic.{name}")
    _same(w.frame.leader[1], before.frame.leader[1], f"{env_id} untouched world frame")


@pytest.mark.parametrize("env_id,obs", [("epsilon_gym/Exit-v0", "kinematics"),
                                        ("epsilon_gym/Merge-v0", "Kinematics"),
                                        ("epsilon_gym/Merge-v0", "OccupancyGrid"),
                                        ("epsilon_gym/Merge-v0", "TimeToCollision")])
def test_partial_reset_returns_the_reset_worlds_obs_and_info_and_keeps_the_others(env_id, obs):
    """A partial reset observes only the reset worlds: their rows are the single env's reset
    observation and info, the other rows the observation the last step returned."""
    config = {"observation": {"type": obs}, "action": {"type": "DiscreteMetaAction"}}
    vec = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point",
                       config=config)
    vec.reset(seed=0)
    stepped, *_ = vec.step(np.array([1, 1, 1, 1]))
    mask = np.array([True, False, True, False])
    obs_, info = vec.reset(seed=[7, None, 9, None], options={"reset_mask": mask})
    for k in (1, 3):
        _same(obs_[k], stepped[k], f"{env_id} {obs} untouched world {k}")
    assert not info["_time"][[1, 3]].any() and not info["rewards"]["_route_reward"][1]
    for k, seed in ((0, 7), (2, 9)):
        o, i = gym.make(env_id, config=config).reset(seed=seed)
        _same(obs_[k], o, f"{env_id} {obs} reset world {k} obs")
        row = _row(info, k)
        row.pop("action"), i.pop("action")
        _same(row, i, f"{env_id} {obs} reset world {k} info")


def test_bad_input_raises():
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("epsilon_gym/Highway-v0", num_envs=0,
                     vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="LidarObservation"):
        gym.make_vec("epsilon_gym/Highway-v0", num_envs=2,
                     vectorization_mode="vector_entry_point",
                     config={"observation": {"type": "LidarObservation"}})
    vec = gym.make_vec("epsilon_gym/Highway-v0", num_envs=2,
                       vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    with pytest.raises(ValueError):
        vec.step(np.array([1, 9]))
    with pytest.raises(ValueError, match="seed"):
        vec.reset(seed=[1, 2, 3])
