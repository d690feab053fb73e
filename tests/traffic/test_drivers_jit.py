"""The compiled driver models equal the numpy reference ``sim.driver_accelerations``: identical
target lanes, decision clocks and MOBIL decisions, accelerations within 1e-9 m/s^2, on real
env states of every scenario, batched, with shared parameters, MOBIL firing for everyone,
crashed / inactive vehicles, vehicles mid lane change, and inside EUDM's rollouts."""

from dataclasses import fields, replace

import gymnasium as gym
import numpy as np
import pytest

from epsilon_gym.planners.eudm import EudmPlanner
from epsilon_gym.testing import TICK_SCENARIOS, TICK_STATE, snapshot_batches
from epsilon_gym.traffic import backend, sim
from epsilon_gym.traffic.drivers_jit import driver_accelerations_jit
from epsilon_gym.traffic.neighbours import lane_frame
from epsilon_gym.traffic.road import Lane, RoadGeometry
from epsilon_gym.traffic.state import Traffic, make_traffic

IDS = TICK_SCENARIOS
STATE = TICK_STATE
ACCEL_TOL = 1e-9  # [m/s^2]


def _compare(road: RoadGeometry, tr: Traffic) -> sim.DriverDecision:
    """Assert the jit drivers equal the numpy ones on the numpy frame; the numpy decision."""
    with backend.numpy_reference():
        frame = lane_frame(road, tr)
        ref = sim.driver_accelerations(road, tr, frame)
    got = driver_accelerations_jit(road, tr, frame)
    for k in ("target_lane", "fire", "due"):
        a, b = getattr(ref, k), getattr(got, k)
        assert b.shape == tr.x.shape and np.array_equal(np.broadcast_to(a, b.shape), b), k
    assert got.accel.shape == tr.x.shape
    np.testing.assert_allclose(got.accel, ref.accel, rtol=0.0, atol=ACCEL_TOL)
    return ref


def _firing(tr: Traffic) -> Traffic:
    """A copy whose every decision clock fires now."""
    out = tr.copy()
    out.lc_timer = np.zeros_like(out.lc_timer)
    return out


def _disturbed(tr: Traffic, road: RoadGeometry, seed: int) -> Traffic:
    """A copy with some vehicles crashed, some inactive and a third of them mid lane change
    toward an adjacent lane (or their own lane's neighbour where they sit between lanes)."""
    rng = np.random.default_rng(seed)
    out = tr.copy()
    shape = out.x.shape
    lane = out.lane
    side = np.where(rng.random(shape) < 0.5, road.left_ids[lane], road.right_ids[lane])
    change = (rng.random(shape) < 0.35) & (side >= 0)
    out.target_lane = np.where(change, side, out.target_lane)
    out.crashed = rng.random(shape) < 0.1
    out.active = rng.random(shape) > 0.1
    out.active[..., 0] = True
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_snapshots_match_numpy(snapshots, env_id):
    decided = changing = 0
    for road, tr in snapshots[env_id]:
        _compare(road, tr)
        ref = _compare(road, _firing(tr))
        decided += int(ref.due.sum())
        changing += int((ref.target_lane != tr.lane).sum())
    assert decided > 0  # MOBIL decisions were compared, not only car following
    if env_id != "StopAndGo-v0":
        assert changing > 0


@pytest.mark.parametrize("env_id", IDS)
def test_batches_and_shared_parameters_match_numpy(snapshots, env_id):
    batches = snapshot_batches(snapshots[env_id])
    assert batches
    for road, tr in batches:
        _compare(road, tr)
        fired = _firing(tr)
        _compare(road, fired)
        # (N,) driver parameters shared by the batch: those of the first world
        shared = replace(fired, **{f.name: np.array(getattr(fired, f.name)[0])
                                   for f in fields(Traffic) if f.name not in STATE})
        _compare(road, shared)
        b = tr.x.shape[0] // 2 * 2
        if b >= 2:  # batch (B1, B2)
            two = Traffic(**{f.name: getattr(fired, f.name)[:b].reshape((2, b // 2, tr.n))
                             for f in fields(Traffic)})
            _compare(road, two)


@pytest.mark.parametrize("env_id", IDS)
def test_crashed_inactive_and_changing_vehicles_match_numpy(snapshots, env_id):
    aborts = 0
    for k, (road, tr) in enumerate(snapshots[env_id]):
        dist = _disturbed(_firing(tr), road, k)
        ref = _compare(road, dist)
        _compare(road, _disturbed(tr, road, k))
        aborts += int(((dist.target_lane != dist.lane) & (ref.target_lane == dist.lane)).sum())
    assert aborts > 0  # the abort and conflict rules undid some of the changes


def _staggered_road() -> RoadGeometry:
    """Straight lanes starting at different x (a vehicle's s differs from lane to lane, so the
    request placement convention matters) and a curved on-ramp ending into lane 2."""
    starts = (-60.0, 0.0, -30.0)
    lanes = [Lane(points=np.array([[x0, 4.0 * i], [400.0, 4.0 * i]]), left=i - 1,
                  right=i + 1 if i < 2 else -1) for i, x0 in enumerate(starts)]
    xs = np.linspace(0.0, 260.0, 27)
    ys = 8.0 + 4.0 / (1.0 + np.exp((xs - 130.0) / 20.0))
    lanes.append(Lane(points=np.stack([xs, ys], axis=1), left=2, ends=True))
    return RoadGeometry(tuple(lanes))


def test_random_worlds_on_staggered_road_match_numpy():
    road = _staggered_road()
    rng = np.random.default_rng(5)
    b, n = 24, 18
    lane = rng.integers(0, len(road), (b, n))
    x = np.sort(rng.uniform(0.0, 250.0, (b, n)), axis=1)
    y = np.zeros((b, n))
    for k, ln in enumerate(road.lanes):
        y = np.where(lane == k, np.interp(x, ln.points[:, 0], ln.points[:, 1]), y)
    side = np.where(rng.random((b, n)) < 0.5, road.left_ids[lane], road.right_ids[lane])
    tgt = np.where((rng.random((b, n)) < 0.3) & (side >= 0), side, lane)
    # state (B, N), driver parameters partly (B, N) and partly (N,) defaults
    tr = make_traffic(n, x=x, y=y + rng.normal(0.0, 0.4, (b, n)),
                      heading=rng.normal(0.0, 0.03, (b, n)), speed=rng.uniform(0.0, 30.0, (b, n)),
                      lane=lane, target_lane=tgt, lc_timer=rng.choice([0.0, 0.5], (b, n)),
                      mobil=rng.random((b, n)) < 0.9, crashed=rng.random((b, n)) < 0.05,
                      active=rng.random((b, n)) < 0.95, v0=rng.uniform(15.0, 33.0, (b, n)),
                      politeness=rng.choice([0.0, 0.5, 1.0], (b, n)),
                      length=rng.choice([5.0, 12.0], n))
    ref = _compare(road, tr)
    assert ref.due.any() and (ref.target_lane != tgt).any()
    for k in range(3):  # each world alone
        _compare(road, Traffic(**{f.name: np.asarray(getattr(tr, f.name))[..., k, :]
                                  if np.ndim(getattr(tr, f.name)) == 2 else getattr(tr, f.name)
                                  for f in fields(Traffic)}))


def test_eudm_rollout_states_match_numpy(monkeypatch):
    """Every tick of one EUDM decision on a Highway-v0 scene: (B, N) batches of imagined
    futures with the agents' intended lane changes."""
    env = gym.make("epsilon_gym/Highway-v0")
    try:
        env.reset(seed=3)
        scene = env.unwrapped.perceive()
    finally:
        env.close()
    seen: list[tuple[RoadGeometry, Traffic]] = []
    numpy_drivers = sim.driver_accelerations

    def record(road, tr, frame):
        seen.append((road, tr.copy()))
        return numpy_drivers(road, tr, frame)

    monkeypatch.setattr(sim, "driver_accelerations", record)
    with backend.numpy_reference():
        EudmPlanner().plan(scene)
    monkeypatch.undo()
    assert len(seen) > 10 and seen[0][1].x.ndim == 2
    changing = decided = 0
    for road, tr in seen:
        _compare(road, tr)
        changing += int((tr.target_lane != tr.lane).sum())
        # the planner's agents follow intentions (MOBIL off): switch MOBIL on for everyone
        fired = _firing(tr)
        fired.mobil = np.ones_like(fired.mobil)
        decided += int(_compare(road, fired).due.sum())
    assert changing > 0 and decided > 0


def test_driver_accelerations_dispatches_on_backend(snapshots):
    road, tr = snapshots["Merge-v0"][3]
    tr = _firing(tr)
    with backend.numpy_reference():
        frame = lane_frame(road, tr)
        ref = sim.driver_accelerations(road, tr, frame)
    with backend.use_jit(True):
        got = sim.driver_accelerations(road, tr, frame)
    assert np.array_equal(got.target_lane, ref.target_lane)
    np.testing.assert_allclose(got.accel, ref.accel, rtol=0.0, atol=ACCEL_TOL)


def test_padded_zero_parameter_slots_match_numpy(snapshots):
    """Inert padding (every field zero / False, as the vector env pads worlds): zero IDM
    parameters divide by zero into inf / nan as numpy does, without raising."""
    road, tr = snapshots["Merge-v0"][2]
    pad = 3
    padded = Traffic(**{f.name: np.concatenate([np.broadcast_to(getattr(tr, f.name), tr.x.shape),
                                                np.zeros(pad, dtype=np.asarray(
                                                    getattr(tr, f.name)).dtype)])
                        for f in fields(Traffic)})
    for state in (padded, _firing(padded)):
        with np.errstate(divide="ignore", invalid="ignore"):  # the reference's 0 / 0
            ref = _compare(road, state)
        assert np.isnan(ref.accel[-pad:]).any()  # the padding's 0 / 0 reached the result
