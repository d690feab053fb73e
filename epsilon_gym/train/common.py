"""Shared helpers for collection and training: env factories, space checks, atomic writes."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml


def make_env(env_id: str, env_config: dict | None = None) -> gym.Env:
    """``gym.make(env_id, config=env_config)`` (no ``config`` kwarg when empty); registers the
    epsilon_gym ids first. Unknown ids raise ``ValueError`` listing the epsilon_gym ids."""
    import epsilon_gym

    if env_id not in gym.registry:
        raise ValueError(f"unknown env id {env_id!r}; epsilon_gym ids: {', '.join(epsilon_gym.ENV_IDS)}")
    return gym.make(env_id, config=dict(env_config)) if env_config else gym.make(env_id)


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


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and ``os.replace`` (never half-written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_yaml(path: str | Path, data: Any) -> None:
    atomic_write_text(path, yaml.safe_dump(_plain(data), sort_keys=False))


def write_json(path: str | Path, data: Any) -> None:
    atomic_write_text(path, json.dumps(_plain(data), indent=2) + "\n")


def _plain(x: Any) -> Any:
    """Convert numpy scalars/tuples for YAML/JSON dumping."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if hasattr(x, "item") and callable(x.item):
        return x.item()
    return x


def save_model(model, path: str | Path, meta: dict | None = None) -> Path:
    """Save an SB3 model atomically to ``path`` (a ``.zip``) and, with ``meta``, a sidecar
    ``<path>.json`` (algorithm, env id, env config) that ``Sb3Agent`` reads."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.zip")
    model.save(tmp)
    os.replace(tmp, path)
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
