"""Scripted baselines: ``random``, ``idm`` (IDM + MOBIL ego in the semantic action space) and the
constant policies ``keep-accelerate`` (semantic action 0) and ``zero`` (zero continuous action)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from ..traffic.ego_control import ACCELERATE, action_index
from ..traffic.from_scene import traffic_from_scene
from ..traffic.neighbours import lane_frame
from ..traffic.sim import driver_accelerations
from ..traffic.state import KEEP, LEFT, RIGHT


class RandomAgent:
    """Uniformly random actions from ``env.action_space``, seeded by ``reset``."""

    def __init__(self) -> None:
        self.space: gym.Space | None = None

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        self.space = env.action_space
        self.space.seed(seed)

    def act(self, observation, info: dict):
        return self.space.sample()


def require_action_type(env: gym.Env, agent: str, kind: str) -> None:
    """``ValueError`` unless ``env`` uses the action type ``kind`` (e.g. "semantic")."""
    used = env.unwrapped.config["action"]["type"]
    if used != kind:
        raise ValueError(f"agent {agent!r} acts in the {kind!r} action space; this env uses "
                         f"{used!r}. Make the env with config={{'action': {{'type': {kind!r}}}}}")


class ConstantSemanticAgent:
    """Always the same semantic action (``traffic.ego_control.action_index(lateral, lon)``)."""

    def __init__(self, action: int = 0, name: str = "keep-accelerate") -> None:
        self.action, self.name = int(action), name

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        require_action_type(env, self.name, "semantic")

    def act(self, observation, info: dict) -> int:
        return self.action


def keep_accelerate() -> ConstantSemanticAgent:
    """``keep-accelerate``: keep lane, accelerate (semantic action 0: the ego controller's IDM
    car following toward the desired speed); the constant policy learners tend to collapse to."""
    return ConstantSemanticAgent(action_index(KEEP, ACCELERATE), "keep-accelerate")


class ZeroAgent:
    """``zero``: the zero action of a ``continuous`` env (no acceleration, no steering)."""

    def __init__(self) -> None:
        self.space: gym.Space | None = None

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        require_action_type(env, "zero", "continuous")
        self.space = env.action_space

    def act(self, observation, info: dict) -> np.ndarray:
        return np.zeros(self.space.shape, dtype=self.space.dtype)


class IdmAgent:
    """IDM car following + MOBIL lane changes for the ego, from the perceived scene.

    Longitudinal: always ``accelerate`` (the ego controller's IDM toward the reference speed).
    Lateral: MOBIL (politeness 0.5 toward the other drivers, threshold 0.2 m/s^2, safe braking
    2 m/s^2) evaluated with ``traffic.sim`` on the perceived vehicles; an ongoing lane change
    is continued until the ego reaches the target lane.
    """

    MOBIL = dict(politeness=0.5, lc_threshold=0.2, b_safe=2.0)

    def __init__(self) -> None:
        self.env = None

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        require_action_type(env, "idm", "semantic")
        self.env = env.unwrapped

    def act(self, observation, info: dict) -> int:
        scene = self.env.perceive()
        e = scene.ego
        road = scene.road
        if e.target_lane != e.lane:  # finish the ongoing lane change
            lateral = LEFT if road.lanes[e.lane].left == e.target_lane else RIGHT
            return action_index(lateral, ACCELERATE)
        tr = traffic_from_scene(scene)
        tr.mobil[0] = True
        tr.lc_timer[0] = 0.0
        for k, v in self.MOBIL.items():
            getattr(tr, k)[0] = v
        choice = int(driver_accelerations(road, tr, lane_frame(road, tr)).target_lane[0])
        lateral = KEEP
        if choice != e.lane:
            lateral = LEFT if road.lanes[e.lane].left == choice else RIGHT
        return action_index(lateral, ACCELERATE)
