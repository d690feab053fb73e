"""Short runs on the real envs (skipped until the envs / scripted agents exist)."""

import gymnasium as gym
import pytest

import epsilon_gym  # noqa: F401  (registers the envs)
from epsilon_gym.eval.runner import evaluate
from epsilon_gym.eval.store import EpisodeStore

ENV = "epsilon_gym/Highway-v0"
TIMING = {"wall_time_s", "decision_latency_ms", "decision_latency_p95_ms"}
pytestmark = pytest.mark.skipif(ENV not in gym.registry, reason="epsilon_gym envs not registered")


def records(out):
    return sorted(({k: v for k, v in r.items() if k not in TIMING}
                   for r in EpisodeStore(out).load()), key=lambda r: (r["agent"], r["seed"]))


def test_real_env_same_records_with_one_and_two_workers(tmp_path):
    scen = [(ENV, [1000, 1001], {"duration": 5})]
    for workers in (1, 2):
        evaluate(["eval-fake"], scen, tmp_path / f"w{workers}", workers=workers,
                 imports=("eval_fake_env",), progress=False, plots=False, reps=200)
    assert records(tmp_path / "w1") == records(tmp_path / "w2")
    assert all(r["steps"] > 0 and r["progress_m"] > 0 for r in records(tmp_path / "w1"))


def test_random_and_idm_on_the_real_env(tmp_path):
    pytest.importorskip("epsilon_gym.agents.scripted")
    summary = evaluate(["random", "idm"], [(ENV, [0, 1], {"duration": 5})], tmp_path, workers=2,
                       progress=False, plots=False, reps=200)
    rows = {r["agent"]: r for r in summary["results"]}
    assert set(rows) == {"random", "idm"} and all(r["episodes"] == 2 for r in rows.values())
    for r in rows.values():
        assert 0.0 <= r["metrics"]["driving_score"]["mean"] <= 1.0
        assert r["metrics"]["decision_latency_ms"]["mean"] >= 0.0


def test_sb3_agent_on_the_real_env(tmp_path):
    pytest.importorskip("epsilon_gym.agents.sb3_agent")
    from stable_baselines3 import PPO

    env = gym.make(ENV, config={"duration": 2})
    model_path = tmp_path / "ppo.zip"
    PPO("MlpPolicy", env, n_steps=8, batch_size=8, device="cpu").save(model_path)
    agent = f"sb3:{model_path}"
    summary = evaluate([agent], [(ENV, [0, 1], {"duration": 2})], tmp_path / "out", workers=1,
                       progress=False, plots=False, reps=100)
    (row,) = summary["results"]
    assert row["agent"] == agent and row["episodes"] == 2
    with pytest.raises(ValueError, match="no model file"):
        evaluate(["sb3:/nonexistent/model.zip"], [(ENV, [0], {})], tmp_path / "bad")


def test_video_of_a_real_episode_is_not_blank(tmp_path):
    import imageio.v2 as imageio

    evaluate(["eval-fake"], [(ENV, [3], {"duration": 2})], tmp_path, workers=1, video=1,
             video_format="gif", imports=("eval_fake_env",), progress=False, plots=False, reps=50)
    (path,) = (tmp_path / "videos").iterdir()
    frames = imageio.mimread(path)
    assert len(frames) == 5 and all(f[..., :3].mean() > 20 for f in frames)  # 2 s at 2 Hz + reset
    assert tuple(frames[0][0, 0, :3]) == (255, 0, 0)  # the agent's overlay
