"""The traffic tick is batch-generic: a (B, N) batch of different worlds (padded slots
inactive) steps exactly like each world alone; the per-lane neighbour search, the conflict rule
and the multi-lane Frenet conversion match their plain definitions."""

from dataclasses import fields

import numpy as np

from epsilon_gym.traffic import sim
from epsilon_gym.traffic.frenet import (
    frenet_on_lanes,
    lane_curvature,
    lane_heading,
    to_frenet,
)
from epsilon_gym.traffic.neighbours import lane_frame, sorted_neighbours
from epsilon_gym.traffic.road import Lane, RoadGeometry, straight_highway
from epsilon_gym.traffic.state import Traffic, make_traffic


def _merge_road() -> RoadGeometry:
    xs = np.linspace(0.0, 300.0, 31)
    ys = 12.0 + 4.0 / (1.0 + np.exp((xs - 150.0) / 20.0))  # bends from 16 m to 12 m
    ramp = Lane(points=np.stack([xs, ys], axis=1), left=2, ends=True)
    return RoadGeometry(straight_highway(3, length=400.0).lanes + (ramp,))


def _world(rng: np.random.Generator, road: RoadGeometry, n: int) -> Traffic:
    lanes = rng.integers(0, len(road), n)
    x = np.sort(rng.uniform(0.0, 250.0, n))
    y = np.array([np.interp(xi, road.lanes[k].points[:, 0], road.lanes[k].points[:, 1])
                  for xi, k in zip(x, lanes, strict=True)]) + rng.normal(0.0, 0.3, n)
    # one in four wants the next lane: lane changes, MOBIL aborts and conflicts happen
    tgt = np.where(rng.random(n) < 0.25, np.clip(lanes + rng.choice([-1, 1], n), 0, 2), lanes)
    return make_traffic(n, x=x, y=y, speed=rng.uniform(10.0, 30.0, n),
                        v0=rng.uniform(20.0, 33.0, n), lane=lanes, target_lane=tgt,
                        lc_timer=rng.choice([0.0, 0.5], n), politeness=rng.choice([0.0, 1.0], n))


def _stack(worlds: list[Traffic], n: int) -> Traffic:
    """The worlds as one (B, n) batch, padded with inactive copies of each world's last slot
    (MOBIL off: an inactive MOBIL driver with a target lane would still claim it in the
    conflict rule, as a zero-filled slot does not)."""
    out = {}
    for f in fields(Traffic):
        rows = [np.asarray(getattr(w, f.name)) for w in worlds]
        out[f.name] = np.stack([np.concatenate([r, np.repeat(r[-1:], n - len(r))]) for r in rows])
    batch = Traffic(**out)
    for b, w in enumerate(worlds):
        batch.active[b, w.n:] = False
        batch.mobil[b, w.n:] = False
    return batch


def test_batch_of_different_worlds_steps_like_each_world_alone():
    rng = np.random.default_rng(3)
    for road in (straight_highway(3, length=400.0), _merge_road()):
        worlds = [_world(rng, road, int(rng.integers(6, 14))) for _ in range(6)]
        batch = _stack(worlds, 14)
        start = [w.lane.copy() for w in worlds]
        for _ in range(40):
            hits = sim.step(road, batch, 0.1).ego_hit
            for b, w in enumerate(worlds):
                assert hits[b] == sim.step(road, w, 0.1).ego_hit
        for b, w in enumerate(worlds):
            for f in fields(Traffic):
                assert np.array_equal(getattr(batch, f.name)[b, :w.n], getattr(w, f.name),
                                      equal_nan=f.name.endswith("_cmd")), \
                    (f.name, b)
        assert any((w.lane != lane0).any() for w, lane0 in zip(worlds, start, strict=True))


def test_neighbours_on_curved_roads_match_each_lane_alone():
    rng = np.random.default_rng(4)
    road = _merge_road()
    tr = _stack([_world(rng, road, 12) for _ in range(3)], 12)
    frame = lane_frame(road, tr)
    for k in range(len(road)):
        lead, foll = sorted_neighbours(frame.s[..., k], frame.occ[..., k])
        assert np.array_equal(frame.leader[..., k], lead)
        assert np.array_equal(frame.follower[..., k], foll)


def test_frenet_on_lanes_matches_the_per_lane_conversion():
    rng = np.random.default_rng(5)
    road = _merge_road()
    x, y, h = rng.uniform(-20, 420, (4, 9)), rng.uniform(-2, 18, (4, 9)), rng.normal(0, 0.2, (4, 9))
    s, d, dpsi, kappa = frenet_on_lanes(road.lanes, x, y, h)
    for k, ln in enumerate(road.lanes):
        s_k, d_k = to_frenet(ln, x, y)
        assert np.array_equal(s[..., k], s_k) and np.array_equal(d[..., k], d_k)
        assert np.array_equal(dpsi[..., k], -(h - lane_heading(ln, s_k)))
        assert np.array_equal(kappa[..., k], lane_curvature(ln, s_k))


def test_side_by_side_lane_changes_into_one_lane_rear_one_stays():
    road = straight_highway(3)
    # vehicles 1 (lane 0) and 2 (lane 2, 3 m behind) both move into lane 1; 3 is far ahead
    tr = make_traffic(4, x=np.array([0.0, 103.0, 100.0, 300.0]), y=np.array([8.0, 0.0, 8.0, 0.0]),
                      lane=np.array([2, 0, 2, 0]), speed=20.0, v0=20.0)
    batch = tr.tile(2)
    batch.x[1, 2] = 60.0  # in world 1 the second vehicle is far behind: no conflict
    tgt = np.array([[2, 1, 1, 1], [2, 1, 1, 1]])
    frame = lane_frame(road, batch)
    t = sim._Tick(road, batch, frame)
    out = sim._resolve_conflicts(t, tgt.reshape(-1)).reshape(tgt.shape)
    assert out.tolist() == [[2, 1, 2, 1], [2, 1, 1, 1]]
