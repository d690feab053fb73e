"""Action and observation types on a batch of worlds: 8 different worlds stacked (padded with
inactive slots to one vehicle count) give exactly what each world gives alone, and bad batched
actions raise a ValueError naming the world."""

from __future__ import annotations

from dataclasses import dataclass, fields

import gymnasium as gym
import numpy as np
import pytest

import epsilon_gym  # noqa: F401  (registers the env ids)
from epsilon_gym.envs.actions import make_action_type
from epsilon_gym.envs.observations import make_observation_type
from epsilon_gym.envs.world import pad_vehicles
from epsilon_gym.traffic.neighbours import LaneFrame, lane_frame
from epsilon_gym.traffic.road import RoadGeometry
from epsilon_gym.traffic.state import Traffic

WORLDS = 8
ACTIONS = [
    {"type": "semantic"}, {"type": "meta"}, {"type": "continuous"},
    {"type": "DiscreteMetaAction"},
    {"type": "DiscreteMetaAction", "lateral": False, "target_speeds": [10, 20, 30]},
    {"type": "DiscreteMetaAction", "longitudinal": False},
    {"type": "ContinuousAction"},
    {"type": "ContinuousAction", "lateral": False, "acceleration_range": [-2, 4]},
    {"type": "ContinuousAction", "clip": False, "steering_range": [-0.1, 0.3]},
    {"type": "DiscreteAction"},
    {"type": "DiscreteAction", "longitudinal": False, "actions_per_axis": 5},
]
ALL_FEATURES = ["presence", "x", "y", "vx", "vy", "heading", "cos_h", "sin_h", "cos_d", "sin_d",
                "long_off", "lat_off", "ang_off"]
OBSERVATIONS = [
    {"type": "kinematics"},
    {"type": "kinematics", "vehicles_count": 50, "x_range": 60.0,
     "features": ["presence", "x", "y", "vx", "vy", "cos_h", "sin_h", "heading"]},
    {"type": "Kinematics"},
    {"type": "Kinematics", "features": ALL_FEATURES, "vehicles_count": 8, "see_behind": True},
    {"type": "Kinematics", "absolute": True, "normalize": False, "vehicles_count": 50},
    {"type": "Kinematics", "clip": False, "features_range": {"x": [-50, 50], "vy": [-1, 1]}},
]
GRIDS = [
    {"type": "OccupancyGrid"},
    {"type": "OccupancyGrid", "as_image": True, "align_to_vehicle_axes": True,
     "grid_size": [[-40, 40], [-12, 12]], "grid_step": [4, 3]},
    {"type": "OccupancyGrid", "grid_step": [2, 2], "clip": False,
     "features": ["presence", "x", "vx", "on_road", "heading", "lat_off"],
     "features_range": {"x": [-30, 30], "vx": [-20, 20]}},
]
ENV_IDS = ["epsilon_gym/Highway-v0", "epsilon_gym/Merge-v0"]


@dataclass
class BatchOwner:
    """What the vector env shows its action and observation types, for a stack of worlds."""

    traffic: Traffic
    _frame: LaneFrame
    geometry: RoadGeometry
    reference_speed: np.ndarray
    road_width: float
    road_center_y: float
    np_random: np.random.Generator
    PERCEPTION_DISTANCE: float
    config: dict
    main_lanes_count: int
    action_type: object = None

    @property
    def ego_lane(self) -> np.ndarray:
        return self._frame.nearest[..., 0]

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.traffic.x.shape[:-1]


def worlds(env_id: str, action: dict | None = None, observation: dict | None = None,
           steps: int = 0) -> list:
    """8 unwrapped envs of ``env_id`` with different seeds and vehicle counts, each stepped
    up to ``steps`` times with seeded random actions."""
    out = []
    for b in range(WORLDS):
        config = {"duration": 10, "vehicles_count": 12 + 4 * b}
        config.update({k: v for k, v in (("action", action), ("observation", observation)) if v})
        env = gym.make(env_id, config=config)
        env.reset(seed=b)
        env.action_space.seed(b)
        for _ in range(steps):
            *_, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                break
        out.append(env.unwrapped)
    return out


def stack(envs: list) -> BatchOwner:
    """The worlds of ``envs`` as one batch, padded with inactive vehicles to one count."""
    n = max(u.traffic.n for u in envs)
    arrays = {}
    for f in fields(Traffic):
        fill = False if f.name == "active" else 0
        arrays[f.name] = np.stack([pad_vehicles(np.broadcast_to(getattr(u.traffic, f.name),
                                                                (u.traffic.n,)), n, fill)
                                   for u in envs])
    traffic = Traffic(**arrays)
    first = envs[0]
    return BatchOwner(traffic=traffic, _frame=lane_frame(first.geometry, traffic),
                      geometry=first.geometry,
                      reference_speed=np.array([u.reference_speed for u in envs]),
                      road_width=first.road_width, road_center_y=first.road_center_y,
                      np_random=np.random.default_rng(0),
                      PERCEPTION_DISTANCE=first.PERCEPTION_DISTANCE, config=first.config,
                      main_lanes_count=first.main_lanes_count)


def assert_world_is_row(u, batch: Traffic, b: int) -> None:
    n = u.traffic.n
    for f in fields(Traffic):
        alone = np.broadcast_to(getattr(u.traffic, f.name), (n,))
        assert np.array_equal(getattr(batch, f.name)[b, :n], alone, equal_nan=True), f.name


def batch_actions(space: gym.spaces.Space, rng: np.random.Generator) -> np.ndarray:
    if isinstance(space, gym.spaces.Discrete):
        return rng.integers(0, space.n, size=WORLDS)
    return rng.uniform(-1.0, 1.0, size=(WORLDS,) + space.shape).astype(np.float32)


@pytest.mark.parametrize("config", ACTIONS, ids=lambda c: "-".join(map(str, c.values())))
def test_actions_on_a_batch_are_each_world_alone(config):
    envs = worlds("epsilon_gym/Highway-v0", action=config, steps=2)
    owner = stack(envs)
    batched = make_action_type(owner, config)
    rng = np.random.default_rng(1)
    for round_ in range(3):
        actions = batch_actions(envs[0].action_space, rng)
        if round_ == 2:  # worlds 1 and 4 reset: their per-world state is forgotten
            mask = np.isin(np.arange(WORLDS), [1, 4])
            batched.reset_worlds(mask)
            for b in np.flatnonzero(mask):
                envs[b].action_type.reset_worlds(np.array(True))
        batched.act_batch(actions)
        batched.tick()
        for b, u in enumerate(envs):
            u.action_type.act(actions[b])
            u.action_type.tick()
            assert_world_is_row(u, owner.traffic, b)
            if hasattr(batched, "target_speed"):
                assert np.array_equal(batched.target_speed[b], u.action_type.target_speed)
                assert np.array_equal(batched.current_target_speed()[b],
                                      u.action_type.current_target_speed())


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("config", OBSERVATIONS + GRIDS,
                         ids=lambda c: "-".join(map(str, c.values())))
def test_observations_of_a_batch_are_each_world_alone(env_id, config):
    envs = worlds(env_id, observation=config, steps=3)
    owner = stack(envs)
    obs = make_observation_type(owner, config).observe()
    assert obs.shape == (WORLDS,) + envs[0].observation_space.shape
    assert obs.dtype == envs[0].observation_space.dtype
    for b, u in enumerate(envs):
        assert np.array_equal(obs[b], u.observation_type.observe())


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("action", [{"type": "DiscreteMetaAction"}, {"type": "continuous"}],
                         ids=lambda c: c["type"])
def test_time_to_collision_of_a_batch_is_each_world_alone(env_id, action):
    config = {"type": "TimeToCollision", "horizon": 6}
    envs = worlds(env_id, action=action, observation=config, steps=3)
    owner = stack(envs)
    owner.action_type = make_action_type(owner, action)
    if action["type"] == "DiscreteMetaAction":  # each world's own target speed (some unset)
        envs[2].action_type.reset_worlds(np.array(True))
        owner.action_type.target_speed = np.array([u.action_type.target_speed for u in envs])
    obs = make_observation_type(owner, config).observe()
    assert obs.shape == (WORLDS,) + envs[0].observation_space.shape
    assert (obs == 0.5).any()  # some vehicle is reached within the horizon
    for b, u in enumerate(envs):
        assert np.array_equal(obs[b], u.observation_type.observe())


def test_kinematics_default_ranges_without_a_highway_env_road():
    """The vector env has no highway-env road: the ranges come from the lane geometry and
    match those of the road, on the main road and on a merge's ramp."""
    for env_id in ENV_IDS:
        u = worlds(env_id, observation={"type": "Kinematics"})[0]
        owner = stack([u])
        assert (make_observation_type(owner, {"type": "Kinematics"}).default_ranges()
                == u.observation_type.default_ranges())
    u = worlds("epsilon_gym/Merge-v0", observation={"type": "Kinematics"})[0]
    ramp = u.main_lanes_count
    tr = u.traffic
    tr.y[0] = u.geometry.lanes[ramp].points[0, 1]
    tr.x[0] = u.geometry.lanes[ramp].points[0, 0] + 10.0
    u._frame = lane_frame(u.geometry, tr)
    assert int(u._frame.nearest[0]) == ramp
    owner = stack([u])
    assert (make_observation_type(owner, {"type": "Kinematics"}).side_lanes_count()
            == u.observation_type.side_lanes_count() == 1)


def test_shuffled_kinematics_permutes_each_world_own_rows():
    config = {"type": "Kinematics", "order": "shuffled", "vehicles_count": 10}
    envs = worlds("epsilon_gym/Highway-v0", observation=config, steps=1)
    obs = make_observation_type(stack(envs), config).observe()
    for b, u in enumerate(envs):
        alone = u.observation_type.observe()
        assert np.array_equal(obs[b, 0], alone[0])
        assert sorted(map(tuple, obs[b, 1:])) == sorted(map(tuple, alone[1:]))


@pytest.mark.parametrize("config, actions, match", [
    ({"type": "semantic"}, np.array([0, 1, 9, 2, 0, 0, 0, 0]), r"world 2 .*0\.\.8.*got 9"),
    ({"type": "meta"}, np.array([0, 1, 2, 3, 4, -1, 0, 0]), r"world 5 .*0\.\.4"),
    ({"type": "semantic"}, np.zeros(7, dtype=int), r"shape \(8,\).*shape \(7,\)"),
    ({"type": "semantic"}, np.zeros(8), r"integer array.*dtype float64"),
    ({"type": "DiscreteAction"}, np.zeros((8, 1), dtype=int), r"shape \(8,\)"),
    ({"type": "continuous"}, np.zeros(8), r"shape \(8, 2\)"),
    ({"type": "continuous"}, np.array([[0.0, 0.0]] * 3 + [[0.0, 1.5]] + [[0.0, 0.0]] * 4),
     r"world 3 .*\[-1, 1\]"),
    ({"type": "ContinuousAction"}, np.array([[0.0, 0.0]] * 6 + [[np.nan, 0.0]] * 2),
     r"world 6 .*finite"),
    ({"type": "ContinuousAction", "clip": False}, np.full((8, 2), 2.0), r"world 0 .*\[-1, 1\]"),
    ({"type": "ContinuousAction", "lateral": False}, np.zeros((8, 2)), r"shape \(8, 1\)"),
    ({"type": "DiscreteMetaAction"}, [0] * 8 + [1], r"shape \(8,\)"),
    ({"type": "meta"}, "IDLE", r"integer array of shape \(8,\).*'IDLE'"),
])
def test_bad_batched_actions_name_the_world(config, actions, match):
    envs = worlds("epsilon_gym/Highway-v0", action=config)
    owner = stack(envs)
    before = owner.traffic.copy()
    at = make_action_type(owner, config)
    with pytest.raises(ValueError, match=match):
        at.act_batch(actions)
    for f in fields(Traffic):  # nothing was applied
        assert np.array_equal(getattr(owner.traffic, f.name), getattr(before, f.name),
                              equal_nan=True)


def test_clipped_batched_continuous_actions():
    config = {"type": "ContinuousAction"}
    owner = stack(worlds("epsilon_gym/Highway-v0", action=config))
    at = make_action_type(owner, config)
    actions = np.tile([[3.0, -7.0]], (WORLDS, 1))
    actions[5] = [0.5, -0.2]
    at.act_batch(actions)
    accel, steer = owner.traffic.accel_cmd[:, 0], owner.traffic.steer_cmd[:, 0]
    assert np.allclose(accel, [5.0] * 5 + [2.5] + [5.0] * 2)
    assert np.allclose(steer, [-np.pi / 4] * 5 + [-0.2 * np.pi / 4] + [-np.pi / 4] * 2)
