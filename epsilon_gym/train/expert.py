"""``ExpertActionWrapper``: the expert's action for the current state, in ``info``.

The expert (any ``make_agent`` name) is queried after every ``reset`` and ``step`` on the state
the env is in now, whatever action was applied, so a learner can drive while the expert labels
(DAgger). Under ``SubprocVecEnv`` it runs next to its env. See docs/design/train.md.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np

EXPERT_KEY = "expert_action"
LATENCY_KEY = "expert_latency_s"


class ExpertActionWrapper(gym.Wrapper):
    """Adds ``info["expert_action"]`` (the expert's action for the returned observation's
    state) and ``info["expert_latency_s"]``. ``label_terminal=False`` skips the (unused)
    label of terminal states; their ``expert_action`` is then ``None``."""

    def __init__(self, env: gym.Env, expert_name: str, label_terminal: bool = False,
                 **expert_kwargs: Any) -> None:
        super().__init__(env)
        from ..agents import make_agent

        self.expert_name = expert_name
        self.expert = make_agent(expert_name, **expert_kwargs)
        self.label_terminal = label_terminal

    def _label(self, obs, info: dict) -> dict:
        t = time.perf_counter()
        action = self.expert.act(obs, info)
        info = dict(info)
        info[EXPERT_KEY] = np.asarray(action).copy() if np.ndim(action) else action
        info[LATENCY_KEY] = time.perf_counter() - t
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.expert.reset(self.env, seed=seed)
        return obs, self._label(obs, info)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if (terminated or truncated) and not self.label_terminal:
            info = {**info, EXPERT_KEY: None, LATENCY_KEY: 0.0}
        else:
            info = self._label(obs, info)
        return obs, reward, terminated, truncated, info
