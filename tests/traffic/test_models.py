import numpy as np
import pytest
from highway_env.road.lane import SineLane, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.behavior import IDMVehicle

from epsilon_gym.traffic import sim
from epsilon_gym.traffic.collision import boxes_overlap
from epsilon_gym.traffic.frenet import heading_to_frenet, heading_to_world, to_cartesian, to_frenet
from epsilon_gym.traffic.idm import NO_GAP, idm_acceleration
from epsilon_gym.traffic.neighbours import lane_frame, sorted_neighbours
from epsilon_gym.traffic.road import Lane, RoadGeometry, straight_highway
from epsilon_gym.traffic.state import make_traffic

PARITY_TOL = 1e-6  # [m] max position error vs highway-env over 10 s (same Euler scheme)


def test_car_following_matches_highway_env_idm_vehicle():
    """Three IDM cars on one lane, highway-env's parameters, 10 s at 15 Hz."""
    net = RoadNetwork.straight_road_network(lanes=1, length=10000)
    road = Road(net, np_random=np.random.default_rng(0))
    xs, vs, v0s = [100.0, 60.0, 20.0], [20.0, 28.0, 30.0], [20.0, 30.0, 30.0]
    vehicles = []
    for x, v, v0 in zip(xs, vs, v0s, strict=True):
        veh = IDMVehicle(road, net.get_lane(("0", "1", 0)).position(x, 0), speed=v, target_speed=v0,
                         enable_lane_change=False)
        veh.DELTA = 4.0
        road.vehicles.append(veh)
        vehicles.append(veh)
    g = straight_highway(1)
    # highway-env: a=3, b=5 (COMFORT_ACC_MIN), T=1.5, centre-to-centre s0=10 = our s0 5 + offset 5
    tr = make_traffic(3, x=np.array(xs), speed=np.array(vs), v0=np.array(v0s), a=3.0, b=5.0, T=1.5,
                      s0=5.0, gap_offset=5.0, delta=4.0, b_max=6.0, mobil=False)
    dt = 1 / 15
    worst = 0.0
    for _ in range(150):
        road.act()
        road.step(dt)
        sim.step(g, tr, dt)
        hx = np.array([veh.position[0] for veh in vehicles])
        worst = max(worst, float(np.abs(hx - tr.x).max()))
    assert worst < PARITY_TOL
    assert tr.speed[2] == pytest.approx(vehicles[2].speed, abs=1e-6)
    assert tr.speed[1] < 20.0  # the followers really had to brake


def test_idm_hand_computed():
    # v=20, v0=30, gap 30, dv=5, a=1.5, b=2, T=1.5, s0=2, delta=4
    s_star = 2 + 20 * 1.5 + 20 * 5 / (2 * np.sqrt(3.0))
    expected = 1.5 * (1 - (20 / 30) ** 4 - (s_star / 30) ** 2)
    got = idm_acceleration(20.0, 30.0, 30.0, 5.0, 1.5, 2.0, 1.5, 2.0, 4.0, 9.0)
    assert got == pytest.approx(max(expected, -9.0))
    free = idm_acceleration(20.0, 30.0, NO_GAP, 0.0, 1.5, 2.0, 1.5, 2.0, 4.0, 9.0)
    assert free == pytest.approx(1.5 * (1 - (20 / 30) ** 4))
    assert idm_acceleration(30.0, 30.0, 1.0, 10.0, 1.5, 2.0, 1.5, 2.0, 4.0, 6.0) == -6.0


def test_sorted_neighbours_match_brute_force():
    rng = np.random.default_rng(0)
    for shape in [(9,), (3, 9), (2, 3, 8)]:
        for _ in range(20):
            s = rng.normal(size=shape)
            occ = rng.random(shape) < 0.5
            lead, foll = sorted_neighbours(s, occ)
            for b in np.ndindex(shape[:-1]):
                for i in range(shape[-1]):
                    members = [j for j in range(shape[-1]) if occ[b][j] and j != i]
                    ahead = [j for j in members if s[b][j] > s[b][i]]
                    behind = [j for j in members if s[b][j] < s[b][i]]
                    assert lead[b][i] == (min(ahead, key=lambda j: s[b][j]) if ahead else -1)
                    assert foll[b][i] == (max(behind, key=lambda j: s[b][j]) if behind else -1)


def _sine_ramp() -> Lane:
    base = StraightLane([0, 14.5], [150, 14.5])
    sine = SineLane(base.position(150, -3.25), base.position(230, -3.25), 3.25, np.pi / 80,
                    np.pi / 2)
    pts = np.array([sine.position(s, 0) for s in np.linspace(0, sine.length, 161)])
    return Lane(points=pts)


def test_frenet_round_trip_straight_and_curved():
    straight = straight_highway(3).lanes[1]
    s, d = to_frenet(straight, np.array([10.0, 50.0]), np.array([4.0, 5.0]))
    np.testing.assert_allclose(s, [10.0, 50.0])
    np.testing.assert_allclose(d, [0.0, -1.0])  # y down: +y is to the right, d is left-positive
    ramp = _sine_ramp()
    rng = np.random.default_rng(1)
    s = rng.uniform(1.0, ramp.length - 1.0, 200)
    d = rng.uniform(-1.5, 1.5, 200)
    x, y, _ = to_cartesian(ramp, s, d)
    s2, d2 = to_frenet(ramp, x, y)
    # a polyline lane: exact within a segment, sub-millimetre where a point's normal crosses a
    # vertex on the convex side (0.5 m sampling, |d| <= 1.5 m)
    np.testing.assert_allclose(s2, s, atol=5e-3)
    np.testing.assert_allclose(d2, d, atol=5e-3)
    h = rng.uniform(-0.3, 0.3, 200)
    back = heading_to_frenet(ramp, s, heading_to_world(ramp, s, h))
    np.testing.assert_allclose(back, h, atol=1e-9)


def test_boxes_overlap():
    assert boxes_overlap(0, 0, 0, 5, 2, 4.9, 0, 0, 5, 2)
    assert not boxes_overlap(0, 0, 0, 5, 2, 5.1, 0, 0, 5, 2)
    assert not boxes_overlap(0, 0, 0, 5, 2, 0, 2.1, 0, 5, 2)
    # rotated 90 degrees: its half-length now extends along y
    assert boxes_overlap(0, 0, 0, 5, 2, 0, 3.4, np.pi / 2, 5, 2)
    assert not boxes_overlap(0, 0, 0, 5, 2, 0, 3.6, np.pi / 2, 5, 2)


def test_mobil_overtakes_slow_leader_and_batch_matches_unbatched():
    g = straight_highway(2)
    tr = make_traffic(3, x=np.array([0.0, 40.0, 200.0]), y=np.array([4.0, 4.0, 0.0]),
                      speed=np.array([25.0, 15.0, 25.0]), v0=np.array([30.0, 15.0, 25.0]),
                      lane=np.array([1, 1, 0]), target_lane=np.array([1, 1, 0]))
    batch = tr.tile(3)
    for _ in range(60):
        sim.step(g, tr, 0.1)
        sim.step(g, batch, 0.1)
    assert tr.target_lane[0] == 0 and lane_frame(g, tr).nearest[0] == 0  # changed left
    assert not tr.crashed.any()
    for b in range(3):
        np.testing.assert_allclose(batch.x[b], tr.x, atol=1e-9)
        np.testing.assert_allclose(batch.y[b], tr.y, atol=1e-9)


def test_collision_marks_both_vehicles():
    g = straight_highway(1)
    tr = make_traffic(2, x=np.array([0.0, 6.0]), speed=np.array([20.0, 0.0]), v0=20.0, mobil=False,
                      accel_cmd=np.array([0.0, 0.0]))
    hit = -1
    for _ in range(10):
        hit = sim.step(g, tr, 0.1).ego_hit
        if hit >= 0:
            break
    assert hit == 1 and tr.crashed.all()


def test_lane_geometry_validation():
    with pytest.raises(ValueError, match="increasing in x"):
        Lane(points=np.array([[0.0, 0.0], [0.0, 1.0]]))
    geometry = RoadGeometry(straight_highway(3).lanes)
    assert geometry.parallel_x and list(geometry.left_ids) == [-1, 0, 1]
