"""The compiled second half of the tick (clocks, commands, pure pursuit, bicycle, collisions)
equals the numpy reference ``sim.step``: identical lanes, crash flags and ego partners, floats
within 1e-9 (measured: 2.3e-13 m, an ulp of x, and 3e-16 rad), on real env states of every
scenario, batched, with shared parameters, crashed / inactive vehicles and command overrides;
whole seeded episodes keep their discrete outcomes."""

from dataclasses import fields, replace

import gymnasium as gym
import numpy as np
import pytest

from epsilon_gym.testing import TICK_SCENARIOS, TICK_STATE, snapshot_batches, stack_traffic
from epsilon_gym.traffic import backend, sim
from epsilon_gym.traffic.collision import boxes_overlap
from epsilon_gym.traffic.motion_jit import advance_jit
from epsilon_gym.traffic.neighbours import lane_frame
from epsilon_gym.traffic.road import RoadGeometry, straight_highway
from epsilon_gym.traffic.state import Traffic, make_traffic

IDS = TICK_SCENARIOS
STATE = TICK_STATE
TOL = 1e-9
DT = 1.0 / 15.0  # [s] the envs' simulation step


def _compare(road: RoadGeometry, tr: Traffic) -> tuple[Traffic, np.ndarray]:
    """Assert one jit tick equals the numpy tick on the numpy frame and driver decision; the
    numpy result state and ego partner."""
    ref, got = tr.copy(), tr.copy()
    with backend.numpy_reference():
        frame = lane_frame(road, ref)
        model = sim.driver_accelerations(road, ref, frame)
        hit_ref = sim.step(road, ref, DT, frame).ego_hit
    hit = advance_jit(got, frame, model, DT)
    assert (hit.shape, hit.dtype) == (hit_ref.shape, hit_ref.dtype)
    assert np.array_equal(hit, hit_ref)
    for f in fields(Traffic):
        a, b = np.asarray(getattr(ref, f.name)), np.asarray(getattr(got, f.name))
        assert (b.shape, b.dtype) == (a.shape, a.dtype), f.name
        if a.dtype == np.float64:
            np.testing.assert_allclose(b, a, rtol=0.0, atol=TOL, err_msg=f.name)
        else:
            assert np.array_equal(a, b), f.name
    return ref, hit_ref


def _disturbed(tr: Traffic, seed: int) -> Traffic:
    """A copy with some vehicles crashed, some inactive, some commanded, some due for MOBIL
    and some pushed sideways into their neighbours (collisions happen)."""
    rng = np.random.default_rng(seed)
    out = tr.copy()
    shape = out.x.shape
    out.crashed = rng.random(shape) < 0.1
    out.active = rng.random(shape) > 0.1
    out.accel_cmd = np.where(rng.random(shape) < 0.2, rng.uniform(-5.0, 5.0, shape), np.nan)
    out.steer_cmd = np.where(rng.random(shape) < 0.2, rng.uniform(-0.3, 0.3, shape), np.nan)
    out.lc_timer = np.where(rng.random(shape) < 0.3, 0.0, out.lc_timer)
    out.y = out.y + rng.normal(0.0, 1.5, shape)
    out.heading = out.heading + rng.normal(0.0, 0.2, shape)
    return out


@pytest.mark.parametrize("env_id", IDS)
def test_snapshots_match_numpy(snapshots, env_id):
    crashes = 0
    for k, (road, tr) in enumerate(snapshots[env_id]):
        _compare(road, tr)
        dist = _disturbed(tr, k)
        ref, _ = _compare(road, dist)
        crashes += int((ref.crashed & ~dist.crashed).sum())
    assert crashes > 0  # the collision check marked new crashes


@pytest.mark.parametrize("env_id", IDS)
def test_batches_and_shared_parameters_match_numpy(snapshots, env_id):
    batches = snapshot_batches(snapshots[env_id])
    assert batches
    for k, (road, tr) in enumerate(batches):
        for world in (tr, _disturbed(tr, k)):
            _compare(road, world)
            # (N,) driver parameters shared by the batch: those of the first world
            _compare(road, replace(world, **{f.name: np.array(getattr(world, f.name)[0])
                                             for f in fields(Traffic) if f.name not in STATE}))
            b = tr.x.shape[0] // 2 * 2
            _compare(road, Traffic(**{f.name: getattr(world, f.name)[:b].reshape(
                (2, b // 2, tr.n)) for f in fields(Traffic)}))  # batch (B1, B2)


def _crash_world() -> Traffic:
    """0 (ego) overlaps 1 ahead and 2 behind; 4 overlaps its follower 3; 6 (inactive) overlaps
    5; 7 is crashed and moving; 8 is commanded; 9, changing into lane 2 with its nose turned,
    touches 10, its target lane's leader there and no member of its own lane."""
    x = [100.0, 103.0, 97.0, 200.0, 203.0, 300.0, 300.0, 400.0, 500.0, 600.0, 604.0]
    y = [0.0, 0.5, 0.0, 4.0, 4.0, 8.0, 8.0, 0.0, 4.0, 4.0, 6.75]
    heading = [0.0] * 9 + [0.5, 0.0]
    speed = [0.0] * 7 + [10.0, 0.0, 0.0, 0.0]
    tgt = [0, 0, 0, 1, 1, 2, 2, 0, 1, 2, 2]
    accel_cmd = [np.nan] * 8 + [1.0, np.nan, np.nan]
    steer_cmd = [np.nan] * 8 + [0.05, np.nan, np.nan]
    active = [True] * 6 + [False] + [True] * 4
    crashed = [False] * 7 + [True] + [False] * 3
    return make_traffic(11, x=x, y=y, heading=heading, speed=speed, lane=tgt, target_lane=tgt,
                        accel_cmd=accel_cmd, steer_cmd=steer_cmd, active=active,
                        crashed=crashed, mobil=False, lc_timer=0.5)


def test_crashes_ego_partner_and_overrides():
    road = straight_highway(3, length=1000.0)
    tr = _crash_world()
    assert boxes_overlap(tr.x[9], tr.y[9], tr.heading[9], 5.0, 2.0,
                         tr.x[10], tr.y[10], 0.0, 5.0, 2.0)
    with backend.numpy_reference():
        frame = lane_frame(road, tr)
    assert frame.leader[9, 2] == 10 and frame.leader[9, 1] == -1 and not frame.occ[10, 1]
    ref, hit = _compare(road, tr)
    assert hit.shape == () and int(hit) == 1
    assert np.flatnonzero(ref.crashed).tolist() == [0, 1, 2, 3, 4, 7, 9, 10]
    assert ref.accel[7] == -6.0 and ref.steer[7] == 0.0 and ref.speed[7] < 10.0
    assert ref.accel[8] == 1.0 and ref.steer[8] == 0.05
    assert ref.accel[6] == 0.0 and ref.x[6] == 300.0
    # batched: the crash world and a world where the ego moved away
    away = tr.copy()
    away.x = away.x.copy()
    away.x[0] = 150.0
    _, hits = _compare(road, stack_traffic([tr, away, tr]))
    assert hits.tolist() == [1, -1, 1]


@pytest.mark.parametrize("env_id", IDS)
def test_episodes_keep_discrete_outcomes(env_id):
    """20 policy steps of one seeded episode on both paths (the whole tick, drivers included):
    the same lanes, crashes and end flags, states within 1e-6."""
    envs = [gym.make(f"epsilon_gym/{env_id}") for _ in range(2)]
    try:
        for env in envs:
            env.reset(seed=3)
        rng = np.random.default_rng(3)
        for _ in range(20):
            action = int(rng.integers(envs[0].action_space.n))
            with backend.numpy_reference():
                ref = envs[0].step(action)
            got = envs[1].step(action)
            a, b = envs[0].unwrapped.traffic, envs[1].unwrapped.traffic
            for k in ("lane", "target_lane", "crashed", "active"):
                assert np.array_equal(getattr(a, k), getattr(b, k)), k
            np.testing.assert_allclose(b.x, a.x, rtol=0.0, atol=1e-6)
            np.testing.assert_allclose(b.y, a.y, rtol=0.0, atol=1e-6)
            assert ref[2:4] == got[2:4]
            if ref[2] or ref[3]:
                break
    finally:
        for env in envs:
            env.close()
