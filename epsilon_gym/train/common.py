"""Shared helpers for collection and training: env factories, space checks, JSON/YAML and
model writers (atomic, through ``epsilon_gym.atomic``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml

from ..agents import episode
from ..atomic import atomic_path, write_text
from ..atomic import write_json as atomic_write_json

# How the worlds of a training run are stepped (``vec_env``; ``rl.make_vec_env``): one batched
# vector env, one process per env, or the envs in sequence in this process.
VEC_KINDS = ("native", "subproc", "dummy")


def make_env(env_id: str, env_config: dict | None = None) -> gym.Env:
    """``agents.episode.make_env`` (an unknown id raises ``ValueError`` listing the ids)."""
    return episode.make_env(env_id, dict(env_config or {}))


@dataclass
class EnvFactory:
    """Picklable env constructor for ``SubprocVecEnv``: ``make_env`` plus, optionally, an
    ``ExpertActionWrapper`` (``expert``) and SB3's ``Monitor`` (``monitor``)."""

    env_id: str
    env_config: dict = field(default_factory=dict)
    expert: str | None = None
    monitor: bool = True

    def __call__(self) -> gym.Env:
        env = make_env(self.env_id, self.env_config)
        if self.expert:
            from .expert import ExpertActionWrapper

            env = ExpertActionWrapper(env, self.expert)
        if self.monitor:
            from stable_baselines3.common.monitor import Monitor

            env = Monitor(env)
        return env


def env_spaces(env_id: str, env_config: dict | None) -> tuple[gym.Space, gym.Space]:
    """(observation_space, action_space) of ``env_id`` under ``env_config``."""
    env = make_env(env_id, env_config)
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def action_type(env_config: dict | None) -> str:
    """The action type named by an env config (``semantic`` when unset)."""
    return ((env_config or {}).get("action") or {}).get("type", "semantic")


def check_spaces(what: str, obs_space: gym.Space, act_space: gym.Space, env_id: str,
                 env_obs: gym.Space, env_act: gym.Space, hint: str = "") -> None:
    """Raise ``ValueError`` naming both sides if ``what``'s spaces differ from the env's."""
    problems = []
    if obs_space != env_obs:
        problems.append(f"observation space {obs_space} vs the env's {env_obs}")
    if act_space != env_act:
        problems.append(f"action space {act_space} vs the env's {env_act}")
    if problems:
        raise ValueError(f"{what} does not match {env_id}: " + "; ".join(problems)
                         + (f". {hint}" if hint else ""))


def write_yaml(path: str | Path, data: Any) -> None:
    """Write ``data`` (numpy scalars allowed) to ``path`` as YAML, atomically."""
    write_text(path, yaml.safe_dump(to_plain(data), sort_keys=False))


def write_json(path: str | Path, data: Any) -> None:
    """Write ``data`` (numpy scalars allowed) to ``path`` as indented JSON, atomically."""
    atomic_write_json(path, to_plain(data), indent=2)


def to_plain(x: Any) -> Any:
    """``x`` with numpy scalars as Python numbers and tuples as lists (for YAML/JSON)."""
    if isinstance(x, dict):
        return {str(k): to_plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_plain(v) for v in x]
    if hasattr(x, "item") and callable(x.item):
        return x.item()
    return x


def save_model(model, path: str | Path, meta: dict | None = None) -> Path:
    """Save an SB3 model atomically to ``path`` (a ``.zip``) and, with ``meta``, a sidecar
    ``<path>.json`` (algorithm, env id, env config) that ``Sb3Agent`` reads."""
    path = Path(path)
    with atomic_path(path) as tmp:
        model.save(tmp)
    if meta is not None:
        write_json(sidecar_path(path), meta)
    return path


def sidecar_path(model_path: str | Path) -> Path:
    """``DIR/model.zip`` -> ``DIR/model.json``."""
    p = Path(model_path)
    return p.with_suffix(".json")


def set_torch_threads(n: int = 1) -> None:
    """Small MLPs on a shared 2-core machine: one intra-op thread is fastest."""
    import torch

    torch.set_num_threads(max(1, n))
