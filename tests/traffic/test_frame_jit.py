"""The compiled lane frame equals the numpy reference ``neighbours.lane_frame``: identical
membership, neighbours and nearest lanes, Frenet values within 1e-9 m (measured: equal), same
dtypes and shapes, on real env states of every scenario, batched, with shared parameters, with
crashed / inactive vehicles, ties in s, and on roads of every kind."""

from dataclasses import fields, replace

import numpy as np
import pytest

from epsilon_gym.testing import TICK_SCENARIOS, TICK_STATE, snapshot_batches
from epsilon_gym.traffic import backend, neighbours
from epsilon_gym.traffic.frame_jit import lane_frame_jit, packed_lanes
from epsilon_gym.traffic.road import Lane, RoadGeometry, straight_highway
from epsilon_gym.traffic.state import Traffic, make_traffic

IDS = TICK_SCENARIOS
STATE = TICK_STATE
TOL = 1e-9  # [m], [rad], [1/m]


def _compare(road: RoadGeometry, tr: Traffic) -> neighbours.LaneFrame:
    """Assert the jit frame equals the numpy one field by field; the numpy frame."""
    with backend.numpy_reference():
        ref = neighbours.lane_frame(road, tr)
    got = lane_frame_jit(road, tr)
    assert got.parallel == ref.parallel
    for f in fields(ref):
        if f.name == "parallel":
            continue
        a, b = getattr(ref, f.name), getattr(got, f.name)
        assert (b.shape, b.dtype) == (a.shape, a.dtype), f.name
        if a.dtype == np.float64:
            np.testing.assert_allclose(b, a, rtol=0.0, atol=TOL, err_msg=f.name)
        else:
            assert np.array_equal(a, b), f.name
    return ref


def _same_frame(a: neighbours.LaneFrame, b: neighbours.LaneFrame) -> None:
    for f in fields(a):
        assert np.array_equal(getattr(a, f.name), getattr(b, f.name)), f.name


@pytest.mark.parametrize("env_id", IDS)
def test_a_hint_changes_nothing_but_the_start_of_the_sort(snapshots, env_id):
    """A frame built from a hint (an earlier frame's order, here scrambled or of other
    vehicles) equals the frame built without one, bit for bit."""
    rng = np.random.default_rng(0)
    for road, tr in snapshots[env_id]:
        plain = lane_frame_jit(road, tr)
        n = tr.x.shape[-1]
        assert sorted(plain._order[0].tolist()) == list(range(n))
        _same_frame(lane_frame_jit(road, tr, hint=plain), plain)
        scrambled = replace(plain)
        scrambled._order = np.argsort(rng.random(plain._order.shape), axis=-1)
        _same_frame(lane_frame_jit(road, tr, hint=scrambled), plain)
        wrong = replace(plain)
        wrong._order = np.zeros((1, n + 1), dtype=np.int64)  # other vehicles: ignored
        _same_frame(lane_frame_jit(road, tr, hint=wrong), plain)


def _disturbed(tr: Traffic, seed: int) -> Traffic:
    """A copy with some vehicles crashed and some inactive."""
    rng = np.random.default_rng(seed)
    out = tr.copy()
    out.crashed = rng.random(out.x.shape) < 0.1
    out.active = rng.random(out.x.shape) > 0.15
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_snapshots_match_numpy(snapshots, env_id):
    neighbours_seen = 0
    for road, tr in snapshots[env_id]:
        ref = _compare(road, tr)
        neighbours_seen += int((ref.leader >= 0).sum())
    assert neighbours_seen > 0
    if env_id in ("Merge-v0", "Exit-v0", "RampMerge-v0"):
        assert not snapshots[env_id][0][0].parallel_x  # polyline lanes were converted


@pytest.mark.parametrize("env_id", IDS)
def test_batches_shared_parameters_and_inactive_match_numpy(snapshots, env_id):
    batches = snapshot_batches(snapshots[env_id])
    assert batches
    for k, (road, tr) in enumerate(batches):
        _compare(road, tr)
        # (N,) driver parameters shared by the batch: those of the first world
        shared = replace(tr, **{f.name: np.array(getattr(tr, f.name)[0])
                                for f in fields(Traffic) if f.name not in STATE})
        _compare(road, shared)
        ref = _compare(road, _disturbed(tr, k))
        assert not ref.on[~_disturbed(tr, k).active].any()
        b = tr.x.shape[0] // 2 * 2
        two = Traffic(**{f.name: getattr(tr, f.name)[:b].reshape((2, b // 2, tr.n))
                         for f in fields(Traffic)})  # batch (B1, B2)
        got = lane_frame_jit(road, two)
        assert got.s.shape == (2, b // 2, tr.n, len(road))
        _compare(road, two)


def _curved_road(start: float = 0.0) -> RoadGeometry:
    """Two straight lanes (one starting later), one tilted straight lane and a curved on-ramp
    whose ends are extrapolated."""
    a = Lane(points=np.array([[0.0, 0.0], [400.0, 0.0]]), right=1)
    b = Lane(points=np.array([[start, 4.0], [400.0, 4.0]]), left=0, right=3)
    tilted = Lane(points=np.array([[-50.0, 20.0], [300.0, 40.0]]))
    xs = np.linspace(20.0, 260.0, 25)
    ramp = Lane(points=np.stack([xs, 8.0 + 4.0 / (1.0 + np.exp((xs - 130.0) / 20.0))], axis=1),
                left=1, ends=True)
    return RoadGeometry((a, b, tilted, ramp))


@pytest.mark.parametrize("road", [straight_highway(4), _curved_road(), _curved_road(-30.0)],
                         ids=["parallel", "curved", "staggered"])
def test_random_worlds_and_ties_match_numpy(road):
    rng = np.random.default_rng(7)
    b, n = 12, 30
    x = rng.uniform(-40.0, 440.0, (b, n))  # beyond both ends of every lane
    x[:, :6] = 100.0  # ties in s, broken by vehicle index
    x[:, 6:9] = x[:, 3:6]
    y = rng.uniform(-3.0, 20.0, (b, n))
    tr = make_traffic(n, x=x, y=y, heading=rng.normal(0.0, 0.2, (b, n)),
                      active=rng.random((b, n)) < 0.9, width=rng.choice([2.0, 2.5], n))
    ref = _compare(road, tr)
    assert (ref.leader >= 0).any() and (ref.follower >= 0).any() and ref.occ.any()
    assert (ref.nearest > 0).any()
    # one world alone, shape (N,)
    _compare(road, Traffic(**{f.name: np.asarray(getattr(tr, f.name))[0]
                              if np.ndim(getattr(tr, f.name)) == 2 else getattr(tr, f.name)
                              for f in fields(Traffic)}))
    nowhere = replace(tr, x=np.full((b, n), 1e5))  # on no lane: nearest is lane 0
    assert not _compare(road, nowhere).nearest.any()


def test_tied_vehicles_order_by_index():
    road = straight_highway(2)
    tr = make_traffic(4, x=[50.0, 50.0, 50.0, 80.0])
    got = lane_frame_jit(road, tr)
    assert got.leader[:, 0].tolist() == [1, 2, 3, -1]
    assert got.follower[:, 0].tolist() == [-1, 0, 1, 2]
    _compare(road, tr)


def test_packed_lanes_cached_and_lane_frame_dispatches(snapshots):
    road, tr = snapshots["Exit-v0"][2]
    assert packed_lanes(road) is packed_lanes(road)
    with backend.use_jit(True):
        got = neighbours.lane_frame(road, tr)
    with backend.numpy_reference():
        ref = neighbours.lane_frame(road, tr)
    assert np.array_equal(got.leader, ref.leader) and np.array_equal(got.nearest, ref.nearest)
    np.testing.assert_allclose(got.kappa, ref.kappa, rtol=0.0, atol=TOL)
