"""The benchmark functions drive the one episode loop: budgets, early stops and metrics."""

from __future__ import annotations

import numpy as np

from epsilon_gym.bench.env import MIN_STEPS, measure_env
from epsilon_gym.bench.planner import record_scenes, trim_scene
from epsilon_gym.bench.quality import QualityTask, quality_episode, summarize


def test_measure_env_times_env_steps_and_resets_on_episode_end():
    r = measure_env("epsilon_gym/Highway-v0", {"vehicles_count": 4, "duration": 2,
                                               "policy_frequency": 1}, seconds=0.0, seed=3)
    assert r["steps"] == MIN_STEPS and r["episodes"] == 3  # 2 + 2 + 1 steps
    assert r["vehicles"] == 5 and r["sim_s_per_s"] > 0 and r["median_step_ms"] > 0


def test_record_scenes_stops_at_the_count_and_trims_to_n_vehicles():
    episodes = record_scenes(4, count=3, seed=0, every=2, per_episode=2)
    scenes = [s for ep in episodes for s in ep]
    assert len(scenes) == 3 and all(len(ep) <= 2 for ep in episodes)
    assert all(s.n == 4 for s in scenes)
    times = [s.time for s in episodes[0]]
    assert times == sorted(times) and len(set(times)) == len(times)
    again = record_scenes(4, count=3, seed=0, every=2, per_episode=2)
    assert [s.time for ep in again for s in ep] == [s.time for s in scenes]
    one = trim_scene(scenes[0], 1)
    d = np.hypot(scenes[0].x - scenes[0].ego.x, scenes[0].y - scenes[0].ego.y)
    assert one.n == 1 and one.x[0] == scenes[0].x[np.argmin(d)]


def test_quality_episode_and_summary():
    task = QualityTask("epsilon_gym/Highway-v0", "idm", 1000, env_config={"duration": 3})
    r = quality_episode(task)
    assert r["agent"] == "idm" and r["time"] == 3.0 and len(r["speeds"]) == 6
    assert len(r["latency_ms"]) == 6 and r["act_s"] > 0 and r["ssc"]["cycles"] == 0
    row = summarize([r, quality_episode(QualityTask(task.env_id, "idm", 1001, None,
                                                    {"duration": 3}))])
    row = row["epsilon_gym/Highway-v0 / idm"]
    assert row["episodes"] == 2 and 0 <= row["collision_rate"] <= 1
    assert "qp_failure_rate" not in row and row["mean_speed"] > 0


def test_record_pairs_keeps_the_scene_each_decision_was_made_on():
    from epsilon_gym.bench.ssc import bench_ssc_report, record_pairs

    pairs = record_pairs("epsilon_gym/Highway-v0", episodes=1, duration=2.0, seed=0,
                         env_config={"vehicles_count": 8})
    assert 2 <= len(pairs) <= 20  # replans every 0.5 s (or sooner), 10 Hz steps
    times = [s.time for s, _ in pairs]
    assert times[0] == 0.0 and times == sorted(times)
    report = bench_ssc_report(pairs[:2], repeats=1)
    assert report["ssc"]["cycles"] == 2 and "ssc_closed_loop" in report


def test_train_highway_commands_parse_with_the_current_options(tmp_path, monkeypatch):
    """Every command the training comparison runs is accepted by the ``epsilon-gym`` parsers."""
    import argparse
    import importlib

    from epsilon_gym.bench import train_highway
    from epsilon_gym.cli import COMMANDS

    commands: list[list[str]] = []
    monkeypatch.setattr(train_highway, "run", lambda cmd, root, stage: commands.append(cmd))
    stages = "collect,bc,dagger,ppo,bcppo,eval"
    assert train_highway.main(["--root", str(tmp_path), "--bc-sizes", "5", "--stages", stages,
                               "--env-config", '{"duration": 5}']) == 0
    assert {c[1] for c in commands} == {"collect", "train", "evaluate"}
    for cmd in commands:
        parser = argparse.ArgumentParser()
        importlib.import_module(COMMANDS[cmd[1]][0]).add_arguments(parser)
        parser.parse_args(cmd[2:])  # exits on an unknown option
    evaluate = next(c for c in commands if c[1] == "evaluate")
    assert "keep-accelerate" in evaluate and "--import" not in evaluate
