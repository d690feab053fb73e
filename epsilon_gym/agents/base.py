"""The Agent protocol and the name registry behind ``make_agent``.

Agents are registered by name with a factory; factories import their heavy modules lazily so
that ``import epsilon_gym.agents`` stays cheap. ``sb3:<path/to/model.zip>`` loads a
stable-baselines3 model.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym


@runtime_checkable
class Agent(Protocol):
    """A driving policy. ``reset`` is called after each ``env.reset``; ``act`` returns an action
    in ``env.action_space``. Agents may read ``env.unwrapped.perceive()`` (experts) or only the
    observation (learners). Optional attributes: ``last_info`` (per-decision diagnostics, a
    typed record such as ``PlannerStep`` or ``EpsilonInfo``), ``env_config`` (env config the
    agent needs, e.g. ``{"action": {"type": "continuous"}}``, merged under the user's config by
    the runners, see ``with_agent_config``) and ``render_overlay(frame, env) -> frame``."""

    def reset(self, env: gym.Env, seed: int | None = None) -> None: ...

    def act(self, observation: Any, info: dict) -> Any: ...


# name -> "module:callable" (lazy) or a callable(**kwargs) -> Agent
_REGISTRY: dict[str, str | Callable[..., Agent]] = {
    "random": "epsilon_gym.agents.scripted:RandomAgent",
    "idm": "epsilon_gym.agents.scripted:IdmAgent",
    "keep-accelerate": "epsilon_gym.agents.scripted:keep_accelerate",
    "zero": "epsilon_gym.agents.scripted:ZeroAgent",
    "mpdm": "epsilon_gym.agents.eudm_agents:MpdmAgent",
    "eudm": "epsilon_gym.agents.eudm_agents:EudmAgent",
    "eudm-nocfb": "epsilon_gym.agents.eudm_agents:EudmNoCfbAgent",
    "eudm-oracle": "epsilon_gym.agents.eudm_agents:EudmOracleAgent",
    "eudm+ssc": "epsilon_gym.agents.eudm_ssc:EudmSscAgent",
}


def register_agent(name: str, factory: str | Callable[..., Agent]) -> None:
    """Register ``factory`` (a callable or a "module:callable" path) under ``name``."""
    _REGISTRY[name] = factory


def available_agents() -> list[str]:
    """Registered agent names, plus the ``sb3:<model.zip>`` form."""
    return sorted(_REGISTRY) + ["sb3:<path/to/model.zip>"]


def _resolve(factory: str | Callable[..., Agent]) -> Callable[..., Agent]:
    if callable(factory):
        return factory
    module, attr = factory.split(":")
    return getattr(importlib.import_module(module), attr)


def with_agent_config(agent: Agent, config: dict | None) -> dict:
    """The env config to run ``agent`` with: its ``env_config`` (if any) updated by ``config``."""
    return {**dict(getattr(agent, "env_config", None) or {}), **dict(config or {})}


def planned_this_step(agent: Agent) -> bool:
    """Whether the agent's last ``act`` ran its planner (agents that track a stored plan
    between replans, like ``eudm+ssc``, say ``last_info.replanned = False``; a plugin's
    ``last_info`` may also be a dict with a "replanned" key); the decision latency statistics
    use only these calls."""
    info = getattr(agent, "last_info", None)
    if isinstance(info, dict):
        return bool(info.get("replanned", True))
    return bool(getattr(info, "replanned", True))


def make_agent(name: str, **kwargs: Any) -> Agent:
    """Build an agent by name (see ``available_agents()``); kwargs go to its constructor."""
    if name.startswith("sb3:"):
        from .sb3_agent import Sb3Agent

        return Sb3Agent(name[len("sb3:"):], **kwargs)
    if name not in _REGISTRY:
        raise ValueError(f"unknown agent {name!r}; available: {', '.join(available_agents())}")
    return _resolve(_REGISTRY[name])(**kwargs)
