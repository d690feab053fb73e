"""Hyperparameters from ``train/hyperparams/<algo>.yml`` plus user overrides.

Order: the file's ``default`` section, the env id's section (ppo/dqn/sac: then the ``project``
section's, which rl-zoo3 never reads), ``--hyperparams`` YAML, then command-line flags;
``env_config``, ``policy_kwargs`` and ``bc`` merge key by key. rl-zoo3's ``env_kwargs.config``
and ``"dict(...)"`` policy kwargs are read as ``env_config`` and a mapping. Unknown keys raise
``ValueError`` listing the allowed ones."""

from __future__ import annotations

import ast
import copy
import inspect
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("bc", "dagger", "ppo", "dqn", "sac")
ZOO_ALGOS = ("ppo", "dqn", "sac")  # files in rl-zoo3's format (plus the ``project`` section)
PROJECT_SECTION = "project"
PROJECT_KEYS = {"vec_env", "checkpoint_freq", "keep_checkpoints", "freeze_policy_steps"}
RL_WRAPPER_KEYS = {"n_timesteps", "n_envs", "env_config"} | PROJECT_KEYS
MERGED_KEYS = {"env_config", "policy_kwargs", "bc"}
# activation_fn names in the YAML -> torch.nn class names (rl-zoo3 writes ``nn.<class>``)
ACTIVATIONS = {"relu": "ReLU", "tanh": "Tanh", "elu": "ELU", "leaky_relu": "LeakyReLU"}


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
    return params | RL_WRAPPER_KEYS | {"env_kwargs"}


def _literal(node: ast.expr, text: str) -> Any:
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" \
            and not node.args and all(kw.arg for kw in node.keywords):
        return {kw.arg: _literal(kw.value, text) for kw in node.keywords}
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
            and node.value.id == "nn":
        names = {cls: name for name, cls in ACTIVATIONS.items()}
        if node.attr not in names:
            raise ValueError(f"policy_kwargs {text!r}: nn.{node.attr} is not one of "
                             f"{', '.join('nn.' + c for c in names)}")
        return names[node.attr]
    try:
        return ast.literal_eval(node)
    except ValueError:
        raise ValueError(f"policy_kwargs {text!r}: only literals, dict(...) and nn.<activation> "
                         f"are allowed, got {ast.unparse(node)!r}") from None


def parse_policy_kwargs(text: str) -> dict:
    """rl-zoo3's ``"dict(net_arch=[64], activation_fn=nn.Tanh)"`` as a mapping
    (``{"net_arch": [64], "activation_fn": "tanh"}``); nothing is evaluated."""
    try:
        node = ast.parse(text.strip(), mode="eval").body
    except SyntaxError as exc:
        raise ValueError(f"policy_kwargs {text!r} is not a dict(...) expression: {exc}") from None
    value = _literal(node, text)
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs {text!r} must be a mapping or a dict(...) expression")
    return value


def _from_zoo(layer: dict, what: str) -> dict:
    """``layer`` with rl-zoo3's ``env_kwargs: {config: ...}`` as ``env_config`` and a
    ``"dict(...)"`` ``policy_kwargs`` as a mapping."""
    out = dict(layer)
    if "env_kwargs" in out:
        kwargs = out.pop("env_kwargs") or {}
        if not isinstance(kwargs, dict) or set(kwargs) - {"config"}:
            raise ValueError(f"{what}: env_kwargs may only hold 'config' (the env config), "
                             f"got {kwargs!r}")
        if "env_config" in out:
            raise ValueError(f"{what}: give env_config or env_kwargs.config, not both")
        out["env_config"] = dict(kwargs.get("config") or {})
    if isinstance(out.get("policy_kwargs"), str):
        out["policy_kwargs"] = parse_policy_kwargs(out["policy_kwargs"])
    return out


def _file_config(algo: str, env_id: str) -> dict:
    sections = algo_file(algo)
    cfg = merge(sections.get("default", {}), sections.get(env_id) or {})
    if algo not in ZOO_ALGOS:
        return cfg
    project = sections.get(PROJECT_SECTION) or {}
    extra = merge(project.get("default") or {}, project.get(env_id) or {})
    bad = sorted(set(extra) - PROJECT_KEYS)
    if bad:
        raise ValueError(f"hyperparams/{algo}.yml: unknown project key(s) {bad}; "
                         f"allowed: {sorted(PROJECT_KEYS)}")
    return merge(_from_zoo(cfg, f"hyperparams/{algo}.yml"), extra)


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
    cfg = _file_config(algo, env_id)
    for layer in (user or {}), (overrides or {}):
        bad = sorted(set(layer) - allowed_keys(algo))
        if bad:
            raise ValueError(f"unknown {algo} config key(s) {bad}; "
                             f"allowed: {sorted(allowed_keys(algo))}")
        cfg = merge(cfg, _from_zoo(layer, f"{algo} config") if algo in ZOO_ALGOS else layer)
    if algo == "dagger":
        cfg["bc"] = resolve("bc", env_id, user=cfg.get("bc") or {})
    return cfg


def policy_kwargs(raw: dict | None) -> dict[str, Any]:
    """YAML policy kwargs (a mapping or rl-zoo3's ``"dict(...)"``) -> SB3 kwargs
    (``activation_fn`` names -> torch classes)."""
    import torch.nn as nn

    kwargs = parse_policy_kwargs(raw) if isinstance(raw, str) else dict(raw or {})
    act = kwargs.get("activation_fn")
    if isinstance(act, str):
        if act.lower() not in ACTIVATIONS:
            raise ValueError(f"policy_kwargs.activation_fn {act!r}: "
                             f"choose from {sorted(ACTIVATIONS)}")
        kwargs["activation_fn"] = getattr(nn, ACTIVATIONS[act.lower()])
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
