"""Episode videos: frames from ``env.render()`` (env made with ``render_mode="rgb_array"``) with
what the planner decided drawn on them: the chosen rollout and behaviour of a behaviour planner
(``last_info`` a ``PlannerStep``), the trajectory, corridor and behaviour of the EPSILON
pipeline (``EpsilonInfo``), a caption strip with a colour legend; else the agent's
``render_overlay(frame, env)`` when it has one. Written as GIF or MP4 (imageio, H.264),
atomically, one frame per policy step played in real time."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..atomic import atomic_path

if TYPE_CHECKING:
    from ..planners.decision import Decision
    from ..planners.epsilon import EpsilonInfo

VIDEO_FORMATS = ("mp4", "gif")
TRAJ_COLOR = np.array([230, 40, 200], dtype=np.uint8)
ROLLOUT_COLOR = np.array([255, 230, 0], dtype=np.uint8)
CUBE_COLORS = np.array([[40, 200, 230], [60, 230, 90]], dtype=np.uint8)
CAPTION_BG = (30, 30, 30)
CAPTION_FG = (235, 235, 235)
CAPTION_HEIGHT = 34  # [px] strip below the road: the behaviour line and the legend line
GIF_TICK_MS = 10  # GIF frame delays are whole hundredths of a second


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


@dataclass(frozen=True)
class PixelMap:
    """The viewer's world-to-pixel mapping of one frame: pixel (column, row) =
    (world [m] - ``origin`` [m]) * ``scale`` [px/m]."""

    origin: tuple[float, float]
    scale: float

    def __call__(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        x, y = np.asarray(x, float), np.asarray(y, float)
        return (x - self.origin[0]) * self.scale, (y - self.origin[1]) * self.scale


@dataclass(frozen=True)
class LegendItem:
    label: str
    color: tuple[int, int, int]


def pixel_map(env) -> PixelMap | None:
    """The mapping of the env viewer's last rendered frame; None without a viewer."""
    viewer = getattr(getattr(env, "unwrapped", env), "viewer", None)
    surf = getattr(viewer, "sim_surface", None)
    if surf is None:
        return None
    return PixelMap((float(surf.origin[0]), float(surf.origin[1])), float(surf.scaling))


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


def behaviour_label(decision: Decision | None) -> str:
    """The chosen behaviour, e.g. ``"LCL/A"``, with the later layers that differ
    (``"LK/M > LCR/M"``) and `` (fallback)`` for a degraded decision; "-" without one."""
    if decision is None or not decision.sequence:
        return "-"
    parts: list[str] = []
    for lat, lon in decision.sequence:
        label = f"{lat}/{lon}"
        if not parts or parts[-1] != label:
            parts.append(label)
    return " > ".join(parts) + (" (fallback)" if decision.fallback else "")


def draw_decision(frame: np.ndarray, pixels: PixelMap, decision: Decision) -> list[LegendItem]:
    """Draw the decision's chosen ego rollout (world frame) onto ``frame`` in place, a line
    with a dot every second; return its legend entries."""
    ego = decision.ego
    px, py = pixels(ego.x, ego.y)
    draw_polyline(frame, px, py, ROLLOUT_COLOR, 3)
    step = max(int(round(1.0 / decision.dt)), 1)
    for k in range(0, len(px), step):
        draw_polyline(frame, px[k:k + 1], py[k:k + 1], ROLLOUT_COLOR, 6)
    return [LegendItem("rollout", tuple(int(c) for c in ROLLOUT_COLOR))]


def _draw_epsilon(frame: np.ndarray, pixels: PixelMap, info: EpsilonInfo) -> list[LegendItem]:
    from ..traffic.frenet import to_cartesian

    items: list[LegendItem] = []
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
            draw_polyline(frame, *pixels(x, y), CUBE_COLORS[k % 2], 1)
        items.append(LegendItem("corridor", tuple(int(c) for c in CUBE_COLORS[0])))
    tr = info.trajectory
    if tr is not None:
        draw_polyline(frame, *pixels(tr.x, tr.y), TRAJ_COLOR, 2)
        items.append(LegendItem("trajectory", tuple(int(c) for c in TRAJ_COLOR)))
    return items


def draw_epsilon_info(frame: np.ndarray, env, info: EpsilonInfo) -> np.ndarray:
    """A copy of ``frame`` (from ``env.render()``) with the pipeline step's trajectory
    (magenta, when there is one) and, after a successful SSC cycle, its corridor cubes
    (cyan/green outlines at their s-d extent) drawn with the env viewer's world-to-pixel
    mapping; ``frame`` itself when there is no viewer."""
    pixels = pixel_map(env)
    if pixels is None or frame is None:
        return frame
    out = np.array(frame, copy=True)
    _draw_epsilon(out, pixels, info)
    return out


def _vehicle_legend(env) -> list[LegendItem]:
    """The colours the env draws its vehicles in: ego, driver styles, crashed."""
    from highway_env.vehicle.graphics import VehicleGraphics

    from ..envs.mirrors import STYLE_COLORS
    from ..traffic.drivers import STYLE_NAMES

    items = [LegendItem("ego", VehicleGraphics.EGO_COLOR)]
    items += [LegendItem(STYLE_NAMES[k], c) for k, c in sorted(STYLE_COLORS.items())
              if k < len(STYLE_NAMES)]
    return items + [LegendItem("crashed", VehicleGraphics.RED)]


def _font(size: int):
    import pygame

    if not pygame.font.get_init():
        pygame.font.init()
    return pygame.font.Font(None, size)


def _blit_text(strip: np.ndarray, text: str, col: int, row: int, color) -> int:
    """Draw ``text`` onto ``strip`` (H, W, 3) at pixel (col, row); return its width [px]."""
    import pygame

    surf = _font(16).render(text, True, color, CAPTION_BG)
    img = np.moveaxis(pygame.surfarray.array3d(surf), 0, 1)
    h = min(img.shape[0], strip.shape[0] - row)
    w = min(img.shape[1], strip.shape[1] - col)
    if h > 0 and w > 0:
        strip[row:row + h, col:col + w] = img[:h, :w]
    return img.shape[1]


def caption_strip(width: int, title: str, legend: list[LegendItem]) -> np.ndarray:
    """A ``CAPTION_HEIGHT`` x ``width`` RGB strip: ``title`` on the first line, then a
    swatch of each legend colour followed by its label."""
    strip = np.empty((CAPTION_HEIGHT, width, 3), dtype=np.uint8)
    strip[:] = CAPTION_BG
    _blit_text(strip, title, 4, 3, CAPTION_FG)
    col = 4
    for item in legend:
        strip[21:29, col:col + 10] = item.color
        col += 13
        col += _blit_text(strip, item.label, col, 19, CAPTION_FG) + 10
    return strip


@dataclass(frozen=True)
class RawFrame:
    """A rendered frame before decoration: the image, its pixel mapping (None without a
    viewer), the simulated time [s] and the vehicle legend of the env that drew it."""

    image: np.ndarray
    pixels: PixelMap | None
    time: float
    vehicles: tuple[LegendItem, ...]


def render_raw(env, agent) -> RawFrame:
    """Render the env now; the agent's ``render_overlay`` (if any) is applied here, since it
    reads the env's current state."""
    frame = env.render()
    if frame is None:
        raise RuntimeError("env.render() returned None; make the env with render_mode='rgb_array'")
    frame = np.array(frame, dtype=np.uint8, copy=True)[..., :3]
    overlay = getattr(agent, "render_overlay", None)
    if callable(overlay):
        frame = np.asarray(overlay(frame, env), dtype=np.uint8)[..., :3]
    pixels = pixel_map(env)
    u = getattr(env, "unwrapped", env)
    legend = tuple(_vehicle_legend(env)) if pixels is not None else ()
    return RawFrame(frame, pixels, float(getattr(u, "time", 0.0)), legend)


def decorate(raw: RawFrame, info: Any, agent_name: str = "") -> np.ndarray:
    """``raw`` with ``info`` (a ``PlannerStep``, an ``EpsilonInfo`` or anything else: then
    nothing) drawn on it and, when it has a viewer mapping, the caption strip below."""
    from ..agents.eudm_agents import PlannerStep
    from ..planners.epsilon import EpsilonInfo

    out = np.array(raw.image, copy=True)
    if raw.pixels is None:
        return np.ascontiguousarray(out)
    drawn: list[LegendItem] = []
    decision = None
    if isinstance(info, PlannerStep):
        decision = info.decision
        drawn = draw_decision(out, raw.pixels, decision)
    elif isinstance(info, EpsilonInfo):
        decision = info.decision
        drawn = _draw_epsilon(out, raw.pixels, info)
    title = f"t = {raw.time:5.1f} s"
    if agent_name:
        title = f"{agent_name}   {title}"
    if isinstance(info, (PlannerStep, EpsilonInfo)):
        title += f"   behaviour: {behaviour_label(decision)}"
    strip = caption_strip(out.shape[1], title, list(raw.vehicles) + drawn)
    return np.ascontiguousarray(np.concatenate([out, strip], axis=0))


def capture_frame(env, agent) -> np.ndarray:
    """The env's current RGB frame (H, W, 3 uint8) with the agent's ``last_info`` as it is
    now drawn on it (see ``decorate``), or its ``render_overlay``."""
    return decorate(render_raw(env, agent), getattr(agent, "last_info", None),
                    getattr(agent, "name", ""))


class EpisodeRecorder:
    """``run_episode`` hooks (``on_reset``, ``on_step``) recording one frame per policy step.
    Each frame is drawn with the decision the agent took on the state it shows (the agent's
    ``last_info`` after its next ``act``), so a rollout starts at the ego; the last frame has
    no decision. ``frames()`` returns the decorated frames, captioned with ``label`` (default
    the agent's ``name``)."""

    def __init__(self, env, agent, label: str | None = None) -> None:
        self.env, self.agent = env, agent
        self.label = getattr(agent, "name", "") if label is None else label
        self._raw: list[RawFrame] = []
        self._infos: list[Any] = []

    def on_reset(self, obs, info: dict) -> None:
        self._raw.append(render_raw(self.env, self.agent))

    def on_step(self, step) -> None:
        self._infos.append(getattr(self.agent, "last_info", None))
        self._raw.append(render_raw(self.env, self.agent))

    def frames(self) -> list[np.ndarray]:
        infos = self._infos + [None] * (len(self._raw) - len(self._infos))
        return [decorate(raw, info, self.label) for raw, info in zip(self._raw, infos, strict=True)]


def gif_durations_ms(n: int, fps: float) -> list[int]:
    """Per-frame GIF delays [ms], whole ``GIF_TICK_MS`` units, whose running sum stays within
    half a unit of real time: frame k starts at k / fps [s]."""
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    starts = np.round(np.arange(n + 1) * 1000.0 / fps / GIF_TICK_MS) * GIF_TICK_MS
    return [int(d) for d in np.maximum(np.diff(starts), GIF_TICK_MS)]


def write_video(path: str | os.PathLike, frames: list[np.ndarray], fps: float = 4.0) -> None:
    """Write ``frames`` to ``path`` (format from its extension), via a temporary file, each
    shown for 1 / ``fps`` [s] (GIF: ``gif_durations_ms``)."""
    import imageio.v2 as imageio

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in VIDEO_FORMATS:
        raise ValueError(f"unknown video format {fmt!r}; available: {', '.join(VIDEO_FORMATS)}")
    if not frames:
        raise ValueError("frames must not be empty")
    with atomic_path(path) as tmp:
        if fmt == "gif":
            imageio.mimsave(tmp, frames, format="GIF",
                            duration=gif_durations_ms(len(frames), fps), loop=0)
        else:
            # H.264 needs even sizes: pad by at most one pixel.
            h, w = frames[0].shape[:2]
            pad = ((0, h % 2), (0, w % 2), (0, 0))
            with imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=1,
                                    pixelformat="yuv420p", format="FFMPEG") as writer:
                for f in frames:
                    writer.append_data(np.pad(f, pad, mode="edge") if any(p[1] for p in pad)
                                       else f)
