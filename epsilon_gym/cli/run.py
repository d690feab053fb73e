"""``epsilon-gym run``: one short episode with a built-in agent; prints a summary, writes a GIF."""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import epsilon_gym

from ..agents import available_agents, make_agent
from ..agents.base import planned_this_step, with_agent_config
from .options import parse_json_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", default="epsilon_gym/Highway-v0", help=f"env id, one of {list(epsilon_gym.ENV_IDS)}")
    parser.add_argument("--agent", default="eudm", help="agent name (see `available agents` in the README)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=15.0, help="episode length [s] (default 15)")
    parser.add_argument("--config", default="{}", help="JSON env config overrides")
    parser.add_argument("--out", default="episode.gif", help="GIF (or .mp4) to write; '' for none")


def run(env_id: str, agent_name: str, seed: int, duration: float, config: dict, out: str | None) -> dict:
    """Run one episode; return its summary (and write the video to ``out`` if given)."""
    if env_id not in epsilon_gym.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; available: {', '.join(epsilon_gym.ENV_IDS)}")
    agent = make_agent(agent_name)
    cfg = with_agent_config(agent, {"duration": duration, **config})
    env = gym.make(env_id, config=cfg, render_mode="rgb_array" if out else None)
    obs, info = env.reset(seed=seed)
    agent.reset(env, seed=seed)
    frames, latencies, speeds = [], [], []
    lane_changes = 0
    total_reward = 0.0
    overlay = getattr(agent, "render_overlay", None)
    while True:
        t0 = time.perf_counter()
        action = agent.act(obs, info)
        if planned_this_step(agent):
            latencies.append(1000 * (time.perf_counter() - t0))
        if out:
            frame = env.render()
            frames.append(overlay(frame, env.unwrapped) if overlay else frame)
        obs, reward, terminated, truncated, info = env.step(action)
        total_reward += float(reward)
        speeds.append(info["speed"])
        lane_changes += int(info["lane_change"])
        if terminated or truncated:
            break
    if out:
        frames.append(env.render())
        _write_video(out, frames, fps=int(env.unwrapped.config["policy_frequency"]) * 2)
    env.close()
    return {
        "env": env_id, "agent": agent_name, "seed": seed, "steps": len(speeds),
        "simulated_s": float(info["time"]), "collision": bool(info["crashed"]),
        "offroad": bool(info["offroad"]), "mean_speed_mps": float(np.mean(speeds)),
        "progress_m": float(info["progress"]), "lane_changes": lane_changes,
        "return": total_reward, "median_decision_ms": float(np.median(latencies)),
        "video": out or None,
    }


def _write_video(path: str, frames: list[np.ndarray], fps: int) -> None:
    import imageio.v2 as imageio

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = f"{path}.tmp{os.path.splitext(path)[1]}"
    if path.endswith(".mp4"):
        imageio.mimwrite(tmp, frames, fps=fps, macro_block_size=1)
    else:
        imageio.mimwrite(tmp, frames, duration=1000 / fps, loop=0)
    os.replace(tmp, path)


def main(args: argparse.Namespace) -> int:
    config = parse_json_config(args.config)
    if args.agent not in available_agents() and not args.agent.startswith("sb3:"):
        raise ValueError(f"unknown agent {args.agent!r}; available: {', '.join(available_agents())}")
    summary = run(args.env, args.agent, args.seed, args.duration, config, args.out or None)
    width = max(len(k) for k in summary)
    for k, v in summary.items():
        print(f"{k:<{width}}  {v:.2f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    return 0
