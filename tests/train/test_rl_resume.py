"""``train --resume`` under damage and mismatch: a truncated episode log, a truncated newest
checkpoint, another env or other hyperparameters (one tiny PPO run, copied per test)."""

import shutil

import pytest

from epsilon_gym.train.callbacks import checkpoints
from epsilon_gym.train.config import resolve
from epsilon_gym.train.rl import run_rl

from .conftest import ENV

USER = {"n_steps": 32, "batch_size": 32, "n_epochs": 1, "checkpoint_freq": 32, "n_envs": 1,
        "vec_env": "dummy", "env_config": {"duration": 3}}


def _cfg(steps, **extra):
    return resolve("ppo", ENV, {**USER, **extra}, {"n_timesteps": steps})


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppo") / "run"
    run_rl("ppo", ENV, _cfg(64), out, seed=1, progress=False)
    return out


@pytest.fixture
def run_dir(base_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(base_run, out)
    return out


def test_a_truncated_last_log_line_is_dropped_with_a_warning(run_dir):
    log = run_dir / "episodes.jsonl"
    log.write_text(log.read_text() + '{"timesteps": 60, "return": 1.')
    with pytest.warns(UserWarning, match=r"episodes\.jsonl: dropped 1 unreadable line"):
        m = run_rl("ppo", ENV, _cfg(96), run_dir, seed=1, resume=True, progress=False)
    assert m["timesteps"] == 96
    assert all(line.endswith("}") for line in log.read_text().splitlines())


def test_a_truncated_newest_checkpoint_falls_back_to_the_older_one(run_dir, capsys):
    steps = [s for s, _ in checkpoints(run_dir / "checkpoints")]
    assert steps == [32, 64]
    newest = run_dir / "checkpoints" / "model_64_steps.zip"
    newest.write_bytes(newest.read_bytes()[:200])
    with pytest.warns(UserWarning, match=r"skipping unreadable checkpoint .*model_64_steps\.zip"):
        m = run_rl("ppo", ENV, _cfg(96), run_dir, seed=1, resume=True, progress=False)
    assert "from" in capsys.readouterr().out
    assert m["timesteps"] == 96 and m["timesteps_this_session"] == 64  # resumed from 32


def _snapshot(folder):
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize("env_id,extra,named", [
    ("epsilon_gym/CutIn-v0", {}, "env_id"),
    (ENV, {"learning_rate": 1e-3}, "learning_rate"),
    (ENV, {"env_config": {"duration": 4}}, "env_config"),
])
def test_a_mismatched_resume_is_refused_and_changes_nothing(run_dir, env_id, extra, named):
    before = _snapshot(run_dir)
    cfg = resolve("ppo", env_id, {**USER, **extra}, {"n_timesteps": 96})
    with pytest.raises(ValueError, match=rf"--resume: .*other settings \({named}: "):
        run_rl("ppo", env_id, cfg, run_dir, seed=1, resume=True, progress=False)
    assert _snapshot(run_dir) == before
