"""The scenario ticks of CutIn-v0 and StopAndGo-v0 stepped directly on the env's Worlds (the
ego driven by the traffic model): the mechanics happen (drift, commit, give-up, hard braking
within their documented ranges), and a batch of worlds padded with inert slots evolves exactly
as each world alone."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import epsilon_gym  # noqa: F401  (registers the env ids)
from epsilon_gym.envs.scenarios import CutInState, StopAndGoEnv, StopAndGoState
from epsilon_gym.envs.world import Spawn, World, dataclass_arrays, pad_vehicles
from epsilon_gym.traffic import sim
from epsilon_gym.traffic.neighbours import lane_frame
from epsilon_gym.traffic.state import KEEP, Traffic

DT = 0.1  # [s]
CUT_IN = "epsilon_gym/CutIn-v0"
STOP_AND_GO = "epsilon_gym/StopAndGo-v0"


def _pad(world: World, n: int) -> World:
    """``world`` with zero / False slots up to n vehicles (inactive, as the vector env pads)."""
    tr = Traffic(**{k: pad_vehicles(np.broadcast_to(v, world.traffic.x.shape), n)
                    for k, v in dataclass_arrays(world.traffic).items()})
    sc = type(world.scenario)(**{k: pad_vehicles(v, n)
                                 for k, v in dataclass_arrays(world.scenario).items()})
    return World(world.geometry, tr, lane_frame(world.geometry, tr),
                 pad_vehicles(world.styles, n), pad_vehicles(world.intentions, n), sc,
                 world.time, world.ticks, world.key, world.progress, world.log)


def _stack(worlds: list[World]) -> World:
    def stack(objs):
        return {k: np.stack([dataclass_arrays(o)[k] for o in objs])
                for k in dataclass_arrays(objs[0])}

    tr = Traffic(**stack([w.traffic for w in worlds]))
    sc = type(worlds[0].scenario)(**stack([w.scenario for w in worlds]))
    per_world = {k: np.stack([getattr(w, k) for w in worlds])
                 for k in ("styles", "intentions", "time", "ticks", "key", "progress")}
    return World(worlds[0].geometry, tr, lane_frame(worlds[0].geometry, tr),
                 scenario=sc, **per_world)


def _run(env, world: World, ticks: int) -> World:
    for _ in range(ticks):
        env._scenario_tick(world, DT)
        sim.step(world.geometry, world.traffic, DT, world.frame)
        world.refresh_frame()
        world.ticks = world.ticks + 1
        world.time = world.time + DT
    return world


def _worlds(env_id: str, count: int, config: dict | None = None):
    """The env and the freshly reset worlds of seeds 0 .. count-1 (each logging its events)."""
    env = gym.make(env_id, config=config or {}).unwrapped
    worlds = []
    for seed in range(count):
        env.reset(seed=seed)
        worlds.append(env.world)
    return env, worlds


def _events(worlds: list[World], kind: str) -> list[dict]:
    return [ev for w in worlds for ev in w.log if ev["type"] == kind]


def test_spawn_returns_the_scenario_state():
    env = gym.make(CUT_IN).unwrapped
    env.reset(seed=0)
    spawn = env._spawn()
    assert isinstance(spawn, Spawn)
    n = spawn.traffic.n
    sc = spawn.scenario
    assert isinstance(sc, CutInState)
    assert all(v.shape == (n,) for v in dataclass_arrays(sc).values())
    assert not sc.pending[0] and sc.pending.any() and not sc.drifting.any()
    assert np.all(spawn.intentions == KEEP) and spawn.styles[0] == -1
    _, (world,) = _worlds(STOP_AND_GO, 1)
    sc = world.scenario
    assert isinstance(sc, StopAndGoState) and not sc.wave_maker[0] and sc.wave_maker.any()
    assert np.all((sc.cooldown >= 0) & (sc.cooldown < StopAndGoEnv.COOLDOWN))


def test_cut_ins_drift_then_commit_within_the_documented_ranges():
    env, worlds = _worlds(CUT_IN, 8)
    for w in worlds:
        _run(env, w, 150)
    drifts, commits = _events(worlds, "cut_in_drift"), _events(worlds, "cut_in")
    assert drifts and commits and len(drifts) >= len(commits)
    lo, hi = env.config["cut_in_gap"]
    assert all(lo < ev["gap"] < hi and 0.5 <= ev["duration"] <= 2.0 for ev in drifts)
    assert all(0.0 < ev["gap"] < hi + 10.0 for ev in commits)
    for w in worlds:  # each driver tries at most once; mobil back only after the attempt
        starts = [ev["vehicle"] for ev in w.log if ev["type"] == "cut_in_drift"]
        assert len(starts) == len(set(starts))
        assert not np.any(w.scenario.pending[starts])
        ends = [ev["vehicle"] for ev in w.log if ev["type"] in ("cut_in", "cut_in_abandoned")]
        assert len(ends) == len(set(ends)) and set(ends) <= set(starts)


def test_cut_in_without_drift_commits_at_once_with_the_configured_gap():
    env, worlds = _worlds(CUT_IN, 8, {"cut_in_drift": [0.0, 0.0], "cut_in_gap": [5.0, 10.0]})
    for w in worlds:
        _run(env, w, 100)
        assert not w.scenario.drifting.any()
    commits = _events(worlds, "cut_in")
    assert commits and all(5.0 < ev["gap"] < 10.0 for ev in commits)
    assert not _events(worlds, "cut_in_drift") and not _events(worlds, "cut_in_abandoned")


def test_no_cut_in_drivers_no_cut_ins():
    env, worlds = _worlds(CUT_IN, 3, {"cut_in_rate": 0.0})
    for w in worlds:
        _run(env, w, 100)
        assert not w.log and np.all(w.intentions == KEEP)


def test_hard_brakes_of_wave_makers_within_the_documented_ranges():
    env, worlds = _worlds(STOP_AND_GO, 6)
    brakes, durations = [], []
    for w in worlds:
        makers = w.scenario.wave_maker.copy()
        for _ in range(200):
            before = w.scenario.brake_left.copy()
            _run(env, w, 1)
            durations.extend(w.scenario.brake_left[w.scenario.brake_left > before])  # as drawn
        brakes += w.log
        assert all(makers[ev["vehicle"]] for ev in w.log)
        times = {}
        for ev in w.log:  # at least COOLDOWN apart per vehicle
            assert ev["time"] - times.get(ev["vehicle"], -np.inf) >= StopAndGoEnv.COOLDOWN - 1e-9
            times[ev["vehicle"]] = ev["time"]
    decel, durations = np.array([ev["decel"] for ev in brakes]), np.array(durations)
    assert len(brakes) >= 10 and np.all((decel >= 4.0) & (decel <= 6.0)) and np.ptp(decel) > 1.0
    assert np.all((durations >= 1.5) & (durations <= 3.0)) and np.ptp(durations) > 0.75
    assert len(durations) == len(decel) and abs(np.corrcoef(decel, durations)[0, 1]) < 0.9


@pytest.mark.parametrize("env_id,config", [(CUT_IN, {"cut_in_rate": 1.0}),
                                           (STOP_AND_GO, {"braking_rate": 0.5})])
def test_a_padded_batch_of_worlds_evolves_as_each_world_alone(env_id, config):
    env, alone = _worlds(env_id, 8, config)
    assert len({int(w.ego_lane) for w in alone}) > 1
    pad = 3
    n = alone[0].traffic.n
    batch = _stack([_pad(copy.deepcopy(w), n + pad) for w in alone])
    batch.log = None
    for w in alone:
        _run(env, w, 100)
    _run(env, batch, 100)
    assert sum(len(w.log) > 0 for w in alone) >= 4  # events happened in several worlds
    for k, w in enumerate(alone):
        for name, v in dataclass_arrays(w.traffic).items():
            got = getattr(batch.traffic, name)[k, :n]
            assert np.array_equal(got, v, equal_nan=True), name
        for name, v in dataclass_arrays(w.scenario).items():
            assert np.array_equal(getattr(batch.scenario, name)[k, :n], v), name
            assert not np.any(getattr(batch.scenario, name)[k, n:]), name  # padding inert
        assert np.array_equal(batch.intentions[k, :n], w.intentions)
    assert not np.any(batch.traffic.active[:, n:])

