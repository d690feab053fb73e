"""Planner experts as agents: ``eudm``, ``eudm-nocfb``, ``eudm-oracle`` and ``mpdm``.

Each replans every env step from ``env.unwrapped.perceive()`` and returns the decision's
first semantic action (``Discrete(9)`` index); ``last_info`` is a ``PlannerStep`` (the
``Decision`` and the wall time of the call). They need the env's ``semantic`` action type.
The planner is built once and ``reset`` at every episode.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import gymnasium as gym

from ..planners.behaviour import BehaviourPlanner
from ..planners.decision import Decision
from .scripted import require_action_type


@dataclass(frozen=True)
class PlannerStep:
    """One ``act`` of a planner agent: the ``decision`` taken and ``decision_ms``, the wall time
    [ms] of the call (perception included). Planner agents plan at every step."""

    decision: Decision
    decision_ms: float
    replanned: bool = True


class _PlannerAgent:
    name = "planner"

    def __init__(self, **planner_kwargs) -> None:
        self.planner_kwargs = planner_kwargs
        self.planner = None
        self.env = None
        self.last_info: PlannerStep | None = None

    def _make_planner(self) -> BehaviourPlanner:
        raise NotImplementedError

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        require_action_type(env, self.name, "semantic")
        self.env = env.unwrapped
        if self.planner is None:
            self.planner = self._make_planner()
        self.planner.reset(seed)
        self.last_info = None

    def _plan(self, scene) -> Decision:
        return self.planner.plan(scene)

    def act(self, observation, info: dict) -> int:
        if self.planner is None:
            raise RuntimeError(f"agent {self.name!r}: call reset(env, seed) before act()")
        t0 = time.perf_counter()
        decision = self._plan(self.env.perceive())
        self.last_info = PlannerStep(decision, 1e3 * (time.perf_counter() - t0))
        return int(decision.action)


class EudmAgent(_PlannerAgent):
    """EUDM with conditional focused branching (``EudmPlanner(use_cfb=True)``)."""

    name = "eudm"

    def _make_planner(self):
        from ..planners.eudm import EudmPlanner

        return EudmPlanner(use_cfb=True, **self.planner_kwargs)


class EudmNoCfbAgent(_PlannerAgent):
    """EUDM as released: one scenario, EPSILON's hard intention rule."""

    name = "eudm-nocfb"

    def _make_planner(self):
        from ..planners.eudm import EudmPlanner

        return EudmPlanner(use_cfb=False, **self.planner_kwargs)


class EudmOracleAgent(_PlannerAgent):
    """EUDM on the env's true driver parameters and intentions (upper bound)."""

    name = "eudm-oracle"

    def _make_planner(self):
        from ..planners.eudm import EudmPlanner

        return EudmPlanner(oracle=True, **self.planner_kwargs)

    def _plan(self, scene) -> Decision:
        return self.planner.plan(scene, oracle_state=self.env.oracle_state())


class MpdmAgent(_PlannerAgent):
    """MPDM: three lateral policies over one 4 s layer, no tree, no CFB."""

    name = "mpdm"

    def _make_planner(self):
        from ..planners.mpdm import MpdmPlanner

        return MpdmPlanner(**self.planner_kwargs)
