"""``sb3:<path/to/model.zip>`` agents: a stable-baselines3 PPO, DQN or SAC model.

The algorithm comes from the sidecar ``<model>.json`` written by ``epsilon-gym train`` (keys
``algo``, ``env_id``, ``env_config``); without one, PPO, DQN and SAC are tried in turn. On
``reset`` the model's spaces are checked against the env's (``ValueError`` naming both and the
env config the model was trained with). Actions are ``model.predict(obs, deterministic=True)``.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

ALGOS = ("ppo", "dqn", "sac")


def _algo_class(name: str):
    import stable_baselines3 as sb3

    return {"ppo": sb3.PPO, "dqn": sb3.DQN, "sac": sb3.SAC}[name]


def resolve_model_path(path: str | Path) -> Path:
    """The model file ``path`` names: ``path`` itself, or ``path.zip`` when only that exists."""
    p = Path(path)
    return p.with_suffix(".zip") if not p.is_file() and p.with_suffix(".zip").is_file() else p


def load_model(path: str | Path, algo: str | None = None):
    """(model, algo name) for an SB3 ``.zip`` (algo from the sidecar, the argument, or by
    trying each)."""
    p = resolve_model_path(path)
    if not p.is_file():
        raise FileNotFoundError(f"SB3 model {str(path)!r} does not exist")
    if not zipfile.is_zipfile(p):
        raise ValueError(f"{str(p)!r} is not an SB3 model .zip")
    meta = read_sidecar(p)
    algo = algo or meta.get("algo")
    candidates = [algo] if algo else list(ALGOS)
    errors = []
    for name in candidates:
        if name not in ALGOS:
            raise ValueError(f"unknown SB3 algorithm {name!r} for {p}; expected one of {ALGOS}")
        try:
            return _algo_class(name).load(p, device="cpu"), name
        except Exception as exc:  # wrong algorithm for this zip: try the next one
            errors.append(f"{name}: {type(exc).__name__}: {exc}")
    raise ValueError(f"could not load {p} as an SB3 {'/'.join(candidates)} model "
                     f"({'; '.join(errors)})")


def read_sidecar(model_path: str | Path) -> dict:
    """The ``<model>.json`` next to ``model_path`` (``{}`` when absent)."""
    side = Path(model_path).with_suffix(".json")
    if side.is_file():
        try:
            return json.loads(side.read_text())
        except json.JSONDecodeError:
            return {}
    return {}


class Sb3Agent:
    """A trained SB3 model as an ``Agent`` (observation-only, deterministic)."""

    def __init__(self, path: str, algo: str | None = None, deterministic: bool = True,
                 torch_threads: int | None = 1) -> None:
        if torch_threads:
            import torch

            torch.set_num_threads(torch_threads)
        self.path = str(path)
        self.model, self.algo = load_model(path, algo)
        self.meta = read_sidecar(Path(path))
        self.deterministic = deterministic

    def check_spaces(self, env: gym.Env) -> None:
        """``ValueError`` if the env's observation or action space differs from the model's."""
        problems = []
        if self.model.observation_space != env.observation_space:
            problems.append(f"observation space {self.model.observation_space} vs the env's "
                            f"{env.observation_space}")
        if self.model.action_space != env.action_space:
            problems.append(f"action space {self.model.action_space} vs the env's "
                            f"{env.action_space}")
        if problems:
            trained = self.meta.get("env_config")
            hint = (f"; the model was trained with env config {json.dumps(trained)} "
                    "(pass the same action/observation settings, e.g. evaluate --env-config)"
                    if trained is not None else "")
            raise ValueError(f"sb3 model {self.path} does not fit this env: "
                             + "; ".join(problems) + hint)

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        self.check_spaces(env)

    def act(self, observation: Any, info: dict) -> Any:
        action, _ = self.model.predict(np.asarray(observation), deterministic=self.deterministic)
        if isinstance(self.model.action_space, gym.spaces.Discrete):
            return int(np.asarray(action).reshape(()))
        return np.asarray(action)
