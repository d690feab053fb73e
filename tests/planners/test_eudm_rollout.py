"""The batched rollout reproduces a hand-computed IDM car-following result."""

import numpy as np
import pytest

from epsilon_gym.planners.eudm import EudmConfig
from epsilon_gym.planners.eudm.dcp_tree import enumerate_sequences, layer_durations, layer_steps
from epsilon_gym.planners.eudm.key_vehicles import key_world
from epsilon_gym.planners.eudm.perception import perceive
from epsilon_gym.planners.eudm.rollout import EgoPlan, plan_lanes, simulate
from epsilon_gym.testing import make_scene
from epsilon_gym.traffic.ego_control import EGO_PARAMS, MAINTAIN
from epsilon_gym.traffic.state import KEEP


def _idm(v, v0, gap, dv, a, b, T, s0, delta=4.0, b_max=6.0):
    s_star = s0 + max(0.0, v * T + v * dv / (2 * np.sqrt(a * b)))
    return float(np.clip(a * (1 - (v / v0) ** delta - (s_star / gap) ** 2), -b_max, a))


def test_single_scene_matches_hand_computed_idm():
    # ego at 25 m/s (MAINTAIN: v0 = 25) 40 m behind a 20 m/s leader (centre distance)
    scene = make_scene([dict(lane=1, ds=40.0, speed=20.0)], ego_lane=1, ego_speed=25.0, lanes=3)
    c = EudmConfig()
    p = perceive(scene, c)
    world = key_world(p, np.array([0]), c)
    lat = np.full((1, 5), KEEP)
    anchor, target = plan_lanes(lat, 1, scene.road)
    plan = EgoPlan(lat, anchor, target, np.array([MAINTAIN]))
    dts, layer = layer_steps(layer_durations(0.0), 0.2)
    ro = simulate(scene.road, world, plan, np.array([[1]]), dts, layer, v_ref=30.0, rss_lane=1)

    ag = c.agents.params
    xe, ve, xl, vl = scene.ego.x, 25.0, scene.x[0], 20.0
    for k, dt in enumerate(dts):
        gap = xl - xe - 5.0
        ae = _idm(ve, 25.0, gap, ve - vl, EGO_PARAMS["a"], EGO_PARAMS["b"], EGO_PARAMS["T"],
                  EGO_PARAMS["s0"])
        al = _idm(vl, 20.0, 1e9, 0.0, ag["a"], ag["b"], ag["T"], ag["s0"])  # free road, v0 = v
        xe, xl = xe + ve * dt, xl + vl * dt  # forward Euler: position from the old speed
        ve, vl = max(ve + ae * dt, 0.0), max(vl + al * dt, 0.0)
        assert ro.x[k + 1, 0, 0] == pytest.approx(xe, abs=1e-6)
        assert ro.speed[k + 1, 0, 0] == pytest.approx(ve, abs=1e-6)
        assert ro.x[k + 1, 0, 1] == pytest.approx(xl, abs=1e-6)
        assert ro.speed[k + 1, 0, 1] == pytest.approx(vl, abs=1e-6)
    assert ro.speed[-1, 0, 0] < 21.0  # it slowed down behind the leader


def test_shared_prefixes_equal_independent_rollouts():
    scene = make_scene([dict(lane=1, ds=35.0, speed=20.0), dict(lane=0, ds=-15.0, speed=27.0),
                        dict(lane=2, ds=20.0, speed=22.0, d=-0.5, d_dot=0.8)], ego_lane=1, lanes=3)
    c = EudmConfig()
    p = perceive(scene, c)
    world = key_world(p, np.arange(3), c)
    lat, lon = enumerate_sequences(KEEP)
    anchor, target = plan_lanes(lat, 1, scene.road)
    plan = EgoPlan(lat, anchor, target, lon)
    dts, layer = layer_steps(layer_durations(0.5), 0.2)
    targets = np.array([[1, 0, 2], [1, 0, 1]])  # two scenarios
    a = simulate(scene.road, world, plan, targets, dts, layer, 30.0, 1, 1.0, share_prefixes=True)
    b = simulate(scene.road, world, plan, targets, dts, layer, 30.0, 1, 1.0, share_prefixes=False)
    for name in ("x", "y", "heading", "speed", "s", "d", "ego_lane", "lead_gap"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), atol=1e-9)
    # lane changes reach their target lane
    q = [i for i in range(len(lon)) if lat[i].tolist() == [0, 1, 1, 1, 1]][0]
    assert a.ego_lane[-1, q] == 0


def test_planning_road_keeps_every_reachable_lane():
    from epsilon_gym.planners.eudm.key_vehicles import planning_road
    from epsilon_gym.traffic.road import Lane, RoadGeometry, straight_highway

    assert len(planning_road(straight_highway(4), np.array([0, 1]), {})) == 4  # MOBIL may chain
    ramp = Lane(points=np.array([[0.0, 20.0], [100.0, 16.0], [200.0, 12.0]]), left=2, ends=True)
    road = RoadGeometry(straight_highway(3).lanes + (ramp,))
    trimmed = planning_road(road, np.array([0, 1]), {})
    assert len(trimmed) == 3 and trimmed.parallel_x  # the unused ramp is dropped
    assert planning_road(road, np.array([3]), {}) is road
