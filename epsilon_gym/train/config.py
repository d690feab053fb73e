"""Hyperparameters from ``train/hyperparams/<algo>.yml`` (rl-zoo3 style) plus user overrides.

Order: the file's ``default`` section, the env id's section, ``--hyperparams`` YAML, then
command-line flags; ``env_config``, ``policy_kwargs`` and ``bc`` merge key by key. Unknown keys
raise ``ValueError`` listing the allowed ones.
"""

from __future__ import annotations

import copy
import inspect
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("bc", "dagger", "ppo", "dqn", "sac")
RL_WRAPPER_KEYS = {"n_timesteps", "n_envs", "vec_env", "checkpoint_freq", "keep_checkpoints",
                   "env_config", "freeze_policy_steps"}
MERGED_KEYS = {"env_config", "policy_kwargs", "bc"}


def _read_yaml(path_or_text, what: str) -> dict:
    try:
        data = yaml.safe_load(path_or_text)
    except yaml.YAMLError as exc:
        raise ValueError(f"{what} is not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a YAML mapping, got {type(data).__name__}")
    return data


def algo_file(algo: str) -> dict:
    """The packaged hyperparameter file of ``algo`` as a dict of sections."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose from {', '.join(ALGOS)}")
    text = (resources.files("epsilon_gym.train") / "hyperparams" / f"{algo}.yml").read_text()
    return _read_yaml(text, f"hyperparams/{algo}.yml")


def merge(base: dict, override: dict) -> dict:
    """``base`` updated with ``override``; MERGED_KEYS dicts are merged one level deep."""
    out = copy.deepcopy(base)
    for k, v in override.items():
        if k in MERGED_KEYS and isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **copy.deepcopy(v)}
        else:
            out[k] = copy.deepcopy(v)
    return out


def allowed_keys(algo: str) -> set[str]:
    """Keys a config for ``algo`` may set."""
    if algo in ("bc", "dagger"):
        return set(algo_file(algo)["default"])
    from .rl import algo_class

    params = set(inspect.signature(algo_class(algo).__init__).parameters) - {"self", "env"}
    return params | RL_WRAPPER_KEYS


def load_user_config(path: str | None) -> dict:
    """The user's ``--hyperparams`` YAML file (a flat mapping), or ``{}``."""
    if not path:
        return {}
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"--hyperparams file {path!r} does not exist")
    return _read_yaml(p.read_text(), f"--hyperparams {path}")


def resolve(algo: str, env_id: str, user: dict | None = None,
            overrides: dict | None = None) -> dict:
    """The resolved hyperparameters of ``algo`` on ``env_id`` (see the module docstring)."""
    sections = algo_file(algo)
    cfg = merge(sections.get("default", {}), sections.get(env_id) or {})
    for layer in (user or {}), (overrides or {}):
        bad = sorted(set(layer) - allowed_keys(algo))
        if bad:
            raise ValueError(f"unknown {algo} config key(s) {bad}; "
                             f"allowed: {sorted(allowed_keys(algo))}")
        cfg = merge(cfg, layer)
    if algo == "dagger":
        cfg["bc"] = resolve("bc", env_id, user=cfg.get("bc") or {})
    return cfg


def policy_kwargs(raw: dict | None) -> dict[str, Any]:
    """YAML policy kwargs -> SB3 kwargs (``activation_fn`` names -> torch classes)."""
    import torch.nn as nn

    kwargs = dict(raw or {})
    act = kwargs.get("activation_fn")
    if isinstance(act, str):
        table = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
        if act.lower() not in table:
            raise ValueError(f"policy_kwargs.activation_fn {act!r}: choose from {sorted(table)}")
        kwargs["activation_fn"] = table[act.lower()]
    return kwargs


def schedule(value: Any) -> Any:
    """``"lin_3e-4"`` -> a linear schedule from 3e-4 to 0; numbers pass through."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress_remaining: progress_remaining * start
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            raise ValueError(f"bad schedule {value!r}: use a number or lin_<number>") from None
    return value
