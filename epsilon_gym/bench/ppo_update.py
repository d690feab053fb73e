"""Cost of PPO's gradient updates alone: ``PPO.train()`` on a rollout buffer filled with
synthetic samples (no env steps), per rollout shape ``n_envs x n_steps`` and optimiser shape
``batch_size x n_epochs``, on ``hyperparams/ppo.yml``'s network
(``python -m epsilon_gym.bench.ppo_update 128x64x512x5 2x256x64x10``; docs/training.md)."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

import numpy as np

ENV = "epsilon_gym/Highway-v0"


@dataclass(frozen=True)
class UpdateShape:
    """Worlds, steps per world per rollout, minibatch size and epochs of one PPO update."""

    n_envs: int
    n_steps: int
    batch_size: int
    n_epochs: int

    @classmethod
    def parse(cls, text: str) -> UpdateShape:
        """``"128x64x512x5"`` (n_envs x n_steps x batch_size x n_epochs)."""
        parts = text.split("x")
        if len(parts) != 4 or not all(p.isdigit() and int(p) > 0 for p in parts):
            raise ValueError(f"update shape {text!r}: use N_ENVSxN_STEPSxBATCHxEPOCHS with "
                             "positive integers, e.g. 128x64x512x5")
        return cls(*map(int, parts))


@dataclass(frozen=True)
class UpdateCost:
    """The fastest of ``repeats`` calls of ``PPO.train()`` on one filled buffer: wall and
    process CPU time [s], and both scaled to minutes per 1 M samples."""

    shape: UpdateShape
    repeats: int
    wall_s: float
    cpu_s: float

    @property
    def samples(self) -> int:
        return self.shape.n_envs * self.shape.n_steps

    def per_million_min(self, seconds: float) -> float:
        return seconds * 1e6 / self.samples / 60


def update_cost(shape: UpdateShape, repeats: int = 3, seed: int = 0) -> UpdateCost:
    """Time ``PPO.train()`` on a buffer of ``shape`` filled with seeded Gaussian observations
    and rewards (values and log-probs from the policy itself), one torch thread."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    from ..train.common import set_torch_threads
    from ..train.config import resolve
    from ..train.rl import model_kwargs
    from ..train.vec_env import make_sb3_vec_env

    set_torch_threads(1)
    cfg = resolve("ppo", ENV, {"n_envs": shape.n_envs, "n_steps": shape.n_steps,
                               "batch_size": shape.batch_size, "n_epochs": shape.n_epochs})
    venv = make_sb3_vec_env(ENV, {}, shape.n_envs, seed=seed, monitor=False)
    try:
        model = PPO(env=venv, seed=seed, device="cpu", **model_kwargs("ppo", cfg))
        model.set_logger(Logger(None, []))  # train() logs to it; no SB3-* folder in the tmp dir
        model._setup_learn(shape.n_envs * shape.n_steps)
        rng = np.random.default_rng(seed)
        buffer = model.rollout_buffer
        buffer.reset()
        size = (shape.n_envs, *venv.observation_space.shape)
        for t in range(shape.n_steps):
            obs = rng.standard_normal(size).astype(np.float32)
            with torch.no_grad():
                actions, values, log_probs = model.policy(torch.as_tensor(obs))
            buffer.add(obs, actions.numpy(), rng.standard_normal(shape.n_envs).astype(np.float32),
                       np.full(shape.n_envs, t == 0), values, log_probs)
        buffer.compute_returns_and_advantage(values, np.zeros(shape.n_envs, bool))
        walls, cpus = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            model.train()
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
    finally:
        venv.close()
    return UpdateCost(shape, repeats, min(walls), min(cpus))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("shapes", nargs="+", metavar="N_ENVSxN_STEPSxBATCHxEPOCHS")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    shapes = [UpdateShape.parse(s) for s in args.shapes]
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    print("| n_envs x n_steps | batch | epochs | train() wall [s] | CPU [s] "
          "| wall min / 1 M samples | CPU min / 1 M samples |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for shape in shapes:
        c = update_cost(shape, args.repeats)
        print(f"| {shape.n_envs} x {shape.n_steps} | {shape.batch_size} | {shape.n_epochs} "
              f"| {c.wall_s:.2f} | {c.cpu_s:.2f} | {c.per_million_min(c.wall_s):.1f} "
              f"| {c.per_million_min(c.cpu_s):.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
