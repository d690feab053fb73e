"""Episode videos: frames from ``env.render()`` (env made with ``render_mode="rgb_array"``),
passed through ``agent.render_overlay(frame, env) -> frame`` when the agent has one, written as
GIF (imageio) or MP4 (imageio-ffmpeg, H.264) atomically into ``<out>/videos/``."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

VIDEO_FORMATS = ("mp4", "gif")


def video_filename(agent: str, env_id: str, seed: int, fmt: str = "mp4",
                   config_hash: str = "") -> str:
    """A file-system-safe name, e.g. ``eudm+ssc__epsilon_gym-Highway-v0__seed1000.mp4``
    (``__<config_hash>`` before the extension when given: runs with config overrides)."""
    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"unknown video format {fmt!r}; available: {', '.join(VIDEO_FORMATS)}")

    def slug(s: str) -> str:
        return re.sub(r"[^A-Za-z0-9_.+-]+", "-", s).strip("-")

    tail = f"__{config_hash}" if config_hash else ""
    return f"{slug(agent)}__{slug(env_id)}__seed{int(seed)}{tail}.{fmt}"


def capture_frame(env, agent) -> np.ndarray:
    """The env's current RGB frame (H, W, 3 uint8), with the agent's overlay if it has one."""
    frame = env.render()
    if frame is None:
        raise RuntimeError("env.render() returned None; make the env with render_mode='rgb_array'")
    overlay = getattr(agent, "render_overlay", None)
    if callable(overlay):
        frame = overlay(np.array(frame, copy=True), env)
    return np.ascontiguousarray(np.asarray(frame, dtype=np.uint8)[..., :3])


def write_video(path: str | os.PathLike, frames: list[np.ndarray], fps: float = 4.0) -> None:
    """Write ``frames`` to ``path`` (format from its extension), via a temporary file."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"unknown video format {fmt!r}; available: {', '.join(VIDEO_FORMATS)}")
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    if fmt == "gif":
        imageio.mimsave(tmp, frames, duration=1000.0 / fps, loop=0)
    else:
        # H.264 needs even sizes: pad by at most one pixel.
        h, w = frames[0].shape[:2]
        pad = ((0, h % 2), (0, w % 2), (0, 0))
        with imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=1,
                                pixelformat="yuv420p", format="FFMPEG") as writer:
            for f in frames:
                writer.append_data(np.pad(f, pad, mode="edge") if any(p[1] for p in pad) else f)
    os.replace(tmp, path)
