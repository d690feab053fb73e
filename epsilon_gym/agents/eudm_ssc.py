"""The full EPSILON expert ``eudm+ssc``: ``planners.epsilon.EpsilonPipeline`` wired to the env.

It drives the ``continuous`` action at 10 Hz (``env_config``); each ``act`` is one pipeline
step on ``env.unwrapped.perceive()``, and ``last_info`` is that step's ``EpsilonInfo``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..planners.control.fallback import FallbackConfig
from ..planners.control.tracker import TrackerConfig
from ..planners.epsilon import EpsilonConfig, EpsilonInfo, EpsilonPipeline
from ..planners.ssc.planner import SscConfig
from ..traffic.scene import Trajectory
from .scripted import require_action_type


class EudmSscAgent:
    """EUDM + SSC + tracker. ``eudm_config`` goes to ``EudmPlanner``; the other arguments are
    the ``EpsilonConfig`` fields (``ssc_config``, ``tracker_config``, ``fallback_config`` its
    ``ssc``, ``tracker``, ``fallback``)."""

    # merged by the runners (with_agent_config); 10 Hz: see docs/design/epsilon.md
    env_config = {"action": {"type": "continuous"}, "policy_frequency": 10}

    def __init__(self, eudm_config: Any = None, ssc_config: SscConfig | None = None,
                 tracker_config: TrackerConfig | None = None,
                 fallback_config: FallbackConfig | None = None, strict: bool = False,
                 lc_hold: float = 2.0, replan_period: float = 0.5,
                 conflict_horizon: float = 2.0, urgent_decel: float = 3.0,
                 intention_range: float = 40.0) -> None:
        self.eudm_config = eudm_config
        self.config = EpsilonConfig(
            ssc=ssc_config, tracker=tracker_config, fallback=fallback_config, strict=strict,
            lc_hold=lc_hold, replan_period=replan_period, conflict_horizon=conflict_horizon,
            urgent_decel=urgent_decel, intention_range=intention_range)
        self.env = None
        self.pipeline: EpsilonPipeline | None = None
        self.last_info: EpsilonInfo | None = None

    @property
    def trajectory(self) -> Trajectory | None:
        """The trajectory being tracked (None before the first step)."""
        return self.pipeline.trajectory if self.pipeline is not None else None

    def reset(self, env, seed: int | None = None) -> None:
        from ..planners.eudm import EudmPlanner

        require_action_type(env, "eudm+ssc", "continuous")
        config = env.unwrapped.config
        self.env = env
        dt = 1.0 / float(config.get("policy_frequency", 2))
        self.pipeline = EpsilonPipeline(EudmPlanner(self.eudm_config), self.config, dt)
        self.last_info = None

    def act(self, observation: Any, info: dict) -> np.ndarray:
        if self.pipeline is None:
            raise RuntimeError("EudmSscAgent.act called before reset(env)")
        action, self.last_info = self.pipeline.step(self.env.unwrapped.perceive())
        return action
