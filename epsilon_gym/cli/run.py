"""``epsilon-gym run``: one short episode with a built-in agent; prints a summary, writes a GIF."""

from __future__ import annotations

import argparse

import numpy as np

import epsilon_gym

from ..agents import make_agent
from ..agents.base import with_agent_config
from ..agents.episode import Step, make_env, run_episode
from .options import add_env_config, env_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``run`` options to ``parser``."""
    parser.add_argument("--env", default="epsilon_gym/Highway-v0",
                        help=f"env id, one of {list(epsilon_gym.ENV_IDS)}")
    parser.add_argument("--agent", default="eudm",
                        help="agent name (`epsilon-gym evaluate --list` lists them)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=15.0,
                        help="episode length [s] (default 15)")
    add_env_config(parser)
    parser.add_argument("--out", default="episode.gif",
                        help="GIF (or .mp4) to write; '' for none")


def run(env_id: str, agent_name: str, seed: int, duration: float, config: dict,
        out: str | None) -> dict:
    """Run one episode; return its summary (and write the video to ``out`` if given: one frame
    per policy step, played in real time, with what the planner decided drawn on it)."""
    from ..eval.video import EpisodeRecorder, write_video

    agent = make_agent(agent_name)
    cfg = with_agent_config(agent, {"duration": duration, **config})
    env = make_env(env_id, cfg, render_mode="rgb_array" if out else None)
    recorder = EpisodeRecorder(env, agent, agent_name) if out else None
    speeds: list[float] = []
    lane_changes = 0

    def on_step(step: Step) -> None:
        nonlocal lane_changes
        speeds.append(step.info["speed"])
        lane_changes += int(step.info["lane_change"])
        if recorder is not None:
            recorder.on_step(step)

    try:
        ep = run_episode(env, agent, seed, on_reset=recorder.on_reset if recorder else None,
                         on_step=on_step)
        if recorder is not None:
            write_video(out, recorder.frames(),
                        fps=float(env.unwrapped.config["policy_frequency"]))
    finally:
        env.close()
    info = ep.info
    return {
        "env": env_id, "agent": agent_name, "seed": seed, "steps": ep.steps,
        "simulated_s": float(info["time"]), "collision": bool(info["crashed"]),
        "offroad": bool(info["offroad"]), "mean_speed_mps": float(np.mean(speeds)),
        "progress_m": float(info["progress"]), "lane_changes": lane_changes,
        "return": ep.episode_return,
        "median_decision_ms": float(1e3 * np.median(ep.latencies)),
        "video": out or None,
    }


def main(args: argparse.Namespace) -> int:
    """Run ``epsilon-gym run``; 0 on success."""
    config = env_config(args)
    summary = run(args.env, args.agent, args.seed, args.duration, config, args.out or None)
    width = max(len(k) for k in summary)
    for k, v in summary.items():
        print(f"{k:<{width}}  {v:.2f}" if isinstance(v, float) else f"{k:<{width}}  {v}")
    return 0
