"""Route-aware planning: the route's lanes and urgency, EUDM's / MPDM's navigation cost, the
``idm`` goal bias and the EPSILON pipeline's lane-change commitment, on hand-made scenes and a
free highway with a route."""

import dataclasses

import numpy as np
import pytest

from epsilon_gym.agents import make_agent
from epsilon_gym.agents.base import with_agent_config
from epsilon_gym.agents.episode import run_episode
from epsilon_gym.agents.scripted import IdmAgent
from epsilon_gym.envs.scenarios import HighwayScenarioEnv
from epsilon_gym.planners.epsilon import EpsilonPipeline
from epsilon_gym.planners.eudm import EudmConfig, EudmPlanner
from epsilon_gym.planners.mpdm import MpdmPlanner
from epsilon_gym.planners.route import lane_change_open, settles_before_end, urgency
from epsilon_gym.testing import make_decision, make_scene
from epsilon_gym.traffic.ego_control import DECELERATE, split_action
from epsilon_gym.traffic.road import Lane, RoadGeometry, straight_highway
from epsilon_gym.traffic.route import route_lanes
from epsilon_gym.traffic.scene import Route
from epsilon_gym.traffic.state import KEEP, LEFT, RIGHT

EGO_S = 500.0  # ego arc length (= world x) of the hand-made scenes


def _route(goal_lanes, distance: float, length: float = 200.0) -> Route:
    """A route whose end is ``distance`` m ahead of the hand-made scenes' ego."""
    return Route(goal_lanes=tuple(goal_lanes), start_x=EGO_S + distance - length,
                 end_x=EGO_S + distance)


def _exit_road(lanes: int = 3, exit_from: float = 600.0, exit_to: float = 900.0) -> RoadGeometry:
    """``lanes`` main lanes and an exit lane (id ``lanes``) beside the right one from x =
    ``exit_from`` to ``exit_to`` [m]."""
    main = list(straight_highway(lanes).lanes)
    main[-1] = dataclasses.replace(main[-1], right=lanes)
    y = lanes * 4.0
    ramp = Lane(points=np.array([[exit_from, y], [exit_to, y]]), left=lanes - 1)
    return RoadGeometry(tuple(main) + (ramp,))


class SceneEnv:
    """The bit of an env the ``idm`` agent reads: ``perceive()`` and the action type."""

    def __init__(self, scene=None):
        self.scene = scene
        self.unwrapped = self
        self.config = {"action": {"type": "semantic"}}

    def perceive(self):
        return self.scene


# ---- the route's lanes, urgency and where lane changes are open ----------------------------
def test_route_lanes_count_changes_through_the_links():
    lanes = route_lanes(Route((3,), 0.0, 100.0), straight_highway(4))
    assert lanes.changes.tolist() == [3, 2, 1, 0]
    assert lanes.toward.tolist() == [RIGHT, RIGHT, RIGHT, KEEP]
    lanes = route_lanes(Route((0, 1), 0.0, 100.0), straight_highway(4))
    assert lanes.changes.tolist() == [0, 0, 1, 2] and lanes.toward.tolist()[2:] == [LEFT, LEFT]
    road = _exit_road()
    assert route_lanes(Route((3,), 600.0, 900.0), road).changes.tolist() == [3, 2, 1, 0]
    with pytest.raises(ValueError, match="goal_lanes"):
        route_lanes(Route((4,), 0.0, 100.0), straight_highway(4))
    with pytest.raises(ValueError, match="goal_lanes"):
        route_lanes(Route((), 0.0, 100.0), straight_highway(4))


def test_urgency_rises_as_the_distance_shrinks():
    u = urgency(np.array([2000.0, 600.0, 500.0, 300.0, 0.0]), 2, 150.0, 400.0, 3.0)
    assert u[0] == 0.0 and np.all(np.diff(u[1:]) > 0) and u[-1] <= 3.0
    assert urgency(300.0, 2, 150.0, 400.0, 3.0) == pytest.approx(1.0)
    assert urgency(10.0, 0, 150.0, 400.0, 3.0) == 0.0  # in a goal lane
    assert urgency(-1e4, 3, 150.0, 400.0, 3.0) == 3.0  # capped


def test_lane_change_open_where_the_lane_exists_and_is_beside():
    road = _exit_road()
    x = np.array([500.0, 650.0, 895.0])
    assert lane_change_open(road, np.full(3, 2), np.full(3, 3), x).tolist() == [False, True, True]
    assert lane_change_open(road, 2, 2, 0.0)  # no change
    ending = dataclasses.replace(road.lanes[3], ends=True)
    road2 = RoadGeometry(road.lanes[:3] + (ending,))
    assert not lane_change_open(road2, 2, 3, 895.0)  # into an ending lane at its end
    # a ramp still 10 m apart from the main road
    apart = Lane(points=np.array([[0.0, 18.5], [700.0, 18.5], [780.0, 12.0], [900.0, 12.0]]),
                 left=2, ends=True)
    road3 = RoadGeometry(straight_highway(3).lanes + (apart,))
    assert lane_change_open(road3, 3, 2, np.array([500.0, 800.0])).tolist() == [False, True]


def test_no_sideways_change_still_under_way_at_the_routes_end():
    lanes = route_lanes(Route((0, 1, 2), 600.0, 600.0), straight_highway(4))
    x = np.array([400.0, 500.0, 500.0, 590.0, 610.0])
    target = np.array([1, 1, 0, 3, 3])
    lane = np.array([0, 0, 1, 2, 2])
    # 25 m/s * 5 s: 400 m settles before 600 m; 500 m does not, unless it is toward the goal
    assert settles_before_end(lanes, lane, target, x, 25.0).tolist() == [True, False, False,
                                                                          False, True]
    assert settles_before_end(lanes, np.array([3]), np.array([2]), np.array([590.0]), 25.0)[0]


# ---- EUDM and MPDM ---------------------------------------------------------------------------
def test_all_goal_lanes_leave_the_decision_unchanged():
    # every lane is a goal: the route costs nothing, the decision equals the one without a route
    cars = [dict(lane=1, ds=35.0, speed=18.0), dict(lane=0, ds=-25.0, speed=27.0),
            dict(lane=2, ds=60.0, speed=24.0)]
    for planner in (EudmPlanner(), MpdmPlanner()):
        plain = planner.plan(make_scene(cars, time=0.3))
        planner.reset()
        routed = planner.plan(make_scene(cars, time=0.3, route=_route((0, 1, 2), 3000.0)))
        assert plain.costs == routed.costs and plain.action == routed.action
        np.testing.assert_array_equal(plain.ego.x, routed.ego.x)


@pytest.mark.parametrize("planner_cls", [EudmPlanner, MpdmPlanner])
def test_free_road_changes_toward_the_goal_one_lane_at_a_time(planner_cls):
    planner = planner_cls()
    for ego_lane in (0, 1, 2):
        planner.reset()
        scene = make_scene([], ego_lane=ego_lane, lanes=4, time=0.3,
                           route=_route((3,), 600.0))
        d = planner.plan(scene)
        assert max(d.ego.lane) == ego_lane + 1  # one lane toward the goal, never two
        assert all(lat in ("LK", "LCR") for lat, _ in d.sequence)
        assert "LCR" in [lat for lat, _ in d.sequence[:2]]  # at once or at the next layer


def test_route_cost_grows_as_the_goal_approaches_and_is_zero_in_the_goal_lane():
    planner = EudmPlanner()
    keep = []
    for dist in (3000.0, 500.0, 300.0, 150.0):
        planner.reset()
        d = planner.plan(make_scene([], ego_lane=1, time=0.3, route=_route((2,), dist)))
        keep.append(d.costs["KKKKK/A"])
    assert np.all(np.diff(keep) > 0)
    planner.reset()
    in_goal = planner.plan(make_scene([], ego_lane=2, time=0.3, route=_route((2,), 250.0)))
    plain = EudmPlanner().plan(make_scene([], ego_lane=2, time=0.3))
    assert in_goal.costs["KKKKK/A"] == pytest.approx(plain.costs["KKKKK/A"])
    assert in_goal.target_lane == 2  # never leaves the goal lane near its end


def test_passing_the_end_off_the_goal_lanes_is_prohibitive():
    planner = EudmPlanner()
    d = planner.plan(make_scene([], ego_lane=1, time=0.3, route=_route((2,), 70.0, 50.0)))
    miss = planner.config.cost.route_miss
    assert d.costs["KKKKK/A"] > miss  # passes x = end_x in lane 1
    assert d.costs["KRRRR/A"] < miss and d.target_lane in (1, 2)
    assert "LCR" in [lat for lat, _ in d.sequence[:2]]


def _route_costs(planner, speed: float) -> tuple[dict, dict]:
    planner.reset()
    planner.plan(make_scene([], ego_lane=1, ego_speed=speed, time=0.3, route=_route((2,), 90.0)))
    ev, _ = planner.last_choice
    return dict(zip(ev.names, ev.costs.route)), dict(zip(ev.names, ev.rollout.ego_lane[-1]))


def test_heading_for_the_goal_lane_counts_only_while_moving():
    # the ego stopped beside its goal lane: a change it never makes (it stays stopped) pays the
    # route term in every layer; one it makes pays only until it is under way
    route, lanes = _route_costs(EudmPlanner(), 0.0)
    assert route["KRRRR/D"] > route["KRRRR/A"] > 0.0
    assert lanes["KRRRR/D"] == 1 and lanes["KRRRR/A"] == 2
    target_only = EudmPlanner(EudmConfig().replace(cost={"route_progress_speed": 0.0}))
    route0, _ = _route_costs(target_only, 0.0)
    assert route0["KRRRR/D"] == pytest.approx(route0["KRRRR/A"])
    # moving, heading for the goal lane counts as being in it
    assert _route_costs(EudmPlanner(), 15.0)[0] == pytest.approx(_route_costs(target_only, 15.0)[0])


def _min_clearance(d, agent: int) -> float:
    """Smallest centre distance [m] between the ego and agent ``agent`` over the decision."""
    return float(np.min(np.hypot(d.ego.x - d.agents.x[:, agent], d.ego.y - d.agents.y[:, agent])))


@pytest.mark.parametrize("planner_cls", [EudmPlanner, MpdmPlanner])
def test_traffic_in_the_goal_lane_waits_for_a_gap(planner_cls):
    # a long truck alongside in the goal lane, the route urgent: no lane change into it now
    truck = dict(lane=2, ds=0.0, speed=25.0, length=16.0, id=5)
    scene = make_scene([truck], ego_lane=1, ego_speed=25.0, time=0.3,
                       route=_route((2,), 350.0))
    d = planner_cls().plan(scene)
    lat, _ = split_action(d.action)
    assert lat == KEEP and d.fallback is None
    assert _min_clearance(d, 0) >= 3.9  # the chosen rollout keeps clear of the truck
    # the truck well ahead: the gap is there, change now (MPDM) or at the next layer (EUDM)
    scene = make_scene([dict(truck, ds=45.0)], ego_lane=1, ego_speed=25.0, time=0.3,
                       route=_route((2,), 350.0))
    d = planner_cls().plan(scene)
    assert "LCR" in [la for la, _ in d.sequence[:2]] and d.fallback is None


def test_eudm_does_not_change_into_an_exit_lane_before_it_begins():
    road = _exit_road(exit_from=650.0)
    route = Route((3,), 650.0, 900.0)
    planner = EudmPlanner()
    d = planner.plan(make_scene([], ego_lane=2, ego_s=500.0, road=road, time=0.3, route=route))
    # the exit lane begins 150 m ahead (6 s at 25 m/s): no sequence changes into it in 5 s
    assert not any("R" in name.split("/")[0] for name in d.costs)
    planner.reset()
    d = planner.plan(make_scene([], ego_lane=2, ego_s=660.0, road=road, time=0.3, route=route))
    assert any(lat == "LCR" for lat, _ in d.sequence[:2])


def test_route_weights_come_from_the_config():
    c = EudmConfig.from_dict({"cost": {"route_lane": 0.0, "route_base": 0.0}})
    assert c.cost.route_lane == 0.0 and c.cost.route_miss == EudmConfig().cost.route_miss
    with pytest.raises(ValueError, match="route_nope"):
        EudmConfig.from_dict({"cost": {"route_nope": 1.0}})
    # without the lane terms, a far goal does not change lanes on a free road
    d = EudmPlanner(c).plan(make_scene([], ego_lane=1, time=0.3, route=_route((2,), 3000.0)))
    assert d.target_lane == 1 and all(lat == "LK" for lat, _ in d.sequence)


# ---- the idm baseline ------------------------------------------------------------------------
def _idm_action(scene, agent=None):
    agent = agent or IdmAgent()
    agent.reset(SceneEnv(scene))
    return split_action(agent.act(None, {}))


def test_idm_biases_mobil_toward_the_goal():
    # a free road: plain MOBIL keeps its lane, the goal bias changes one lane right
    assert _idm_action(make_scene([], ego_lane=1, lanes=4))[0] == KEEP
    assert _idm_action(make_scene([], ego_lane=1, lanes=4, route=_route((3,), 500.0)))[0] == RIGHT
    # a slow leader: MOBIL would overtake on the left; near a goal on the right it does not
    slow = [dict(lane=1, ds=30.0, speed=15.0)]
    assert _idm_action(make_scene(slow, ego_lane=1, ego_speed=20.0))[0] == LEFT
    routed = make_scene(slow, ego_lane=1, ego_speed=20.0, route=_route((1,), 300.0))
    assert _idm_action(routed)[0] == KEEP


def test_idm_waits_for_a_gap_and_drops_back_when_the_change_is_due():
    truck = dict(lane=2, ds=3.0, speed=25.0, length=16.0)
    lat, lon = _idm_action(make_scene([truck], ego_lane=1, route=_route((2,), 300.0)))
    assert lat == KEEP and lon == DECELERATE
    lat, _ = _idm_action(make_scene([dict(truck, ds=60.0)], ego_lane=1, route=_route((2,), 300.0)))
    assert lat == RIGHT


# ---- the EPSILON pipeline's commitment -------------------------------------------------------
def test_commitment_never_holds_the_ego_away_from_its_goal():
    pipe = EpsilonPipeline(EudmPlanner())
    for route, held in ((None, True), (_route((2,), 400.0), False)):
        pipe.reset()
        pipe._commit_lane_change(make_scene([], ego_lane=2, time=0.0, route=route),
                                 make_decision(make_scene([], ego_lane=2)))
        scene = make_scene([], ego_lane=1, time=0.5, route=route)  # just changed 2 -> 1
        decision, was_held = pipe._commit_lane_change(scene, make_decision(scene, target_lane=2))
        assert was_held == held and decision.target_lane == (1 if held else 2)


# ---- closed loop on a free highway with a route --------------------------------------------
class _RouteHighway(HighwayScenarioEnv):
    def route(self):
        return Route(goal_lanes=(3,), start_x=800.0, end_x=1000.0)


@pytest.mark.parametrize("name", ["idm", "mpdm", "eudm"])
def test_free_highway_route_is_completed_one_lane_at_a_time(name):
    agent = make_agent(name)
    config = with_agent_config(agent, {"lanes_count": 4, "vehicles_count": 0,
                                       "initial_lane_id": 0, "duration": 30})
    env = _RouteHighway(config=config)
    lanes = []
    ep = run_episode(env, agent, 0, on_step=lambda step: lanes.append(int(step.info["lane"])))
    assert ep.info["route_completed"] and not ep.info["crashed"]
    changes = np.diff(lanes)
    assert set(changes.tolist()) <= {0, 1} and changes.sum() == 4 - 0 - 1
