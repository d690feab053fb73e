"""Episode videos: frames from ``env.render()`` (env made with ``render_mode="rgb_array"``),
with the EPSILON pipeline's trajectory and corridor drawn for agents whose ``last_info`` is an
``EpsilonInfo`` (else ``agent.render_overlay(frame, env)`` when it has one), written as GIF
(imageio) or MP4 (imageio-ffmpeg, H.264) atomically into ``<out>/videos/``."""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..atomic import atomic_path

if TYPE_CHECKING:
    from ..planners.epsilon import EpsilonInfo

VIDEO_FORMATS = ("mp4", "gif")
TRAJ_COLOR = np.array([230, 40, 200], dtype=np.uint8)
CUBE_COLORS = np.array([[40, 200, 230], [60, 230, 90]], dtype=np.uint8)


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
    from ..planners.epsilon import EpsilonInfo

    frame = env.render()
    if frame is None:
        raise RuntimeError("env.render() returned None; make the env with render_mode='rgb_array'")
    info = getattr(agent, "last_info", None)
    overlay = getattr(agent, "render_overlay", None)
    if isinstance(info, EpsilonInfo):
        frame = draw_epsilon_info(np.array(frame, copy=True), env, info)
    elif callable(overlay):
        frame = overlay(np.array(frame, copy=True), env)
    return np.ascontiguousarray(np.asarray(frame, dtype=np.uint8)[..., :3])


def draw_polyline(frame: np.ndarray, px: np.ndarray, py: np.ndarray, color: np.ndarray,
                  thick: int) -> None:
    """Draw the polyline through pixel coordinates (px column, py row) onto ``frame`` in
    place, ``thick`` pixels wide; points off the frame are skipped."""
    n = np.maximum(np.ceil(np.hypot(np.diff(px), np.diff(py))).astype(int), 1)
    if len(px) > 1:
        seg = np.repeat(np.arange(len(n)), n)
        f = np.concatenate([np.arange(k) / k for k in n])
        px = px[seg] + f * np.diff(px)[seg]
        py = py[seg] + f * np.diff(py)[seg]
    h, w = frame.shape[:2]
    for dx in range(-(thick // 2), thick - thick // 2):
        for dy in range(-(thick // 2), thick - thick // 2):
            c = np.round(px).astype(int) + dx
            r = np.round(py).astype(int) + dy
            ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            frame[r[ok], c[ok]] = color


def draw_epsilon_info(frame: np.ndarray, env, info: EpsilonInfo) -> np.ndarray:
    """A copy of ``frame`` (from ``env.render()``) with the pipeline step's trajectory
    (magenta, when there is one) and, after a successful SSC cycle, its corridor cubes
    (cyan/green outlines at their s-d extent) drawn with the env viewer's world-to-pixel
    mapping; ``frame`` itself when there is no viewer."""
    from ..traffic.frenet import to_cartesian

    viewer = getattr(getattr(env, "unwrapped", env), "viewer", None)
    surf = getattr(viewer, "sim_surface", None)
    if surf is None or frame is None:
        return frame
    out = np.array(frame, copy=True)
    origin, scale = np.asarray(surf.origin, float), float(surf.scaling)

    def draw(xs: np.ndarray, ys: np.ndarray, color: np.ndarray, thick: int) -> None:
        draw_polyline(out, (xs - origin[0]) * scale, (ys - origin[1]) * scale, color, thick)

    res = info.ssc
    if res is not None and res.ok and res.cubes:
        lane = info.road.lanes[res.trajectory.meta.ref_lane]
        u = np.linspace(0.0, 1.0, 20)
        for k, c in enumerate(res.cubes):
            s = np.concatenate([c.s_lo + (c.s_hi - c.s_lo) * u, np.full(20, c.s_hi),
                                c.s_hi - (c.s_hi - c.s_lo) * u, np.full(20, c.s_lo)])
            d = np.concatenate([np.full(20, c.d_lo), c.d_lo + (c.d_hi - c.d_lo) * u,
                                np.full(20, c.d_hi), c.d_hi - (c.d_hi - c.d_lo) * u])
            x, y, _ = to_cartesian(lane, s, d)
            draw(x, y, CUBE_COLORS[k % 2], 1)
    tr = info.trajectory
    if tr is not None:
        draw(np.asarray(tr.x, float), np.asarray(tr.y, float), TRAJ_COLOR, 2)
    return out


def write_video(path: str | os.PathLike, frames: list[np.ndarray], fps: float = 4.0) -> None:
    """Write ``frames`` to ``path`` (format from its extension), via a temporary file."""
    import imageio.v2 as imageio

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"unknown video format {fmt!r}; available: {', '.join(VIDEO_FORMATS)}")
    with atomic_path(path) as tmp:
        if fmt == "gif":
            imageio.mimsave(tmp, frames, duration=1000.0 / fps, loop=0)
        else:
            # H.264 needs even sizes: pad by at most one pixel.
            h, w = frames[0].shape[:2]
            pad = ((0, h % 2), (0, w % 2), (0, 0))
            with imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=1,
                                    pixelformat="yuv420p", format="FFMPEG") as writer:
                for f in frames:
                    writer.append_data(np.pad(f, pad, mode="edge") if any(p[1] for p in pad)
                                       else f)
