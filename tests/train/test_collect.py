import json

import gymnasium as gym
import minari
import numpy as np
import pytest

import epsilon_gym
from epsilon_gym.agents import make_agent, register_agent
from epsilon_gym.cli import main as cli_main
from epsilon_gym.train.collect import RECORDED_INFO_KEYS, CollectSpec, collect, default_dataset_id
from epsilon_gym.train.datasets import find_dataset_dir, load_dataset, to_demonstrations

from .conftest import ENV, TINY, FlakyIdm

DATASET_ID = "epsilon_gym/highway/idm-v0"


def _rollout(seed):
    """idm directly on the env: the episode collect should have recorded."""
    env = gym.make(ENV, config=TINY)
    agent = make_agent("idm")
    obs, info = env.reset(seed=seed)
    agent.reset(env, seed=seed)
    observations, actions = [obs], []
    while True:
        a = agent.act(obs, info)
        obs, _, term, trunc, info = env.step(a)
        observations.append(obs)
        actions.append(a)
        if term or trunc:
            return np.array(observations), np.array(actions)


def test_dataset_loads_back_with_minari(tiny_root, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tiny_root))
    ds = minari.load_dataset(DATASET_ID)
    assert ds.total_episodes == 3
    env = gym.make(ENV, config=TINY)
    assert ds.observation_space == env.observation_space
    assert ds.action_space == env.action_space
    seeds = [m["seed"] for m in ds.storage.get_episode_metadata(range(3))]
    assert seeds == [0, 1, 2]
    total = 0
    for ep, seed in zip(ds.iterate_episodes(), seeds, strict=True):
        obs, acts = _rollout(seed)
        assert len(ep.actions) == len(acts) and len(ep.observations) == len(acts) + 1
        np.testing.assert_array_equal(ep.actions, acts)
        np.testing.assert_allclose(ep.observations, obs)
        assert ep.truncations[-1] or ep.terminations[-1]
        assert set(RECORDED_INFO_KEYS) <= set(ep.infos)
        assert any(k.startswith("reward_") for k in ep.infos)
        assert all(len(v) == len(acts) + 1 for v in ep.infos.values())
        total += len(acts)
    assert ds.total_steps == total
    rebuilt = ds.recover_environment()
    assert rebuilt.spec.id == ENV
    assert rebuilt.unwrapped.config["duration"] == 3
    assert list(minari.list_local_datasets()) == [DATASET_ID]  # work dirs are hidden


def test_dataset_metadata_is_complete_and_its_own(tiny_root, monkeypatch):
    from epsilon_gym.agents.episode import make_env, run_episode

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tiny_root))
    ds = minari.load_dataset(DATASET_ID)
    meta = ds.storage.metadata
    # reference scores: the random agent's and the expert's mean return on the same seeds
    env = make_env(ENV, TINY)
    low = np.mean([run_episode(env, make_agent("random"), s).episode_return for s in range(3)])
    high = np.mean([ep.rewards.sum() for ep in ds.iterate_episodes()])
    assert meta["ref_min_score"] == pytest.approx(low)
    assert meta["ref_max_score"] == pytest.approx(high)
    assert low != pytest.approx(high)
    np.testing.assert_allclose(minari.get_normalized_score(ds, np.array([low, high])), [0, 1])
    rebuilt = ds.recover_environment(eval_env=True)
    assert rebuilt.spec.id == ENV and rebuilt.unwrapped.config["duration"] == 3
    assert meta["requirements"] == [f"epsilon-gym=={epsilon_gym.__version__}"]
    assert meta["dataset_id"] == DATASET_ID
    assert "combined_datasets" not in meta and "code_permalink" not in meta
    assert "chunk-v0" not in json.dumps({k: str(v) for k, v in meta.items()})  # chunk ids


def test_missing_minari_names_python_3_11(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "minari" else real(name, *a))
    with pytest.raises(ModuleNotFoundError, match=r"Python >= 3\.11"):
        CollectSpec(agent="idm", env_id=ENV, episodes=1)


def test_dataset_finders(tiny_root):
    data_dir = find_dataset_dir(tiny_root)
    assert data_dir == tiny_root / DATASET_ID / "data"
    assert find_dataset_dir(tiny_root / DATASET_ID) == data_dir
    demos = to_demonstrations(load_dataset(tiny_root))
    assert demos.episodes == 3 and demos.obs.shape[1:] == (7, 7)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        find_dataset_dir(tiny_root / "nope")
    with pytest.raises(FileNotFoundError, match="no Minari dataset"):
        find_dataset_dir(tiny_root / "epsilon_gym" / "highway" / "..", "other-v0")


def test_parallel_workers_match_serial(tiny_root, tmp_path):
    spec = CollectSpec(agent="idm", env_id=ENV, episodes=2, seed=0, env_config=TINY, chunk_size=1)
    collect(spec, tmp_path, workers=2, progress=False)
    par = to_demonstrations(load_dataset(tmp_path))
    ser = to_demonstrations(load_dataset(tiny_root), max_episodes=2)
    np.testing.assert_array_equal(par.acts, ser.acts)
    np.testing.assert_allclose(par.obs, ser.obs)
    assert not (tmp_path / ".epsilon_gym_collect").exists()  # work dir cleaned up


def test_interrupted_collection_resumes_without_duplicates(tmp_path):
    register_agent("flaky-idm", FlakyIdm)
    spec = CollectSpec(agent="flaky-idm", env_id=ENV, episodes=5, seed=10, env_config=TINY,
                       chunk_size=2)
    FlakyIdm.FAIL_SEEDS, FlakyIdm.EPISODES = {13}, []
    with pytest.raises(KeyboardInterrupt):
        collect(spec, tmp_path, progress=False)
    assert FlakyIdm.EPISODES == [10, 11, 12, 13]  # chunk 0 finished, chunk 1 interrupted
    with pytest.raises(ValueError, match="--resume"):
        collect(spec, tmp_path, progress=False)
    other = CollectSpec(agent="flaky-idm", env_id=ENV, episodes=5, seed=11, env_config=TINY,
                        chunk_size=2)
    with pytest.raises(ValueError, match="seed"):
        collect(other, tmp_path, resume=True, progress=False)
    FlakyIdm.FAIL_SEEDS, FlakyIdm.EPISODES = set(), []
    path = collect(spec, tmp_path, resume=True, progress=False)
    assert FlakyIdm.EPISODES == [12, 13, 14]  # chunk 0 kept, not re-recorded
    ds = load_dataset(path)
    seeds = [m["seed"] for m in ds.storage.get_episode_metadata(range(ds.total_episodes))]
    assert seeds == [10, 11, 12, 13, 14]
    assert json.loads((path / "collect_stats.json").read_text())["recorded_now"] == 3
    with pytest.raises(ValueError, match="already exists"):
        collect(spec, tmp_path, progress=False)


def test_collect_cli_and_errors(tmp_path, capsys):
    rc = cli_main(["collect", "--agent", "idm", "--episodes", "1", "--out", str(tmp_path),
                   "--env-config", json.dumps(TINY), "--no-progress", "--dataset-id",
                   "tests/one-v0"])
    assert rc == 0 and "1 episodes" in capsys.readouterr().out
    assert load_dataset(tmp_path, "tests/one-v0").total_episodes == 1
    rc = cli_main(["collect", "--env", "nope/Env-v0", "--episodes", "1", "--out", str(tmp_path)])
    assert rc == 2 and "unknown env id" in capsys.readouterr().err
    rc = cli_main(["collect", "--episodes", "1", "--out", str(tmp_path),
                   "--env-config", '{"bad": 1}'])
    assert rc == 2 and "unknown config key" in capsys.readouterr().err
    assert default_dataset_id("epsilon_gym/CutIn-v0", "eudm+ssc") == "epsilon_gym/cutin/eudm-ssc-v0"
    assert epsilon_gym.ENV_IDS


def test_killed_collect_process_resumes(tmp_path):
    """A real SIGKILL of `epsilon-gym collect` mid-run, then --resume."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [sys.executable, "-m", "epsilon_gym.cli", "collect", "--agent", "idm", "--episodes", "12",
           "--chunk-size", "1", "--out", str(tmp_path), "--env-config", '{"duration": 10}',
           "--no-progress"]
    proc = subprocess.Popen(cmd)
    work = tmp_path / ".epsilon_gym_collect" / "epsilon_gym__highway__idm-v0"
    deadline = time.time() + 120
    while len(list(work.glob("chunk-*"))) < 2 and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    kept = sorted(p.name for p in work.glob("chunk-*"))
    assert 2 <= len(kept) < 12
    assert subprocess.run(cmd + ["--resume"]).returncode == 0
    ds = load_dataset(tmp_path)
    seeds = [m["seed"] for m in ds.storage.get_episode_metadata(range(ds.total_episodes))]
    assert seeds == list(range(12))


class _ContinuousZero:
    """Declares its own env config, as eudm+ssc does (continuous actions, 10 Hz)."""

    env_config = {"action": {"type": "continuous"}, "policy_frequency": 10}

    def reset(self, env, seed=None):
        self.space = env.action_space

    def act(self, observation, info):
        return np.zeros(self.space.shape, dtype=self.space.dtype)


def test_collect_merges_the_agents_env_config(tmp_path):
    register_agent("test-continuous-zero", _ContinuousZero)
    path = collect(CollectSpec("test-continuous-zero", ENV, episodes=1,
                               env_config={"duration": 1.0}), tmp_path, progress=False)
    ds = load_dataset(path)
    ep = next(ds.iterate_episodes())
    assert ds.action_space.shape == (2,)
    assert len(ep.actions) == 10  # 1 s at 10 Hz
    assert ds.recover_environment().unwrapped.config["policy_frequency"] == 10
