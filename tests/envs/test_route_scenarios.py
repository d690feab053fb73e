"""The route scenarios Exit-v0, LaneDrop-v0 and RampMerge-v0: roads, routes, populations,
scenario rules, config errors, and that keep-accelerate fails their routes."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import epsilon_gym  # noqa: F401  (registers the ids)
from epsilon_gym.agents.episode import run_episode
from epsilon_gym.agents.scripted import keep_accelerate
from epsilon_gym.envs.route_scenarios import ExitEnv, RampMergeEnv
from epsilon_gym.traffic.frenet import to_cartesian

IDS = ("epsilon_gym/Exit-v0", "epsilon_gym/LaneDrop-v0", "epsilon_gym/RampMerge-v0")


def make(env_id: str, seed: int = 0, **config):
    env = gym.make(env_id, config=config or None)
    env.reset(seed=seed)
    return env, env.unwrapped


def test_exit_road_and_route():
    env, u = make("epsilon_gym/Exit-v0")
    g = u.geometry
    ramp = g.lanes[4]
    assert (g.lanes[3].right, ramp.left, ramp.right) == (4, 3, -1)
    assert np.all(np.diff(ramp.points[:, 0]) > 0)
    gore = 600.0 + 1200.0
    assert ramp.points[0, 0] == pytest.approx(gore - 250.0)
    assert ramp.points[-1, 1] > ramp.points[0, 1] + 20.0  # curves away to +y
    route = u.route()
    assert route.goal_lanes == (4,)
    assert (route.start_x, route.end_x) == (pytest.approx(gore - 250.0), pytest.approx(gore))
    assert u.perceive().route == route
    lanes = {lane for (_, _, lane) in u.road.network.lanes_dict()}
    assert len(lanes) >= 5  # main lanes plus the exit lane are drawn
    env.close()


def test_lane_drop_road_and_route():
    env, u = make("epsilon_gym/LaneDrop-v0")
    closing = u.geometry.lanes[3]
    closure = 600.0 + 900.0
    assert closing.ends and closing.points[-1, 0] == pytest.approx(closure)
    assert u.geometry.lanes[2].points[-1, 0] > closure + 1000.0
    route = u.route()
    assert route.goal_lanes == (0, 1, 2)
    assert route.start_x == route.end_x == pytest.approx(closure)
    tr = u.traffic
    assert not np.any((tr.lane[1:] == 3) & (tr.x[1:] > closure - 20.0))
    env.close()


def test_ramp_merge_route_starts_off_the_goal_lanes():
    env, u = make("epsilon_gym/RampMerge-v0")
    route = u.route()
    assert route.goal_lanes == (0, 1, 2)
    merge_end = RampMergeEnv.MERGE_X + u.config["merge_length"]
    assert (route.start_x, route.end_x) == (RampMergeEnv.MERGE_X, merge_end)
    assert u.ego_lane == 3 and u.ego_lane not in route.goal_lanes
    env.close()


@pytest.mark.parametrize("env_id, key, lanes", [
    ("epsilon_gym/Exit-v0", "exit_distance", (0, 1)),
    ("epsilon_gym/LaneDrop-v0", "closure_distance", (0, 1, 2, 3)),
    ("epsilon_gym/RampMerge-v0", "ramp_distance", (3,)),
])
def test_ego_start_distance_is_drawn_per_episode(env_id, key, lanes):
    env = gym.make(env_id)
    u = env.unwrapped
    starts = []
    for seed in range(6):
        env.reset(seed=seed)
        lo, hi = u.config[key]
        anchor = u._anchor_x(u.config)
        starts.append(float(u.traffic.x[0]))
        assert anchor - hi <= starts[-1] <= anchor - lo
        assert u.ego_lane in lanes
    assert np.ptp(starts) > 50.0
    env.close()


def test_lane_drop_start_lane_follows_the_config():
    for p, closing in ((1.0, True), (0.0, False)):
        env = gym.make("epsilon_gym/LaneDrop-v0", config={"start_in_closing_lane": p})
        for seed in range(4):
            env.reset(seed=seed)
            assert (env.unwrapped.ego_lane == 3) == closing
        env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_trucks_on_the_right_and_no_overlap(env_id):
    env, u = make(env_id, seed=1)
    tr = u.traffic
    lanes = u.main_lanes_count
    trucks = np.flatnonzero(tr.length > 6.0)
    assert trucks.size >= 2
    assert np.all(tr.length[trucks] >= 12.0) and np.all(tr.length[trucks] <= 18.0)
    assert np.all((tr.v0[trucks] >= 20.0) & (tr.v0[trucks] <= 24.0))
    right = 1 if env_id.endswith("RampMerge-v0") else 2
    assert np.all(tr.lane[trucks] >= lanes - right)
    for lane in np.unique(tr.lane):
        sel = np.flatnonzero(tr.lane == lane)
        sel = sel[np.argsort(tr.x[sel])]
        gaps = np.diff(tr.x[sel]) - 0.5 * (tr.length[sel][1:] + tr.length[sel][:-1])
        assert np.all(gaps > 0.0)
    env.close()


def test_dense_spawn_starts_without_crashes():
    env, u = make("epsilon_gym/Exit-v0", seed=6)
    for _ in range(16):  # 8 s
        env.step(1)
    assert not u.traffic.crashed.any()
    assert u.traffic.n > 60
    env.close()


def test_closing_lane_ends():
    env, u = make("epsilon_gym/LaneDrop-v0", seed=3, start_in_closing_lane=0.0)
    tr = u.traffic
    closure = u.geometry.lanes[3].points[-1, 0]
    on_closing = tr.lane == 3
    on_closing[0] = False
    for _ in range(60):  # 30 s
        env.step(1)
        frame = u.world.frame
        last = (frame.nearest == 3) & tr.active
        assert np.all(tr.x[last] + 0.5 * tr.length[last] <= closure + 1e-6)
        if env.unwrapped._episode_over:
            break
    moved = on_closing & (u.world.frame.nearest != 3)
    assert moved.sum() >= 3  # drivers of the closing lane merged left
    env.close()


@pytest.mark.parametrize("env_id, config", [
    ("epsilon_gym/Exit-v0", {}), ("epsilon_gym/LaneDrop-v0", {"start_in_closing_lane": 0.0})])
def test_cars_cut_in_ahead_of_the_ego(env_id, config):
    env, u = make(env_id, seed=2, cut_in_rate=1.0, **config)
    sc, tr = u.world.scenario, u.traffic
    assert not sc.pending[0] and not np.any(sc.pending & (tr.length > 6.0))
    assert sc.pending.sum() > 20
    for _ in range(40):  # 20 s
        env.step(1)
        if u._episode_over:
            break
    kinds = [e["type"] for e in u.events]
    assert "cut_in" in kinds or "cut_in_drift" in kinds
    env.close()


def test_no_cut_in_into_the_closing_lane():
    env, u = make("epsilon_gym/LaneDrop-v0", seed=2, cut_in_rate=1.0, start_in_closing_lane=1.0)
    pending = u.world.scenario.pending.copy()
    for _ in range(10):  # 5 s, the ego keeps the closing lane
        env.step(1)
        assert u.ego_lane == 3
    assert not any(e["type"].startswith("cut_in") for e in u.events)
    assert np.array_equal(u.world.scenario.pending, pending)  # held back, not dropped
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_crashed_drivers_leave_the_road(env_id):
    env, u = make(env_id, seed=1)
    world = u.world
    world.traffic.crashed[[4, 7]] = True
    u._scenario_tick(world, 0.1)
    assert not world.traffic.active[[4, 7]].any() and world.traffic.active[0]
    assert world.traffic.active.sum() == world.traffic.n - 2
    assert any(e["type"] == "cleared" for e in u.events)
    env.close()


INCIDENT_CASES = [("epsilon_gym/Exit-v0", 1, {}),
                  ("epsilon_gym/LaneDrop-v0", 0, {"initial_lane_id": 1}),
                  ("epsilon_gym/RampMerge-v0", 0, {})]


def _step_until_incident(env, u, steps: int) -> dict:
    for _ in range(steps):
        env.step(1)
        events = [e for e in u.events if e["type"] == "incident"]
        if events:
            return events[0]
    raise AssertionError("no incident")


@pytest.mark.parametrize("env_id, seed, config", INCIDENT_CASES)
def test_incident_stops_a_driver_ahead_of_the_ego(env_id, seed, config):
    env, u = make(env_id, seed=seed, incident_rate=1.0, incident_distance=[80.0, 200.0],
                  **config)
    sc, tr = u.world.scenario, u.traffic
    gap = sc.incident_gap[0]
    assert np.all(sc.incident_gap == gap) and 80.0 <= gap <= 200.0
    event = _step_until_incident(env, u, 200)
    i = event["vehicle"]
    assert gap <= event["gap"] <= gap + u.INCIDENT_WINDOW  # ahead of the ego, in range
    lane, x_lo, x_hi = u._incident_zone()
    assert tr.lane[i] == lane and x_lo <= tr.x[i]
    assert np.flatnonzero(sc.stopped).tolist() == [i]
    for _ in range(15):  # 4 m/s^2 from at most 40 m/s
        env.step(1)
    x_stop = tr.x[i]
    assert tr.speed[i] == 0.0 and tr.active[i] and not tr.mobil[i]
    for _ in range(10):
        _, _, term, trunc, _ = env.step(1)
        if term or trunc:
            break
    assert tr.speed[i] == 0.0 and tr.x[i] == x_stop and tr.lane[i] == lane
    assert sum(e["type"] == "incident" for e in u.events) == 1
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_no_incident_at_rate_zero(env_id):
    env, u = make(env_id, seed=1, incident_rate=0.0)
    assert np.all(np.isnan(u.world.scenario.incident_gap))
    for _ in range(40):
        env.step(1)
    assert not u.world.scenario.stopped.any()
    assert not any(e["type"] == "incident" for e in u.events)
    env.close()


def test_incident_in_the_vector_env_matches_the_single_env():
    config = {"incident_rate": 1.0}
    vec = gym.make_vec("epsilon_gym/RampMerge-v0", num_envs=2,
                       vectorization_mode="vector_entry_point", config=config)
    vec.reset(seed=0)
    env, u = make("epsilon_gym/RampMerge-v0", seed=0, **config)
    for _ in range(30):
        vec.step(np.ones(2, dtype=np.int64))
        env.step(1)
    stopped = vec.unwrapped.world.scenario.stopped
    n = u.traffic.n
    assert u.world.scenario.stopped.any()
    assert np.array_equal(stopped[0, :n], u.world.scenario.stopped)
    assert stopped.sum(axis=-1).max() <= 1
    vec.close()
    env.close()


def test_exit_ramp_end_deactivates():
    env, u = make("epsilon_gym/Exit-v0")
    world = u.world
    ramp = u.geometry.lanes[4]
    i = 5
    x, y, h = to_cartesian(ramp, ramp.length - 5.0, 0.0)
    world.traffic.x[i], world.traffic.y[i], world.traffic.heading[i] = x, y, h
    world.refresh_frame()
    u._scenario_tick(world, 0.1)
    assert not world.traffic.active[i]
    assert world.traffic.active.sum() == world.traffic.n - 1
    assert u.events[-1]["type"] == "exited"
    env.close()


def test_ramp_merge_non_yielders_close_the_gap():
    env, u = make("epsilon_gym/RampMerge-v0", seed=2)
    world, st = u.world, u.world.scenario
    tr = world.traffic
    # put the ego on the acceleration lane, 20 m into it
    x, y, h = to_cartesian(u.geometry.lanes[3], RampMergeEnv.MERGE_X + 20.0, 0.0)
    tr.x[0], tr.y[0], tr.heading[0] = x, y, h
    world.refresh_frame()
    u._scenario_tick(world, 0.1)
    right = world.frame.nearest == 2
    behind = right & (tr.x > float(x) - 40.0) & (tr.x < float(x)) & tr.active
    behind[0] = False
    stubborn, polite = behind & ~st.yielding, behind & st.yielding
    assert stubborn.any() or polite.any()
    assert np.all(tr.T[stubborn] == RampMergeEnv.CLOSE_T)
    assert np.all(tr.v0[stubborn] > st.v0[stubborn])
    assert np.all(tr.T[polite] == st.T[polite])
    assert np.all(tr.politeness[st.yielding] >= 0.5)
    assert np.all(tr.politeness[1:][~st.yielding[1:] & (tr.lane[1:] < 3)] == 0.0)
    scene = u.perceive()
    assert not any("yield" in name for name in vars(scene))
    env.close()


@pytest.mark.parametrize("env_id", ["epsilon_gym/Exit-v0", "epsilon_gym/RampMerge-v0"])
def test_keep_accelerate_fails_the_route(env_id):
    env = gym.make(env_id)
    for seed in range(3):
        ep = run_episode(env, keep_accelerate(), seed)
        assert ep.info["route_failed"] and not ep.info["route_completed"]
        assert ep.info["distance_to_goal"] >= 0.0
    env.close()


@pytest.mark.parametrize("env_id, config, key", [
    ("epsilon_gym/Exit-v0", {"exit_distance": [1200.0, 500.0]}, "exit_distance"),
    ("epsilon_gym/Exit-v0", {"exit_distance": [200.0, 400.0]}, "deceleration_length"),
    ("epsilon_gym/Exit-v0", {"exit_rate": 1.5}, "exit_rate"),
    ("epsilon_gym/Exit-v0", {"incident_rate": -0.5}, "incident_rate"),
    ("epsilon_gym/LaneDrop-v0", {"incident_rate": 1.5}, "incident_rate"),
    ("epsilon_gym/RampMerge-v0", {"incident_distance": [200.0, 80.0]}, "incident_distance"),
    ("epsilon_gym/Exit-v0", {"vehicles_count": 200, "behind_fraction": 0.9}, "vehicles_count"),
    ("epsilon_gym/LaneDrop-v0", {"closure_distance": [10.0, 900.0]}, "closure_distance"),
    ("epsilon_gym/LaneDrop-v0", {"start_in_closing_lane": -0.1}, "start_in_closing_lane"),
    ("epsilon_gym/LaneDrop-v0", {"truck_rate": "many"}, "truck_rate"),
    ("epsilon_gym/LaneDrop-v0", {"truck_length": [18.0, 12.0]}, "truck_length"),
    ("epsilon_gym/RampMerge-v0", {"yield_rate": 2}, "yield_rate"),
    ("epsilon_gym/RampMerge-v0", {"ramp_distance": [50.0, 300.0]}, "ramp_distance"),
    ("epsilon_gym/RampMerge-v0", {"initial_lane_id": 1}, "initial_lane_id"),
    ("epsilon_gym/RampMerge-v0", {"assertive_rate": float("nan")}, "assertive_rate"),
    ("epsilon_gym/RampMerge-v0", {"cut_in_rate": 0.3}, "cut_in_rate"),
    ("epsilon_gym/Exit-v0", {"observation": {"type": "kinematics", "route_range": 0}},
     "route_range"),
])
def test_bad_config_names_the_key(env_id, config, key):
    with pytest.raises(ValueError, match=key):
        gym.make(env_id, config=config)


def test_old_scenarios_reject_route_keys():
    with pytest.raises(ValueError, match="unknown config key"):
        gym.make("epsilon_gym/Highway-v0", config={"exit_distance": [500.0, 900.0]})


def test_exit_geometry_depends_on_the_config_only():
    a, b = ExitEnv(), ExitEnv()
    a.reset(seed=0)
    b.reset(seed=7)
    for la, lb in zip(a.geometry.lanes, b.geometry.lanes, strict=True):
        assert np.array_equal(la.points, lb.points)
    assert a.route() == b.route()


def test_no_lane_change_into_an_exit_lane_before_it_begins():
    import gymnasium as gym

    from epsilon_gym.traffic.ego_control import MAINTAIN, action_index
    from epsilon_gym.traffic.state import KEEP, RIGHT

    env = gym.make("epsilon_gym/Exit-v0", config={"initial_lane_id": 3}).unwrapped
    env.reset(seed=4)
    assert env.ego_lane == 3 and env.traffic.x[0] < env.exit_start_x
    right = action_index(RIGHT, MAINTAIN)
    assert right not in env.get_available_actions()
    assert action_index(KEEP, MAINTAIN) in env.get_available_actions()
    env.step(right)
    assert env.traffic.target_lane[0] == 3


def test_route_features_in_the_observation():
    """The route scenarios' default observation ends with the route features: the distance
    to the route's end over ``route_range`` and the signed lane changes to the goal (+ right)."""
    env, u = make("epsilon_gym/Exit-v0", initial_lane_id=1)
    obs, info = env.reset(seed=0)
    features = u.config["observation"]["features"]
    dist, changes = features.index("route_distance"), features.index("route_changes")
    assert obs[0, changes] == pytest.approx(3 / 4)  # lane 1 -> the exit lane 4
    assert obs[0, dist] == pytest.approx(info["distance_to_goal"] / 1000.0, abs=1e-6)
    assert set(np.round(obs[1:, changes] * 4).astype(int)) <= {0, 1, 2, 3, 4}
    env.close()
    env, u = make("epsilon_gym/LaneDrop-v0", start_in_closing_lane=1.0)
    obs, _ = env.reset(seed=0)
    assert obs[0, changes] == pytest.approx(-1 / 4)  # the closing lane: one change left
    env.close()


def test_lane_change_feature_holds_the_lateral_command_under_way():
    from epsilon_gym.traffic.ego_control import MAINTAIN, action_index
    from epsilon_gym.traffic.state import KEEP, LEFT

    features = ["presence", "x", "y", "lane_change"]
    env = gym.make("epsilon_gym/LaneDrop-v0", config={
        "start_in_closing_lane": 1.0,
        "observation": {"type": "kinematics", "features": features}})
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    assert obs[0, 3] == 0.0 and set(obs[:, 3]) <= {-1.0, 0.0, 1.0}
    lane = u.ego_lane
    obs, *_ = env.step(action_index(LEFT, MAINTAIN))
    assert u.traffic.target_lane[0] == u.geometry.left_ids[lane] >= 0
    assert u.ego_lane == lane and obs[0, 3] == -1.0  # under way, not done after 0.5 s
    obs, *_ = env.step(action_index(KEEP, MAINTAIN))
    assert obs[0, 3] == 0.0  # keep: the target is the nearest lane again
    env.close()


def test_accel_and_steer_features_are_the_last_applied_command():
    features = ["presence", "x", "accel", "steer"]
    env = gym.make("epsilon_gym/LaneDrop-v0", config={
        "action": {"type": "continuous"},
        "observation": {"type": "kinematics", "features": features}})
    obs, _ = env.reset(seed=0)
    assert np.all(obs[0, 2:] == 0.0)  # nothing applied yet
    obs, *_ = env.step(np.array([0.4, -0.1], dtype=np.float32))
    assert obs[0, 2:] == pytest.approx([0.4, -0.1], abs=1e-6)  # the normalised command
    tr = env.unwrapped.traffic
    others = obs[1:, 0] > 0
    assert others.any() and np.all(np.abs(obs[1:, 2:]) <= 1.0)
    applied = np.abs(obs[1:, 2][others, None] * 5.0 - np.clip(tr.accel, -5, 5)[None, 1:])
    assert np.all(applied.min(axis=1) < 1e-5)  # each row: some vehicle's acceleration / 5
    env.close()


def test_route_features_are_zero_without_a_route():
    features = ["presence", "x", "route_distance", "route_changes"]
    env = gym.make("epsilon_gym/Highway-v0",
                   config={"observation": {"type": "kinematics", "features": features}})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (7, 4) and np.all(obs[:, 2:] == 0.0)
    env.close()
