"""The one episode loop: an agent driving one seeded episode of an env.

``run_episode`` is what ``run``, ``evaluate``, ``collect``, the benchmarks and the belief
calibration all drive; callers observe it through ``on_reset`` / ``on_step`` hooks.
"""

from __future__ import annotations

import random
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .base import Agent, planned_this_step, with_agent_config

MAX_STEPS = 100_000  # safety cap on the policy steps of one episode


@dataclass(frozen=True)
class Step:
    """One policy step: ``action`` given after ``index`` earlier steps, and what the env returned.
    ``act_s`` [s]: wall time of ``agent.act``; ``planned``: whether that call ran the planner
    (see ``planned_this_step``); ``step_s`` [s]: wall time of ``env.step``."""

    index: int
    action: Any
    observation: Any
    reward: float
    terminated: bool
    truncated: bool
    info: dict
    act_s: float
    planned: bool
    step_s: float = 0.0


@dataclass
class Episode:
    """What one episode did. ``latencies`` [s]: wall time of the ``act`` calls that planned;
    ``act_s`` [s]: all ``act`` calls; ``info``: the last info (the reset info if no step ran)."""

    seed: int | None
    steps: int = 0
    episode_return: float = 0.0
    terminated: bool = False
    truncated: bool = False
    stopped: bool = False  # an ``on_step`` hook ended it early
    info: dict = field(default_factory=dict)
    latencies: list[float] = field(default_factory=list)
    act_s: float = 0.0


def seed_globals(seed: int) -> None:
    """Seed Python's, numpy's and (if loaded) torch's global RNGs with ``seed``."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    if "torch" in sys.modules:
        sys.modules["torch"].manual_seed(seed)


def registered_env_ids() -> list[str]:
    """The registered namespaced env ids (``epsilon_gym/*``, plugins), gymnasium's own left out."""
    import gymnasium as gym

    import epsilon_gym  # noqa: F401  (registers the ids)

    return sorted(i for i, spec in gym.registry.items()
                  if spec.namespace and not str(spec.entry_point).startswith("gymnasium."))


def check_env_id(env_id: str) -> None:
    """``ValueError`` if ``env_id`` is not registered, listing ``registered_env_ids()``."""
    import gymnasium as gym

    import epsilon_gym  # noqa: F401  (registers the ids)

    try:
        gym.spec(env_id)
    except gym.error.Error as exc:
        raise ValueError(f"unknown env id {env_id!r} ({exc}); available: "
                         f"{', '.join(registered_env_ids())}") from None


def make_env(env_id: str, config: dict | None = None, render_mode: str | None = None):
    """``gym.make(env_id, config=config, render_mode=...)``, leaving out what is empty; an
    unknown id raises ``ValueError`` (``check_env_id``)."""
    import gymnasium as gym

    check_env_id(env_id)
    kwargs: dict[str, Any] = {"render_mode": render_mode} if render_mode else {}
    if config:
        kwargs["config"] = config
    return gym.make(env_id, **kwargs)


def run_episode(env, agent: Agent, seed: int | None, *,
                on_reset: Callable[[Any, dict], None] | None = None,
                on_step: Callable[[Step], bool | None] | None = None,
                max_steps: int = MAX_STEPS) -> Episode:
    """Drive ``agent`` in ``env`` for one episode reset with ``seed``.

    Order: global RNGs seeded, ``env.reset(seed=seed)``, ``env.action_space.seed(seed)``,
    ``agent.reset(env, seed)``, ``on_reset(obs, info)``; then act / step / ``on_step(step)``
    until the episode ends, ``on_step`` returns True (``stopped``) or ``max_steps`` steps ran
    (``RuntimeError``). The env is not closed."""
    if seed is not None:
        seed_globals(seed)
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    agent.reset(env, seed=seed)
    if on_reset is not None:
        on_reset(obs, info)
    ep = Episode(seed=seed, info=info)
    while not (ep.terminated or ep.truncated):
        if ep.steps >= max_steps:
            raise RuntimeError(f"episode with seed {seed} exceeded {max_steps} steps "
                               "without ending")
        t0 = time.perf_counter()
        action = agent.act(obs, info)
        act_s = time.perf_counter() - t0
        planned = planned_this_step(agent)
        t1 = time.perf_counter()
        obs, reward, terminated, truncated, info = env.step(action)
        step_s = time.perf_counter() - t1
        step = Step(ep.steps, action, obs, float(reward), bool(terminated), bool(truncated), info,
                    act_s, planned, step_s)
        ep.steps += 1
        ep.episode_return += step.reward
        ep.terminated, ep.truncated, ep.info = step.terminated, step.truncated, info
        ep.act_s += act_s
        if planned:
            ep.latencies.append(act_s)
        if on_step is not None and on_step(step):
            ep.stopped = True
            break
    return ep


def play(agent: Agent | str, env_id: str, seed: int | None, config: dict | None = None, *,
         render_mode: str | None = None, **hooks: Any) -> Episode:
    """Build ``agent`` (a name for ``make_agent``, or an agent) and ``env_id`` with the agent's
    ``env_config`` under ``config``, run one episode (``run_episode``'s hooks), close the env."""
    if isinstance(agent, str):
        from . import make_agent

        agent = make_agent(agent)
    env = make_env(env_id, with_agent_config(agent, config), render_mode)
    try:
        return run_episode(env, agent, seed, **hooks)
    finally:
        env.close()
