"""collect under failure: resumes with another --episodes, corrupt chunks, failed starts, bad
--out paths (tiny idm episodes, fast)."""

import json

import pytest

from epsilon_gym.agents import register_agent
from epsilon_gym.train.collect import CollectSpec, collect
from epsilon_gym.train.datasets import load_dataset

from .conftest import ENV, TINY, FlakyIdm

WORK = ".epsilon_gym_collect/epsilon_gym__highway__flaky-idm-v0"


def _interrupted(tmp_path, episodes=5):
    """Collect seeds 0.. in chunks of 2, interrupted at seed 4: chunks 0 and 1 finished."""
    register_agent("flaky-idm", FlakyIdm)
    FlakyIdm.FAIL_SEEDS, FlakyIdm.EPISODES = {4}, []
    with pytest.raises(KeyboardInterrupt):
        collect(_spec(episodes), tmp_path, progress=False)
    FlakyIdm.FAIL_SEEDS, FlakyIdm.EPISODES = set(), []
    return tmp_path / WORK


def _spec(episodes):
    return CollectSpec(agent="flaky-idm", env_id=ENV, episodes=episodes, seed=0, env_config=TINY,
                       chunk_size=2)


def _seeds(path):
    ds = load_dataset(path)
    return [m["seed"] for m in ds.storage.get_episode_metadata(range(ds.total_episodes))]


def test_resume_with_other_episodes_gives_exactly_the_asked_seeds(tmp_path):
    _interrupted(tmp_path)
    with pytest.warns(UserWarning, match=r"chunk-00001 again: it holds seeds \[2, 3\], not \[2\]"):
        path = collect(_spec(3), tmp_path, resume=True, progress=False)
    assert _seeds(path) == [0, 1, 2]  # chunk 1 held seeds 2, 3: recorded again as [2]
    assert FlakyIdm.EPISODES == [2]
    meta = json.loads((path / "data" / "metadata.json").read_text())
    assert json.loads(meta["epsilon_gym_collect"])["episodes"] == 3


def test_a_corrupt_finished_chunk_is_named_and_recorded_again(tmp_path):
    work = _interrupted(tmp_path)
    for h5 in (work / "chunk-00000" / "data").rglob("*.hdf5"):
        h5.write_bytes(h5.read_bytes()[: h5.stat().st_size // 2])
    with pytest.warns(UserWarning, match=r"chunk-00000.*cannot be read"):
        path = collect(_spec(5), tmp_path, resume=True, progress=False)
    assert _seeds(path) == [0, 1, 2, 3, 4]
    assert FlakyIdm.EPISODES == [0, 1, 4]


class _Broken:
    def reset(self, env, seed=None):
        raise RuntimeError("broken expert")

    def act(self, obs, info):
        return 1


def test_a_failed_start_does_not_block_the_corrected_command(tmp_path):
    register_agent("test-broken-expert", _Broken)
    spec = CollectSpec("test-broken-expert", ENV, episodes=1, env_config=TINY,
                       dataset_id="tests/fix-v0")
    with pytest.raises(RuntimeError, match="broken expert"):
        collect(spec, tmp_path, progress=False)
    fixed = CollectSpec("idm", ENV, episodes=1, env_config=TINY, dataset_id="tests/fix-v0")
    assert _seeds(collect(fixed, tmp_path, progress=False)) == [0]


def test_out_paths_that_cannot_be_folders_are_clear_errors(tmp_path):
    spec = CollectSpec("idm", ENV, episodes=1, env_config=TINY)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"--out .*file is a file"):
        collect(spec, tmp_path / "file", progress=False)
    with pytest.raises(ValueError, match=r"--out .*cannot be created"):
        collect(spec, tmp_path / "file" / "sub", progress=False)
