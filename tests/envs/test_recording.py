"""Video recording through the ecosystem's wrappers works on a fresh install (moviepy)."""

import gymnasium as gym
from gymnasium.wrappers import RecordVideo
from stable_baselines3.common.vec_env import DummyVecEnv, VecVideoRecorder

import epsilon_gym  # noqa: F401


def test_gymnasium_record_video_writes_an_mp4(tmp_path):
    env = gym.make("epsilon_gym/Highway-v0", render_mode="rgb_array", config={"duration": 2})
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda _: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(1)
        done = terminated or truncated
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_sb3_vec_video_recorder_writes_an_mp4(tmp_path):
    def make():
        return gym.make("epsilon_gym/Highway-v0", render_mode="rgb_array", config={"duration": 2})

    venv = VecVideoRecorder(DummyVecEnv([make]), str(tmp_path),
                            record_video_trigger=lambda s: s == 0, video_length=3)
    venv.seed(0)
    venv.reset()
    for _ in range(4):
        venv.step([1])
    venv.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
