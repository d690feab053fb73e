"""Agents: the ``Agent`` protocol and ``make_agent`` to build one by name."""

from .base import Agent, available_agents, make_agent, register_agent

__all__ = ["Agent", "available_agents", "make_agent", "register_agent"]
