import json
import pickle

import numpy as np
import pytest

from epsilon_gym.train.bc import prepare_dataset
from epsilon_gym.train.common import EnvFactory
from epsilon_gym.train.config import resolve
from epsilon_gym.train.dagger import beta_for_round, rollout_round, run_dagger
from epsilon_gym.train.expert import EXPERT_KEY
from epsilon_gym.train.rl import make_vec_env

from .conftest import ENV, TINY


def _cfg(**kw):
    user = {"expert": "idm", "rounds": 2, "initial_episodes": 2, "episodes_per_round": 2,
            "n_envs": 1, "vec_env": "dummy", "bc": {"epochs": 5}, **kw}
    return resolve("dagger", ENV, user)


def test_dagger_grows_its_dataset_with_expert_labels(tiny_root, tmp_path):
    demos, env_config, obs_space, act_space, _ = prepare_dataset(str(tiny_root), ENV, None)
    cfg = {**_cfg(), "env_config": env_config}
    metrics = run_dagger(ENV, cfg, tmp_path, demos, obs_space, act_space, progress=False)
    hist = metrics["history"]
    assert [h["round"] for h in hist] == [0, 1, 2]
    assert hist[0]["expert_labels"] == len(demos.first_episodes(2))
    for prev, cur in zip(hist, hist[1:], strict=False):
        assert cur["new_labels"] > 0
        assert cur["expert_labels"] == prev["expert_labels"] + cur["new_labels"]
        assert cur["rollout_episodes"] >= 2
    with np.load(tmp_path / "dagger" / "data.npz") as z:
        assert len(z["obs"]) == hist[-1]["expert_labels"]
        assert np.bincount(z["round"]).tolist() == [h["new_labels"] for h in hist]
        assert set(np.unique(z["acts"])) <= set(range(9))
    assert (tmp_path / "model.zip").is_file()
    assert (tmp_path / "rounds" / "round-02" / "model.zip").is_file()
    # resume: one more round on top of the stored state
    with pytest.raises(ValueError, match="--resume"):
        run_dagger(ENV, cfg, tmp_path, demos, obs_space, act_space, progress=False)
    cfg3 = {**cfg, "rounds": 3}
    metrics = run_dagger(ENV, cfg3, tmp_path, demos, obs_space, act_space, resume=True,
                         progress=False)
    assert [h["round"] for h in metrics["history"]] == [0, 1, 2, 3]
    assert json.loads((tmp_path / "dagger" / "history.json").read_text())[-1]["round"] == 3


def test_beta_schedules():
    linear = {"beta_schedule": "linear", "beta_start": 0.5, "beta_rounds": 2}
    assert beta_for_round(linear, 1) == 0.5
    assert beta_for_round(linear, 3) == 0.0
    exponential = {"beta_schedule": "exponential", "beta_start": 1.0, "beta_decay": 0.5}
    assert beta_for_round(exponential, 3) == 0.25
    assert beta_for_round({"beta_schedule": "constant", "beta_start": 0.3}, 9) == 0.3
    with pytest.raises(ValueError, match="beta_schedule"):
        beta_for_round({"beta_schedule": "cosine"}, 1)


class _OneStepEpisodes:
    """A one-world VecEnv whose every episode ends after one step with ``info``."""

    num_envs = 1

    def __init__(self, info: dict):
        self.info = info
        self.reset_infos = [{EXPERT_KEY: 0}]

    def reset(self):
        return np.zeros((1, 2), dtype=np.float32)

    def step(self, action):
        return self.reset(), np.ones(1), np.ones(1, dtype=bool), [{**self.info, EXPERT_KEY: 0}]


class _ZeroPolicy:
    def predict(self, obs, deterministic=True):
        return np.zeros(len(obs), dtype=np.int64), None


@pytest.mark.parametrize("info, success", [
    ({"route_completed": True}, 1.0),                      # a route scenario's goal
    ({"TimeLimit.truncated": True}, 1.0),                  # no route: the time limit
    ({"TimeLimit.truncated": True, "route_failed": True}, 0.0),
    ({"route_completed": True, "crashed": True}, 0.0),
    ({}, 0.0),
])
def test_rollout_success_counts_completed_routes(info, success):
    _, labels, episodes, stats, _ = rollout_round(_OneStepEpisodes(info), _ZeroPolicy(), 3, 0.0,
                                                  np.random.default_rng(0))
    assert stats["rollout_success"] == success and stats["rollout_episodes"] == 3
    assert labels.tolist() == [0, 0, 0] and episodes.tolist() == [0, 1, 2]


def test_expert_wrapper_under_subproc_vec_env():
    factory = EnvFactory(ENV, TINY, expert="idm", monitor=False)
    pickle.dumps(factory)
    venv = make_vec_env(ENV, TINY, 2, "subproc", seed=3, expert="idm", monitor=False)
    try:
        venv.reset()
        labels = [ri[EXPERT_KEY] for ri in venv.reset_infos]
        assert all(isinstance(a, int) and 0 <= a < 9 for a in labels)
        for _ in range(7):  # past the 6-step episode end: auto-reset labels in reset_infos
            _, _, dones, infos = venv.step(np.array([4, 4]))  # keep lane, decelerate
            for done, info, ri in zip(dones, infos, venv.reset_infos, strict=True):
                label = ri[EXPERT_KEY] if done else info[EXPERT_KEY]
                assert label in range(9)
    finally:
        venv.close()


def test_a_mismatched_dagger_resume_is_refused_before_any_file_changes(tiny_root, tmp_path,
                                                                       capsys):
    import yaml

    from epsilon_gym.cli import main

    hp = tmp_path / "hp.yml"
    hp.write_text(yaml.safe_dump({"expert": "idm", "rounds": 1, "episodes_per_round": 1,
                                  "initial_episodes": 2, "n_envs": 1, "vec_env": "dummy",
                                  "bc": {"epochs": 2}}))
    out = tmp_path / "run"
    common = ["train", "dagger", "--env", ENV, "--dataset", str(tiny_root), "--out", str(out),
              "--hyperparams", str(hp), "--no-progress"]
    assert main(common) == 0
    before = (out / "config.yml").read_text()
    capsys.readouterr()
    assert main(common) == 2
    assert "already holds a DAgger run" in capsys.readouterr().err
    assert main([*common, "--resume", "--env-config", '{"duration": 4}']) == 2
    assert "other settings (env_config: " in capsys.readouterr().err
    assert (out / "config.yml").read_text() == before
