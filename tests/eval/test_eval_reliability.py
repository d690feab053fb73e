"""Evaluation under failure: dead workers, SIGTERM, oversized seed specs (fake env, fast)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import eval_fake_env as fake
import pytest

from epsilon_gym.eval.runner import EpisodeError, evaluate
from epsilon_gym.eval.store import EpisodeStore
from epsilon_gym.eval.suites import MAX_SEEDS, parse_seeds

SEEDS = list(range(12))


def _evaluate(out, config, workers=2):
    return evaluate([fake.AGENT], [(fake.ENV_ID, SEEDS, config)], out, workers=workers,
                    imports=("eval_fake_env",), progress=False, plots=False, reps=100)


def test_a_worker_killed_once_is_retried_in_a_fresh_pool(tmp_path):
    mark = tmp_path / "died-once"
    t0 = time.monotonic()
    summary = _evaluate(tmp_path / "out", {"die_seed": 3, "die_mark": str(mark)})
    assert mark.exists(), "the worker running seed 3 should have been killed"
    assert sorted(r["seed"] for r in EpisodeStore(tmp_path / "out").load()) == SEEDS
    assert sum(r["episodes"] for r in summary["results"] if r["env_id"] != "all") == len(SEEDS)
    assert time.monotonic() - t0 < 60


def test_an_episode_that_kills_its_worker_twice_is_reported_by_name(tmp_path):
    t0 = time.monotonic()
    with pytest.raises(EpisodeError, match=r"died twice.*seed=3"):
        _evaluate(tmp_path / "out", {"die_seed": 3})
    assert time.monotonic() - t0 < 60
    stored = {r["seed"] for r in EpisodeStore(tmp_path / "out").load()}
    assert 3 not in stored and stored


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigterm_stops_the_workers(tmp_path):
    pids, out = tmp_path / "pids", tmp_path / "out"
    pids.mkdir()
    env = dict(os.environ, EVAL_FAKE_STEP_SLEEP="0.2",
               PYTHONPATH=os.pathsep.join([str(Path(__file__).parent), *sys.path]))
    proc = subprocess.Popen([sys.executable, "-m", "epsilon_gym.cli", "evaluate", "--import",
                             "eval_fake_env", "--agent", fake.AGENT, "--env", fake.ENV_ID,
                             "--seeds", "0-11", "--workers", "2", "--out", str(out),
                             "--env-config", f'{{"pid_dir": "{pids}"}}', "--no-progress",
                             "--no-plots"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = [int(p.name) for p in pids.iterdir()]
    assert len(workers) == 2 and proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=30)[1]
    assert proc.returncode == 130 and "--resume" in err
    deadline = time.monotonic() + 10
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in workers), "worker processes outlived evaluate"


def test_huge_seed_specs_are_refused_at_once():
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"2000001 seeds; at most"):
        parse_seeds("0-2000000")
    assert time.perf_counter() - t0 < 0.1
    assert len(parse_seeds(f"0-{MAX_SEEDS - 1}")) == MAX_SEEDS


def test_out_paths_that_cannot_be_folders_are_clear_errors(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"--out .*file is a file"):
        _evaluate(tmp_path / "file", {}, workers=1)
    with pytest.raises(ValueError, match=r"--out .*sub cannot be created"):
        _evaluate(tmp_path / "file" / "sub", {}, workers=1)
