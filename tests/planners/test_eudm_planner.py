"""EudmPlanner end to end on hand-built scenes."""

import numpy as np

from epsilon_gym.planners.decision import Decision
from epsilon_gym.planners.eudm import EudmConfig, EudmPlanner
from epsilon_gym.testing import make_scene
from epsilon_gym.traffic.collision import boxes_overlap
from epsilon_gym.traffic.ego_control import ACCELERATE, DECELERATE, split_action
from epsilon_gym.traffic.state import KEEP

CUT_IN = [dict(lane=0, ds=12.0, speed=22.0, d=-0.1, d_dot=-0.6, id=7),  # left lane, drifting in
          dict(lane=2, ds=140.0, speed=25.0, id=9)]


def test_cut_in_makes_eudm_react_where_nocfb_does_not():
    scene = make_scene(CUT_IN, ego_lane=1, ego_speed=25.0)
    d_cfb = EudmPlanner(use_cfb=True).plan(scene)
    d_no = EudmPlanner(use_cfb=False).plan(scene)
    lat_c, lon_c = split_action(d_cfb.action)
    lat_n, lon_n = split_action(d_no.action)
    # without CFB the drifting car is "lane keeping" (d, d_dot below EPSILON's thresholds)
    assert d_no.scenarios[0].intentions[7] == "LK" and len(d_no.scenarios) == 1
    assert lat_n == KEEP and lon_n == ACCELERATE
    # with CFB its cut-in is a likely branch: brake or change lane
    assert any(s.intentions[7] == "LCR" and s.probability >= 0.1 for s in d_cfb.scenarios)
    assert lon_c == DECELERATE or lat_c != KEEP or any(lo != "A" for _, lo in d_cfb.sequence)
    assert lon_c != lon_n or lat_c != lat_n


def _collides(ro, b, inflation):
    x, y, h = ro.x[1:, b], ro.y[1:, b], ro.heading[1:, b]
    hit = boxes_overlap(x[:, :1], y[:, :1], h[:, :1], ro.length[0], ro.width[0],
                        x[:, 1:], y[:, 1:], h[:, 1:], ro.length[1:], ro.width[1:], margin=inflation)
    return bool(hit.any())


def _check_chosen_is_safe(planner, d):
    ev, q = planner.last_choice
    n = len(ev.names)
    for s in range(len(d.scenarios)):
        assert not _collides(ev.rollout, s * n + q, planner.config.collision.inflation)
    # every sequence that is not rejected is collision-free in all its rollouts
    for i, name in enumerate(ev.names):
        if not ev.rejected[i]:
            assert not any(_collides(ev.rollout, s * n + i, 0.1) for s in range(len(d.scenarios)))
        else:
            assert np.isinf(d.costs[name]) and "collision" in d.rejected[name]


def test_colliding_sequences_are_rejected_never_chosen():
    # a stopped car 50 m ahead (45 m gap) of the ego at 25 m/s: staying in lane collides
    scene = make_scene([dict(lane=1, ds=50.0, speed=0.0, id=3),
                        dict(lane=2, ds=5.0, speed=25.0, id=4)],
                       ego_lane=1, ego_speed=25.0, time=1.0)
    planner = EudmPlanner()
    d = planner.plan(scene)
    assert isinstance(d, Decision)
    assert "KKKKK/A" in d.rejected and "KKKKK/D" in d.rejected
    assert len(d.rejected) < len(d.costs) and d.fallback is None
    _check_chosen_is_safe(planner, d)
    assert d.sequence[1][0] != "LK"  # changes lane at the next decision point


def test_emergency_branching_when_every_tree_sequence_collides():
    # 40 m gap: even braking collides and a lane change one layer later is too late
    scene = make_scene([dict(lane=1, ds=45.0, speed=0.0, id=3),
                        dict(lane=2, ds=5.0, speed=25.0, id=4)],
                       ego_lane=1, ego_speed=25.0, time=1.0)
    planner = EudmPlanner()
    d = planner.plan(scene)
    assert len([n for n in d.rejected if "/" in n]) >= 27
    assert d.sequence[0][0] in ("LCL", "LCR")  # immediate swerve
    assert d.fallback is None
    ev, q = planner.last_choice
    assert not _collides(ev.rollout, q, planner.config.collision.inflation)


def test_decision_contract():
    scene = make_scene([dict(lane=1, ds=40.0, speed=24.0), dict(lane=0, ds=-20.0, speed=26.0),
                        dict(lane=2, ds=10.0, speed=23.0)], ego_lane=1, time=0.5)
    d = EudmPlanner().plan(scene)
    es, ag = d.ego, d.agents
    assert np.allclose(np.diff(es.t), 0.2) and es.t[0] == 0.0 and es.t[-1] >= 4.0
    for k in ("x", "y", "heading", "speed", "accel", "lane"):
        assert getattr(es, k).shape == es.t.shape
    m = ag.m
    for k in ("x", "y", "heading", "speed"):
        assert getattr(ag, k).shape == (len(es.t), m)
    assert ag.length.shape == ag.width.shape == (m,)
    assert es.x[0] == scene.ego.x
    assert len(d.sequence) == 5 and d.sequence[0][0] == "LK"  # ongoing lane keeping
    assert 0 <= d.action < 9 and d.rollouts == 27 * len(d.scenarios)
    assert abs(sum(s.probability for s in d.scenarios) - 1) < 1e-9
    assert len(d.costs) == 27 and d.timing_ms["total"] > 0


def test_lane_change_in_progress_gives_15_sequences_and_finishes():
    planner = EudmPlanner()
    scene = make_scene([], ego_lane=1, ego_target_lane=0, time=2.0)  # changing to the left
    d = planner.plan(scene)
    assert len(d.costs) == 15 and d.sequence[0][0] == "LCL"
    assert d.action // 3 == 1 and d.target_lane == 0
    # next step: the ego's nearest lane is the target -> lane keeping, 27 sequences
    done = make_scene([], ego_lane=0, time=2.5)
    d2 = planner.plan(done)
    assert d2.sequence[0][0] == "LK" and d2.action // 3 == KEEP
    assert len(d2.costs) == 15  # lane 0: no left lane -> K and R sequences only


def test_hazard_adds_immediate_lateral_switches():
    scene = make_scene(CUT_IN, ego_lane=1, ego_speed=25.0)
    d = EudmPlanner().plan(scene)
    assert len(d.costs) == 27 + 6  # the tree plus LLLLL/RRRRR x (A, M, D)
    assert {"LLLLL/A", "RRRRR/D"} <= set(d.costs)
    d = EudmPlanner(EudmConfig.from_dict({"reactive": {"evasive": False}})).plan(scene)
    assert len(d.costs) == 27


def test_deterministic_and_reset():
    scene = make_scene(CUT_IN, ego_lane=1)
    a, b = EudmPlanner(seed=1), EudmPlanner(seed=2)
    da, db = a.plan(scene), b.plan(scene)
    assert da.action == db.action and da.costs == db.costs
    cfg = EudmConfig.from_dict({"key_vehicles": {"max_count": 1}})
    d = EudmPlanner(cfg).plan(scene)
    assert d.agents.m == 1
