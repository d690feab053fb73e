"""highway-env's objects (env.vehicle, env.road.vehicles) read the traffic arrays; the inherited
highway-env methods work on the arrays or raise a clear error; headless rendering is quiet."""

import os
import stat
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import epsilon_gym  # noqa: F401  (registers the envs)
from epsilon_gym.envs.base import ensure_xdg_runtime_dir

HIGHWAY = "epsilon_gym/Highway-v0"


def _env(**config):
    env = gym.make(HIGHWAY, config={"duration": 20, **config})
    env.reset(seed=3)
    return env


def test_vehicles_are_current_without_rendering():
    env = _env()
    u = env.unwrapped
    ego = u.vehicle
    spawn = ego.position.copy()
    for _ in range(10):
        env.step(1)
    tr = u.traffic
    assert u.viewer is None
    assert np.array_equal(ego.position, [tr.x[0], tr.y[0]])
    assert ego.position[0] > spawn[0] + 50.0
    assert ego is u.vehicle and u.vehicle is u.road.vehicles[0]
    assert ego.speed == pytest.approx(float(tr.speed[0]))
    assert ego.heading == pytest.approx(float(tr.heading[0]))
    assert ego.lane_index[2] == int(tr.lane[0])
    vehicles = u.road.vehicles
    active = np.flatnonzero(tr.active)
    assert [v.index for v in vehicles] == list(active)
    assert np.array_equal(np.array([v.position for v in vehicles]),
                          np.stack([tr.x[active], tr.y[active]], axis=1))
    assert [v.speed for v in vehicles] == pytest.approx(list(tr.speed[active]))
    close = u.road.close_vehicles_to(ego, 60.0, see_behind=True, sort=False)
    assert ego not in close
    dist = np.hypot(tr.x - tr.x[0], tr.y - tr.y[0])
    assert sorted(v.index for v in close) == sorted(
        int(i) for i in active if i != 0 and dist[i] < 60.0)


def test_vehicle_objects_are_read_only():
    u = _env().unwrapped
    with pytest.raises(AttributeError, match=r"env\.traffic\.speed\[0\]"):
        u.vehicle.speed = 30.0
    with pytest.raises(AttributeError, match="cannot be assigned"):
        u.road.vehicles = [u.vehicle]
    with pytest.raises(NotImplementedError, match="env.step"):
        u.road.step(0.1)


def test_crashed_flag_after_a_collision():
    env = _env(action={"type": "continuous"}, initial_lane_id=1)
    u = env.unwrapped
    tr = u.traffic
    other = int(np.flatnonzero(tr.active)[1])
    tr.x[other], tr.y[other], tr.heading[other] = tr.x[0] + 8.0, tr.y[0], 0.0
    tr.speed[other] = 0.0
    assert not u.vehicle.crashed
    for _ in range(10):
        info = env.step(np.array([1.0, 0.0]))[-1]
        if info["crashed"]:
            break
    assert info["crashed"]
    assert u.vehicle.crashed and u.road.vehicles[0].crashed
    assert u.vehicle.color is None  # highway-env draws it red


def test_get_available_actions():
    u = _env(initial_lane_id=0).unwrapped  # the leftmost lane: no LEFT
    assert u.get_available_actions() == [0, 1, 2, 6, 7, 8]
    env = _env(initial_lane_id=0, action={"type": "meta"})
    u = env.unwrapped
    assert u.get_available_actions() == [1, 2, 3, 4]
    for _ in range(3):
        env.step(3)  # FASTER up to the highest target speed
    assert 3 not in u.get_available_actions() and 4 in u.get_available_actions()
    # DiscreteMetaAction with one axis: (SLOWER, IDLE, FASTER) or (LANE_LEFT, IDLE, LANE_RIGHT)
    u = _env(ego_speed=20.0, action={"type": "DiscreteMetaAction", "lateral": False}).unwrapped
    assert u.get_available_actions() == [1, 2]  # already at the lowest target speed
    u = _env(initial_lane_id=0, action={"type": "DiscreteMetaAction", "longitudinal": False})
    assert u.unwrapped.get_available_actions() == [1, 2]
    u = _env(action={"type": "continuous"}).unwrapped
    with pytest.raises(NotImplementedError, match="semantic, meta"):
        u.get_available_actions()


def test_simplify_deactivates_distant_vehicles_in_a_copy():
    env = _env()
    u = env.unwrapped
    before = u.traffic.x.copy()
    copy = u.simplify()
    tr = copy.traffic
    dist = np.hypot(tr.x - tr.x[0], tr.y - tr.y[0])
    assert np.array_equal(tr.active, u.traffic.active & (dist < u.PERCEPTION_DISTANCE))
    assert tr.active.sum() < u.traffic.active.sum()
    assert len(copy.road.vehicles) == int(tr.active.sum())
    assert copy.vehicle.env is copy
    copy.step(1)
    assert np.array_equal(u.traffic.x, before)  # the original is untouched
    assert copy.vehicle.position[0] > before[0]


def test_to_finite_mdp_says_why_not():
    with pytest.raises(NotImplementedError, match=r"epsilon_gym\.traffic\.sim"):
        _env().unwrapped.to_finite_mdp()


def test_private_runtime_dir_only_when_unset(monkeypatch):
    monkeypatch.setenv("XDG_RUNTIME_DIR", "/somewhere")
    ensure_xdg_runtime_dir()
    assert os.environ["XDG_RUNTIME_DIR"] == "/somewhere"
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    ensure_xdg_runtime_dir()
    path = os.environ["XDG_RUNTIME_DIR"]
    assert os.path.isdir(path) and stat.S_IMODE(os.stat(path).st_mode) == 0o700


RENDER_ONE_FRAME = """
import gymnasium as gym, numpy as np, epsilon_gym
env = gym.make("epsilon_gym/Highway-v0", render_mode="rgb_array")
env.reset(seed=0)
frame = env.render()
print(float(frame.mean()), float(frame.std()))
"""


def test_headless_render_prints_no_runtime_dir_error():
    env = {k: v for k, v in os.environ.items()
           if k not in ("XDG_RUNTIME_DIR", "SDL_VIDEODRIVER")}
    res = subprocess.run([sys.executable, "-c", RENDER_ONE_FRAME], env=env, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "XDG_RUNTIME_DIR" not in res.stderr + res.stdout
    mean, std = map(float, res.stdout.split()[-2:])
    assert mean > 40.0 and std > 10.0, res.stdout  # not a black frame
