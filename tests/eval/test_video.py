"""The main job's video: real-time playback, the planner's rollout near the ego, a legend."""

from types import SimpleNamespace

import numpy as np
import pytest
from highway_env.vehicle.graphics import VehicleGraphics
from PIL import Image

from epsilon_gym.cli.run import run
from epsilon_gym.envs.config import default_config
from epsilon_gym.eval.video import (
    CAPTION_HEIGHT,
    GIF_TICK_MS,
    ROLLOUT_COLOR,
    behaviour_label,
    gif_durations_ms,
    write_video,
)


def _gif(path) -> tuple[list[np.ndarray], list[int]]:
    frames, durations = [], []
    with Image.open(path) as im:
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(int(im.info["duration"]))
            frames.append(np.asarray(im.convert("RGB")))
    return frames, durations


def _near(img: np.ndarray, color, tol: int = 24) -> np.ndarray:
    return np.all(np.abs(img.astype(int) - np.asarray(color, int)) <= tol, axis=-1)


@pytest.fixture(scope="module")
def eudm_gif(tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "episode.gif"
    summary = run("epsilon_gym/Highway-v0", "eudm", 0, 3.0, {}, str(path))
    return summary, *_gif(path)


def test_gif_plays_in_real_time(eudm_gif):
    summary, frames, durations = eudm_gif
    policy_hz = default_config()["policy_frequency"]
    assert len(frames) == summary["steps"] + 1  # the reset state, then one per policy step
    assert durations == [round(1000 / policy_hz)] * len(frames)
    # frame k is shown at k / policy_frequency [s]: its state's simulated time
    assert sum(durations[:-1]) == pytest.approx(1000 * summary["simulated_s"])


def test_rollout_drawn_from_the_ego(eudm_gif):
    _, frames, _ = eudm_gif
    cfg = default_config()
    h, w = cfg["screen_height"], cfg["screen_width"]
    ego_col = int(cfg["centering_position"][0] * w)
    ego_row = int(cfg["centering_position"][1] * h)
    for frame in frames[:-1]:  # the last state has no decision
        road = frame[:h]
        assert _near(road[ego_row - 4:ego_row + 5, ego_col - 15:ego_col + 15],
                     VehicleGraphics.EGO_COLOR).any()
        assert _near(road[ego_row - 6:ego_row + 7, ego_col - 15:ego_col + 40],
                     ROLLOUT_COLOR).sum() > 20
    assert not _near(frames[-1][:h], ROLLOUT_COLOR).any()


def test_caption_with_legend(eudm_gif):
    _, frames, _ = eudm_gif
    h = default_config()["screen_height"]
    strip = frames[0][h:]
    assert strip.shape[0] == CAPTION_HEIGHT
    assert _near(strip, ROLLOUT_COLOR, 8).sum() >= 60  # the rollout's swatch
    assert _near(strip, VehicleGraphics.EGO_COLOR, 8).sum() >= 60
    assert _near(strip, (235, 235, 235), 40).sum() > 100  # text


def test_gif_durations_keep_real_time(tmp_path):
    fps = 3.0  # 333.3 ms per frame: GIF delays are whole 10 ms units
    durations = gif_durations_ms(30, fps)
    assert all(d % GIF_TICK_MS == 0 for d in durations)
    assert np.abs(np.cumsum(durations) - 1000 * np.arange(1, 31) / fps).max() <= 5.0
    path = tmp_path / "v.gif"
    write_video(path, [np.full((8, 8, 3), k, np.uint8) for k in range(30)], fps=fps)
    assert _gif(path)[1] == durations
    with pytest.raises(ValueError, match="fps"):
        gif_durations_ms(3, 0.0)


def test_behaviour_label():
    d = SimpleNamespace(sequence=[("LCL", "A"), ("LCL", "A"), ("LK", "M")], fallback=None)
    assert behaviour_label(d) == "LCL/A > LK/M"
    assert behaviour_label(SimpleNamespace(sequence=[("LK", "D")], fallback="all rejected")) \
        == "LK/D (fallback)"
    assert behaviour_label(None) == "-"
