"""``Sb3VecEnv``: SB3's VecEnv semantics over a NEXT_STEP gymnasium vector env (the native one
and gymnasium's sync one), checked against SB3's DummyVecEnv of single envs; PPO trains on it;
per-world expert labels; the ``train --n-envs/--vec`` options."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, VecCheckNan, VecMonitor

from epsilon_gym.train.common import EnvFactory
from epsilon_gym.train.expert import EXPERT_KEY
from epsilon_gym.train.vec_env import (
    Sb3VecEnv,
    VecExpertLabels,
    make_sb3_vec_env,
    native_vec_env,
    unbatch_infos,
)

ENV = "epsilon_gym/Highway-v0"
TINY = {"duration": 3}  # 6 policy steps


def _vec(kind: str, n: int, config: dict = TINY) -> Sb3VecEnv:
    if kind == "sync":
        return Sb3VecEnv(gym.make_vec(ENV, num_envs=n, vectorization_mode="sync", config=config))
    return Sb3VecEnv(native_vec_env(ENV, config, n))


def _same(a, b, what: str) -> None:
    if isinstance(a, dict):
        assert set(a) == set(b), what
        for k in a:
            _same(a[k], b[k], f"{what}.{k}")
    else:
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=what)


def _without_action(info: dict) -> dict:
    return {k: v for k, v in info.items() if k != "action"}


@pytest.mark.parametrize("kind", ["sync", "native"])
def test_steps_like_sb3_dummy_vec_env_of_single_envs(kind):
    n, seed = 3, 7
    ours = _vec(kind, n)
    ref = DummyVecEnv([EnvFactory(ENV, TINY, monitor=False)] * n)
    try:
        assert ours.seed(seed) == ref.seed(seed) == [7, 8, 9]
        _same(ours.reset(), ref.reset(), "reset obs")
        for i in range(n):
            _same(_without_action(ours.reset_infos[i]), _without_action(ref.reset_infos[i]),
                  f"reset info {i}")
        rng = np.random.default_rng(0)
        dones_seen = 0
        for t in range(14):  # two episode ends (6 steps each) and a bit
            actions = rng.integers(0, 9, size=n)
            obs, rew, done, infos = ours.step(actions)
            r_obs, r_rew, r_done, r_infos = ref.step(actions)
            _same(obs, r_obs, f"obs step {t}")
            _same(rew, r_rew, f"reward step {t}")
            _same(done, r_done, f"done step {t}")
            assert rew.dtype == np.float32 and done.dtype == bool
            for i in range(n):
                assert ("terminal_observation" in infos[i]) == bool(done[i]), (t, i)
                _same(_without_action(infos[i]), _without_action(r_infos[i]), f"info {t} {i}")
                if done[i]:
                    _same(_without_action(ours.reset_infos[i]),
                          _without_action(ref.reset_infos[i]), f"reset info {t} {i}")
            dones_seen += int(done.sum())
        assert dones_seen >= 2 * n
    finally:
        ours.close()
        ref.close()


def test_terminal_observation_is_the_last_obs_and_the_next_obs_a_reset_obs():
    """Lockstep with the raw NEXT_STEP vector env: its done step's obs is our
    terminal_observation, and its autoreset step's obs is what we returned on the done step."""
    n = 2
    raw = native_vec_env(ENV, TINY, n)
    ours = _vec("native", n)
    try:
        raw.reset(seed=3)
        ours.seed(3)
        ours.reset()
        keep = np.full(n, 4)  # keep lane, decelerate: no crash within 6 steps
        for t in range(6):
            r_obs, _, r_term, r_trunc, _ = raw.step(keep)
            obs, _, done, infos = ours.step(keep)
            assert np.array_equal(done, r_term | r_trunc)
            if t < 5:
                assert not done.any() and np.array_equal(obs, r_obs)
                assert all("terminal_observation" not in i for i in infos)
        assert done.all() and all(i["TimeLimit.truncated"] for i in infos)
        for i in range(n):
            np.testing.assert_array_equal(infos[i]["terminal_observation"], r_obs[i])
        r_next, r_rew, _, _, _ = raw.step(keep)  # the raw env resets the worlds now
        assert not r_rew.any()
        np.testing.assert_array_equal(obs, r_next)
        assert not np.array_equal(obs, r_obs)
    finally:
        raw.close()
        ours.close()


def test_ppo_learns_through_vec_monitor_and_vec_check_nan():
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    venv = VecCheckNan(make_sb3_vec_env(ENV, TINY, 8, seed=0), raise_exception=True)
    assert isinstance(venv.venv, VecMonitor) and isinstance(venv.unwrapped, Sb3VecEnv)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.set_logger(Logger(None, []))  # no SB3-* folder in the temp dir
    model.learn(256)
    assert model.num_timesteps == 256
    assert len(model.ep_info_buffer) >= 8  # VecMonitor's info["episode"] reached SB3
    assert {"r", "l", "t"} <= set(model.ep_info_buffer[0])
    from stable_baselines3.common.evaluation import evaluate_policy

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "not wrapped with a Monitor" warning
        returns, lengths = evaluate_policy(model, venv, n_eval_episodes=8,
                                           return_episode_rewards=True)
    assert len(returns) == 8 and all(0 < n <= 6 for n in lengths)
    venv.close()


CRASHY = {"duration": 5, "vehicles_density": 3.0}  # 10 policy steps; crashes from step 2 on


def test_ppo_on_the_native_vec_env_ends_with_the_parameters_of_ppo_on_dummy_vec_env(tmp_path):
    """``train ppo --vec native`` and ``--vec dummy`` (SB3's DummyVecEnv of single envs seeded
    s..s+3; SubprocVecEnv runs the same envs in workers) give bit-identical policies after two
    PPO updates whose rollouts hold crashes and time-limit truncations (the bootstrap from
    ``terminal_observation``), and the same episode log."""
    import torch
    from stable_baselines3 import PPO

    from epsilon_gym.train.config import resolve
    from epsilon_gym.train.rl import model_kwargs, run_rl

    models, logs = {}, {}
    for kind in ("native", "dummy"):
        user = {"n_envs": 4, "n_steps": 16, "vec_env": kind, "env_config": CRASHY,
                "checkpoint_freq": 10**6}
        cfg = resolve("ppo", ENV, user, {"n_timesteps": 2 * 16 * 4})
        m = run_rl("ppo", ENV, cfg, tmp_path / kind, seed=3, progress=False)
        assert m["timesteps"] == 128 and m["vec_env"] == kind
        models[kind] = PPO.load(tmp_path / kind / "model.zip", device="cpu")
        logs[kind] = [json.loads(x)
                      for x in (tmp_path / kind / "episodes.jsonl").read_text().splitlines()]
    ours, ref = models["native"].policy.state_dict(), models["dummy"].policy.state_dict()
    assert list(ours) == list(ref)
    for name in ours:
        assert torch.equal(ours[name], ref[name]), name
    venv = make_sb3_vec_env(ENV, CRASHY, 4)
    init = PPO(env=venv, seed=3, device="cpu", **model_kwargs("ppo", cfg)).policy.state_dict()
    venv.close()
    assert all(init[k].shape == ours[k].shape for k in ours)
    assert not any(torch.equal(init[k], ours[k]) for k in ours if k.endswith("weight"))
    rows, ref_rows = logs["native"], logs["dummy"]
    assert [(r["timesteps"], r["length"], r["success"]) for r in rows] == \
        [(r["timesteps"], r["length"], r["success"]) for r in ref_rows]
    # Monitor rounds returns to 6 decimals, VecMonitor keeps the float32 sum
    np.testing.assert_allclose([r["return"] for r in rows], [r["return"] for r in ref_rows],
                               rtol=0, atol=1e-5)
    assert any(not r["success"] for r in rows) and any(r["success"] for r in rows)
    assert any(r["timesteps"] < 128 and r["length"] < 10 for r in rows)


def test_the_scale_recipe_overrides_only_the_rollout_and_update_shape():
    from pathlib import Path

    import epsilon_gym.train
    from epsilon_gym.train.config import load_user_config, resolve

    path = Path(epsilon_gym.train.__file__).parent / "hyperparams" / "ppo_scale.yml"
    recipe = load_user_config(str(path))
    base = resolve("ppo", ENV)
    cfg = resolve("ppo", ENV, recipe)
    assert cfg["n_timesteps"] == 1_000_000 and cfg["vec_env"] == "native"
    assert cfg["n_envs"] * cfg["n_steps"] % cfg["batch_size"] == 0
    assert {k for k in cfg if cfg[k] != base[k]} == set(recipe) - {"vec_env"}
    assert (base["n_envs"], base["n_steps"], base["batch_size"], base["n_epochs"]) == \
        (2, 256, 64, 10)


def test_attributes_methods_seeds_and_options():
    native, sync = _vec("native", 2), _vec("sync", 2)
    try:
        config = native.get_attr("config")
        assert len(config) == 2 and config[0] is config[1] and config[0]["duration"] == 3
        assert [c["duration"] for c in sync.get_attr("config")] == [3, 3]
        assert native.env_is_wrapped(gym.Wrapper) == [False, False]
        assert sync.env_is_wrapped(gym.wrappers.OrderEnforcing) == [True, True]
        with pytest.raises(NotImplementedError, match="one batch"):
            native.env_method("reset")
        with pytest.raises(NotImplementedError, match="per_world=True"):
            native.world_envs()
        assert len(sync.world_envs()) == 2
        assert len(sync.env_method("get_wrapper_attr", "spec", indices=[1])) == 1
        native.set_attr("marker", 5)
        assert native.get_attr("marker", indices=[1]) == [5]
        with pytest.raises(NotImplementedError, match="indices=None"):
            native.set_attr("marker", 6, indices=[0])
        sync.set_attr("marker", 7, indices=[0])
        assert sync.get_attr("marker", indices=0) == [7]
        native.seed(11)
        first = native.reset()
        np.testing.assert_array_equal(first, native_vec_env(ENV, TINY, 2).reset(seed=11)[0])
        native.set_options([{"a": 1}, {"a": 2}])
        with pytest.raises(ValueError, match="one options dict"):
            native.reset()
    finally:
        native.close()
        sync.close()


def test_bad_vector_envs_are_refused():
    from gymnasium.vector import AutoresetMode

    same_step = gym.make_vec(ENV, num_envs=2, vectorization_mode="sync", config=TINY,
                             vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP})
    with pytest.raises(ValueError, match="autoreset_mode"):
        Sb3VecEnv(same_step)
    with pytest.raises(ValueError, match="gymnasium VectorEnv"):
        Sb3VecEnv(gym.make(ENV))
    with pytest.raises(ValueError, match="num_envs"):
        native_vec_env(ENV, TINY, 0)


def test_unbatch_infos_keeps_masked_keys_nested_dicts_and_rows():
    infos = {"a": np.array([1.0, 2.0]), "_a": np.array([True, True]),
             "b": np.array([3, 4]), "_b": np.array([False, True]),
             "v": np.array([[1, 2], [3, 4]]), "_v": np.array([True, True]),
             "d": {"x": np.array([True, False]), "_x": np.array([True, True])},
             "_d": np.array([True, True])}
    got = unbatch_infos(infos, 2)
    assert got[0]["a"] == 1.0 and isinstance(got[0]["a"], float) and "b" not in got[0]
    assert got[1]["b"] == 4 and got[1]["d"] == {"x": False}
    np.testing.assert_array_equal(got[1]["v"], [3, 4])
    assert unbatch_infos({}, 3) == [{}, {}, {}]
    picked = unbatch_infos(infos, 2, [1])
    assert len(picked) == 1 and picked[0]["b"] == 4 and picked[0]["d"] == {"x": False}
    swapped = unbatch_infos(infos, 2, [1, 0])
    assert swapped[1]["a"] == 1.0 and "b" not in swapped[1] and swapped[1]["d"] == {"x": True}
    np.testing.assert_array_equal(swapped[0]["v"], [3, 4])


def test_per_world_expert_labels_match_the_expert_wrapper():
    n, seed = 2, 5
    ours = make_sb3_vec_env(ENV, TINY, n, seed=seed, monitor=False, expert="idm")
    ref = DummyVecEnv([EnvFactory(ENV, TINY, expert="idm", monitor=False)] * n)
    ref.seed(seed)
    try:
        assert isinstance(ours, VecExpertLabels)
        ours.reset()
        ref.reset()
        assert [r[EXPERT_KEY] for r in ours.reset_infos] == [r[EXPERT_KEY]
                                                             for r in ref.reset_infos]
        for t in range(8):  # across the autoreset after step 6
            actions = np.full(n, 4)
            _, _, done, infos = ours.step(actions)
            _, _, r_done, r_infos = ref.step(actions)
            assert np.array_equal(done, r_done)
            for i in range(n):
                want = ref.reset_infos[i] if done[i] else r_infos[i]
                got = ours.reset_infos[i] if done[i] else infos[i]
                assert got[EXPERT_KEY] == want[EXPERT_KEY], (t, i)
                assert infos[i][EXPERT_KEY] == r_infos[i][EXPERT_KEY]
    finally:
        ours.close()
        ref.close()


def test_train_cli_runs_ppo_on_the_native_vec_env(tmp_path, capsys):
    import yaml

    from epsilon_gym.cli import main

    hp = tmp_path / "hp.yml"
    hp.write_text(yaml.safe_dump({"n_steps": 32, "batch_size": 64, "n_epochs": 1,
                                  "checkpoint_freq": 128, "env_config": TINY}))
    out = tmp_path / "ppo"
    assert main(["train", "ppo", "--env", ENV, "--out", str(out), "--hyperparams", str(hp),
                 "--timesteps", "128", "--n-envs", "4", "--no-progress"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["n_envs"] == 4 and metrics["timesteps"] == 128
    assert metrics["vec_env"] == "native"
    assert metrics["rollout_s"] > 0 and metrics["update_s"] > 0
    assert metrics["rollout_s"] + metrics["update_s"] <= metrics["wall_time_s"] + 0.1
    assert yaml.safe_load((out / "config.yml").read_text())["vec_env"] == "native"
    rows = [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(rows) >= 4 and all(r["length"] <= 6 for r in rows)
    assert all(r["length"] == 6 for r in rows if r["success"])
    capsys.readouterr()
    assert main(["train", "bc", "--out", str(tmp_path / "bc"), "--vec", "native"]) == 2
    assert "--vec does not apply to bc" in capsys.readouterr().err
    assert main(["train", "ppo", "--out", str(tmp_path / "x"), "--n-envs", "0"]) == 2
    assert "--n-envs must be >= 1" in capsys.readouterr().err


def test_dagger_rolls_out_on_the_native_vec_env(tmp_path):
    from epsilon_gym.train.common import env_spaces
    from epsilon_gym.train.config import resolve
    from epsilon_gym.train.dagger import run_dagger

    cfg = resolve("dagger", ENV, {"expert": "idm", "rounds": 1, "initial_episodes": 0,
                                  "episodes_per_round": 3, "n_envs": 2, "env_config": TINY,
                                  "bc": {"epochs": 2}})
    assert cfg["vec_env"] == "native"
    obs_space, act_space = env_spaces(ENV, TINY)
    metrics = run_dagger(ENV, cfg, tmp_path, None, obs_space, act_space, progress=False)
    row = metrics["history"][1]
    assert row["rollout_episodes"] >= 3 and row["new_labels"] >= 3 * 5
    with np.load(tmp_path / "dagger" / "data.npz") as z:
        assert set(np.unique(z["acts"])) <= set(range(9))


def test_sac_trains_on_continuous_actions_in_the_native_vec_env(tmp_path):
    from epsilon_gym.train.config import resolve
    from epsilon_gym.train.rl import run_rl

    env_config = {**TINY, "action": {"type": "continuous"}}
    user = {"n_envs": 2, "checkpoint_freq": 64, "env_config": env_config, "learning_starts": 16,
            "buffer_size": 500, "batch_size": 16, "policy_kwargs": {"net_arch": [32, 32]}}
    m = run_rl("sac", ENV, resolve("sac", ENV, user, {"n_timesteps": 64}), tmp_path,
               progress=False)
    assert m["timesteps"] == 64 and m["n_envs"] == 2
    assert (tmp_path / "episodes.jsonl").read_text().count("\n") >= 2
