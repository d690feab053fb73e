"""``epsilon-gym bench vec`` at tiny sizes: every setup measured, ratios and the JSON report."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from epsilon_gym.bench.vec import HighwayEnvFactory, bench_vec, random_actions, vec_setups
from epsilon_gym.cli import main

ENV = "epsilon_gym/Highway-v0"


def test_bench_vec_command_writes_every_setup_with_ratios(tmp_path, capsys):
    out = tmp_path / "vec.json"
    assert main(["bench", "vec", "--envs", ENV, "--num-envs", "1,3", "--steps", "3",
                 "--rounds", "1", "--baseline", "dummy", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    setups = report["setups"]
    assert list(setups) == [f"{ENV} native x1", f"{ENV} native x3", f"{ENV} dummy x2",
                            "highway-fast-v0 dummy x2"]
    assert setups[f"{ENV} native x3"]["policy_steps"] == 9
    assert setups[f"{ENV} dummy x2"]["policy_steps"] == 6
    for label, row in setups.items():
        assert row["steps_per_s"] > 0 and len(row["rounds"]) == 1, label
    native = setups[f"{ENV} native x3"]
    assert native["ratio_vs_single_env"] == pytest.approx(
        native["steps_per_s"] / setups[f"{ENV} dummy x2"]["steps_per_s"])
    assert native["ratio_vs_highway_fast"] == pytest.approx(
        native["steps_per_s"] / setups["highway-fast-v0 dummy x2"]["steps_per_s"])
    assert "ratio_vs_single_env" not in setups["highway-fast-v0 dummy x2"]
    assert "x single" in capsys.readouterr().out


def test_the_highway_env_baseline_builds_in_a_fresh_worker_process():
    """SubprocVecEnv workers start without highway-env's ids registered."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        assert pool.apply(_spec_id_in_worker, (HighwayEnvFactory("highway-fast-v0"),)) \
            == "highway-fast-v0"


def _spec_id_in_worker(factory) -> str:
    env = factory()
    try:
        return env.spec.id
    finally:
        env.close()


def test_bad_bench_vec_arguments_are_refused(capsys):
    with pytest.raises(ValueError, match="num_envs >= 1"):
        bench_vec([ENV], [0], steps=1, rounds=1)
    assert main(["bench", "vec", "--num-envs", "1,x"]) == 2
    assert "--num-envs must be comma-separated integers" in capsys.readouterr().err
    assert [s.kind for s in vec_setups([ENV], [4])] == ["native", "subproc", "subproc"]
    with pytest.raises(ValueError, match="baseline"):
        vec_setups([ENV], [4], "async")


def test_random_actions_are_batched_and_valid():
    rng = np.random.default_rng(0)
    disc = random_actions(gym.spaces.Discrete(9), 64, rng)()
    assert disc.shape == (64,) and disc.min() >= 0 and disc.max() < 9
    box = gym.spaces.Box(-1.0, 2.0, (2,), np.float32)
    cont = random_actions(box, 64, rng)()
    assert cont.shape == (64, 2) and cont.dtype == np.float32
    assert all(box.contains(a) for a in cont)
    with pytest.raises(ValueError, match="Discrete or Box"):
        random_actions(gym.spaces.MultiBinary(3), 2, rng)
