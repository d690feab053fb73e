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
    summary = _evaluate(tmp_path / "out", {"die_seed": 3, "die_mark": str(mark)})
    assert mark.exists(), "the worker running seed 3 should have been killed"
    assert sorted(r["seed"] for r in EpisodeStore(tmp_path / "out").load()) == SEEDS
    assert sum(r["episodes"] for r in summary["results"] if r["env_id"] != "all") == len(SEEDS)


def test_an_episode_that_kills_its_worker_twice_is_reported_by_name(tmp_path):
    with pytest.raises(EpisodeError, match=r"died twice.*seed=3"):
        _evaluate(tmp_path / "out", {"die_seed": 3})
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
    deadline = time.monotonic() + 300  # generous: worker start-up on a loaded machine
    while len(list(pids.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = [int(p.name) for p in pids.iterdir()]
    assert len(workers) == 2 and proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130 and "--resume" in err
    deadline = time.monotonic() + 60
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in workers), "worker processes outlived evaluate"


def test_huge_seed_specs_are_refused_before_any_list_is_built():
    with pytest.raises(ValueError, match=r"2000001 seeds; at most"):
        parse_seeds("0-2000000")
    with pytest.raises(ValueError, match=r"1000000000000000 seeds; at most"):
        parse_seeds("0-999999999999999")  # building this list would raise MemoryError
    assert len(parse_seeds(f"0-{MAX_SEEDS - 1}")) == MAX_SEEDS


def test_out_paths_that_cannot_be_folders_are_clear_errors(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"--out .*file is a file"):
        _evaluate(tmp_path / "file", {}, workers=1)
    with pytest.raises(ValueError, match=r"--out .*sub cannot be created"):
        _evaluate(tmp_path / "file" / "sub", {}, workers=1)


class _PoolBreakingOnThirdSubmit:
    """Stands in for ``ProcessPoolExecutor``: the first pool runs "a" at once, leaves "b" in
    flight and breaks on the third submit (a worker died after the last wait); later pools
    run everything at once."""

    pools = 0

    def __init__(self, workers, mp_context=None, initializer=None):
        type(self).pools += 1
        self.first, self.futures = type(self).pools == 1, []

    def submit(self, fn, item):
        from concurrent.futures import Future
        from concurrent.futures.process import BrokenProcessPool

        if self.first and len(self.futures) == 2:
            for fut in self.futures:
                if not fut.done():
                    fut.set_exception(BrokenProcessPool("a worker died"))
            raise BrokenProcessPool("a worker died")
        fut = Future()
        if not (self.first and item == "b"):
            fut.set_result(fn(item))
        self.futures.append(fut)
        return fut

    def shutdown(self, wait=True, cancel_futures=False):
        pass


def test_a_pool_that_breaks_between_two_submits_reruns_what_was_in_flight(monkeypatch):
    from epsilon_gym.eval import backends

    monkeypatch.setattr(backends, "ProcessPoolExecutor", _PoolBreakingOnThirdSubmit)
    got = list(backends.LocalBackend(2).imap(str.upper, ["a", "b", "c", "d"]))
    assert sorted(got) == ["A", "B", "C", "D"] and got[0] == "A"
    assert _PoolBreakingOnThirdSubmit.pools == 3  # the first, "b" alone, then "c" and "d"
