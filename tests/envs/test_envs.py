import hashlib
import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import epsilon_gym
from epsilon_gym.agents import make_agent
from epsilon_gym.envs.info_keys import INFO_KEYS

ENV_IDS = list(epsilon_gym.ENV_IDS)
ACTION_TYPES = ["semantic", "meta", "continuous"]
SHORT = {"duration": 4}


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("action_type", ACTION_TYPES)
def test_env_checkers_pass(env_id, action_type):
    cfg = {"action": {"type": action_type}, **SHORT}
    env = gym.make(env_id, config=cfg)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(gym.make(env_id, config=cfg), warn=False)


def _rollout_digest(env_id: str, seed: int, steps: int = 12) -> str:
    env = gym.make(env_id, config={"perception_noise": {"position_std": 0.3, "speed_std": 0.2}})
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    h = hashlib.sha256(obs.tobytes())
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        scene = env.unwrapped.perceive()
        h.update(obs.tobytes())
        h.update(np.float64(r).tobytes())
        shown = {k: v for k, v in info.items() if k != "action"}
        h.update(json.dumps(shown, sort_keys=True, default=str).encode())
        h.update(scene.x.tobytes())
        if term or trunc:
            break
    return h.hexdigest()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_actions_same_episode(env_id):
    assert _rollout_digest(env_id, 7) == _rollout_digest(env_id, 7)
    assert _rollout_digest(env_id, 7) != _rollout_digest(env_id, 8)


def test_determinism_across_processes():
    code = ("import sys; sys.path.insert(0, 'tests/envs'); from test_envs import _rollout_digest; "
            "print(_rollout_digest('epsilon_gym/CutIn-v0', 3))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == _rollout_digest("epsilon_gym/CutIn-v0", 3)


def test_info_has_every_key_at_reset_and_step():
    env = gym.make("epsilon_gym/Highway-v0")
    _, info = env.reset(seed=0)
    assert tuple(info) == INFO_KEYS
    _, _, _, _, info = env.step(1)
    assert tuple(info) == INFO_KEYS
    assert info["progress"] > 0 and info["speed"] > 0


def _run(env_id, agent_name, seed, config=None):
    env = gym.make(env_id, config=config or {})
    agent = make_agent(agent_name)
    obs, info = env.reset(seed=seed)
    agent.reset(env, seed)
    infos = [info]
    while True:
        obs, _, term, trunc, info = env.step(agent.act(obs, info))
        infos.append(info)
        if term or trunc:
            return env.unwrapped, infos


def test_cut_in_happens_in_cutin_env():
    cut_ins, drifts = [], []
    for seed in range(6):
        u, _ = _run("epsilon_gym/CutIn-v0", "idm", seed)
        for ev in u.events:
            if ev["type"] == "cut_in_drift":
                drifts.append(ev)
                assert 3.0 < ev["gap"] < 15.0 and 0.5 <= ev["duration"] <= 2.0
            if ev["type"] == "cut_in":  # after the drift: the ego is still behind, not far
                cut_ins.append(ev)
                assert 0.0 < ev["gap"] < 25.0
    assert len(cut_ins) >= 3 and len(drifts) >= len(cut_ins)
    # without a drift phase the cut-in starts at once, with the configured gap
    u, _ = _run("epsilon_gym/CutIn-v0", "idm", 0,
                {"cut_in_drift": [0.0, 0.0], "cut_in_gap": [5.0, 10.0]})
    evs = [ev for ev in u.events if ev["type"].startswith("cut_in")]
    assert evs and all(ev["type"] == "cut_in" and 5.0 < ev["gap"] < 10.0 for ev in evs)
    # no cut-ins without cut-in drivers
    u, _ = _run("epsilon_gym/CutIn-v0", "idm", 0, {"cut_in_rate": 0.0})
    assert not any(ev["type"] == "cut_in" for ev in u.events)


def test_cut_in_vehicle_enters_ego_lane():
    env = gym.make("epsilon_gym/CutIn-v0")
    agent = make_agent("idm")
    for seed in range(10):
        obs, info = env.reset(seed=seed)
        agent.reset(env, seed)
        u = env.unwrapped
        watched = None
        for _ in range(60):
            obs, _, term, trunc, info = env.step(agent.act(obs, info))
            if watched is None and u.events and u.events[-1]["type"] == "cut_in":
                watched = (u.events[-1]["vehicle"], u.ego_lane)
            if watched is not None and u._frame.nearest[watched[0]] == watched[1]:
                return
            if term or trunc:
                break
    pytest.fail("no cut-in vehicle reached the ego's lane in 10 episodes")


def test_cut_in_drift_is_slow_and_stays_in_lane():
    """During the drift the cutter moves toward the ego's lane at the drift speed (well below a
    lane change's ~1 m/s) without leaving its own lane; then it cuts in."""
    env = gym.make("epsilon_gym/CutIn-v0", config={"cut_in_drift": [1.5, 2.0],
                                                   "simulation_frequency": 10,
                                                   "policy_frequency": 10})
    agent = make_agent("idm")
    for seed in range(10):
        obs, info = env.reset(seed=seed)
        agent.reset(env, seed)
        u = env.unwrapped
        track, start = [], None
        for _ in range(300):
            obs, _, term, trunc, info = env.step(agent.act(obs, info))
            if start is None:
                ev = [e for e in u.events if e["type"] == "cut_in_drift"]
                if ev:
                    start = ev[0]
                    own, toward = int(u._frame.nearest[start["vehicle"]]), u.ego_lane
            elif u.time <= start["time"] + start["duration"]:
                i = start["vehicle"]
                track.append((u.time, float(u._frame.d[i, own]), int(u._frame.nearest[i])))
            if term or trunc or (start and u.time > start["time"] + start["duration"] + 0.5):
                break
        if len(track) > 10:
            t, d, lane = map(np.array, zip(*track, strict=True))
            side = 1.0 if u.geometry.left_ids[own] == toward else -1.0
            speed = side * np.diff(d[3:]) / np.diff(t[3:])  # after the heading settles
            assert np.all(lane == own)
            assert 0.1 < np.median(speed) < 0.6
            assert side * (d[-1] - d[0]) > 0.2
            return
    pytest.fail("no drifting cut-in driver in 10 episodes")


def test_ramp_vehicles_merge():
    merged = total = 0
    for seed in range(3):
        u, _ = _run("epsilon_gym/Merge-v0", "idm", seed)
        lanes = u._frame.nearest[u.ramp_vehicles]
        merged += int(np.sum(lanes < u.main_lanes_count))
        total += len(lanes)
    assert merged >= 0.8 * total


def test_hard_braking_waves_in_stop_and_go():
    env = gym.make("epsilon_gym/StopAndGo-v0")
    env.reset(seed=0)
    u = env.unwrapped
    follower_min_acc = 0.0
    makers = u.world.scenario.wave_maker
    for _ in range(60):
        env.step(4)  # keep lane, maintain
        follower_min_acc = min(follower_min_acc, float(u.traffic.accel[1:][~makers[1:]].min()))
    brakes = [e for e in u.events if e["type"] == "hard_brake"]
    assert len(brakes) >= 3 and all(e["decel"] >= 4.0 for e in brakes)
    assert follower_min_acc < -3.0  # followers who never brake on their own must react


def test_vehicles_spawn_behind_and_ahead():
    env = gym.make("epsilon_gym/Highway-v0")
    env.reset(seed=0)
    tr = env.unwrapped.traffic
    rel = tr.x[1:] - tr.x[0]
    assert (rel < -20).sum() >= 5 and (rel > 20).sum() >= 5


def test_render_gives_non_black_frame():
    env = gym.make("epsilon_gym/Merge-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(1)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3
    assert frame.mean() > 20 and frame.std() > 5


def test_perceive_is_noisy_but_hides_intentions():
    noise = {"position_std": 0.5, "speed_std": 0.5}
    env = gym.make("epsilon_gym/CutIn-v0", config={"perception_noise": noise})
    env.reset(seed=0)
    u = env.unwrapped
    scene = u.perceive()
    true = u.traffic
    err = scene.x - true.x[scene.ids]
    assert 0.2 < np.std(err) < 1.0
    assert scene is u.perceive()  # cached within the step
    assert not any(hasattr(scene, k) for k in ("intentions", "v0", "politeness", "styles"))


@pytest.mark.parametrize("bad, match", [
    ({"lanes_cout": 3}, "unknown config key"),
    ({"lanes_count": 1}, "lanes_count"),
    ({"vehicles_density": 0}, "vehicles_density"),
    ({"action": {"type": "joystick"}}, "action"),
    ({"observation": {"type": "kinematics", "vehicles_count": 0}}, "vehicles_count"),
    ({"driver_styles": {"reckless": 1.0}}, "driver_styles"),
    ({"perception_noise": {"position_std": -1}}, "position_std"),
    ({"simulation_frequency": 10, "policy_frequency": 3}, "multiple"),
    ({"initial_lane_id": 9}, "initial_lane_id"),
    ({"cut_in_rate": 2}, "cut_in_rate"),
    ({"cut_in_gap": [15, 3]}, "cut_in_gap"),
    ({"cut_in_drift": [-1, 1]}, "cut_in_drift"),
])
def test_bad_config_raises_value_error(bad, match):
    with pytest.raises(ValueError, match=match):
        gym.make("epsilon_gym/Highway-v0", config=bad)


def test_bad_actions_raise():
    env = gym.make("epsilon_gym/Highway-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="0..8"):
        env.step(12)


def test_ppo_trains_with_subproc_vec_env():
    """Subprocesses import the package through the "module:id" form of the env id."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = make_vec_env("epsilon_gym:epsilon_gym/Highway-v0", n_envs=2, seed=0,
                       vec_env_cls=SubprocVecEnv, env_kwargs={"config": {"duration": 5}})
    try:
        model = PPO("MlpPolicy", vec, n_steps=32, batch_size=32, n_epochs=1, seed=0, verbose=0)
        model.set_logger(Logger(None, []))  # no SB3-* folder in the temp dir
        model.learn(total_timesteps=128)
        assert model.num_timesteps >= 128
    finally:
        vec.close()


def test_continuous_ego_target_lane_follows_its_lane():
    """Under direct (continuous) control the perceived ego's target lane is the lane it is in,
    not the spawn lane."""
    env = gym.make("epsilon_gym/Highway-v0", config={"action": {"type": "continuous"},
                                                     "initial_lane_id": 1})
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(12):  # steer left until the ego is in lane 0, then one step straight on
        in_lane_0 = u.ego_lane == 0
        _, _, terminated, truncated, _ = env.step(
            np.array([0.0, 0.0 if in_lane_0 else -0.02], dtype=np.float32))
        assert not (terminated or truncated)
        if in_lane_0:
            break
    assert u.ego_lane == 0
    ego = u.perceive().ego
    assert ego.lane == 0 and ego.target_lane == 0
