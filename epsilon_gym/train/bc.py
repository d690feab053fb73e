"""Behaviour cloning on a stable-baselines3 ``ActorCriticPolicy``, saved as a PPO model.

Loss: negative log-likelihood of the expert's actions minus ``ent_weight`` x entropy; the
validation split is by episode, with early stopping on it (``patience``). ``PPO.load`` reads
the result and ``train ppo --init-from`` fine-tunes it. See docs/design/train.md.
"""

from __future__ import annotations

import copy
import time
from typing import Any

import gymnasium as gym
import numpy as np

from .datasets import Demonstrations


class SpacesEnv(gym.Env):
    """A stand-in env that only carries spaces (lets SB3 build a model without a simulator)."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, True, False, {}


def make_policy_model(obs_space: gym.Space, act_space: gym.Space, cfg: dict, seed: int):
    """A fresh ``PPO`` model (MlpPolicy) for the given spaces, on CPU."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from .config import policy_kwargs

    if not isinstance(act_space, (gym.spaces.Discrete, gym.spaces.Box)):
        raise ValueError(f"BC supports Discrete and Box action spaces, not {act_space}")
    venv = DummyVecEnv([lambda: SpacesEnv(obs_space, act_space)])
    return PPO("MlpPolicy", venv, policy_kwargs=policy_kwargs(cfg.get("policy_kwargs")),
               seed=seed, device="cpu", n_steps=64, batch_size=64, verbose=0)


def _split(demos: Demonstrations, val_fraction: float, rng: np.random.Generator,
           split_seed: int | None = None):
    """Train / validation indices, split by episode when there are >= 2 episodes. With
    ``split_seed`` each episode is held out by a draw of its own (seeded by ``split_seed`` and
    its id), so an episode stays on its side as the data grow."""
    n = len(demos)
    if val_fraction <= 0 or n < 2:
        return np.arange(n), np.zeros(0, dtype=np.int64)
    episodes = np.unique(demos.episode)
    if len(episodes) >= 2:
        n_val = min(len(episodes) - 1, max(1, round(val_fraction * len(episodes))))
        if split_seed is None:
            val_eps = rng.choice(episodes, size=n_val, replace=False)
        else:
            draws = np.array([np.random.default_rng([split_seed, int(e)]).random()
                              for e in episodes])
            val_eps = episodes[draws < val_fraction]
            if not 0 < len(val_eps) < len(episodes):  # keep one episode on each side
                val_eps = episodes[np.argsort(draws)[:n_val]]
        mask = np.isin(demos.episode, val_eps)
    else:
        mask = np.zeros(n, dtype=bool)
        mask[rng.choice(n, size=max(1, round(val_fraction * n)), replace=False)] = True
    return np.flatnonzero(~mask), np.flatnonzero(mask)


def _tensors(policy, obs: np.ndarray, acts: np.ndarray):
    import torch as th

    o = th.as_tensor(obs, dtype=th.float32, device=policy.device)
    if isinstance(policy.action_space, gym.spaces.Discrete):
        a = th.as_tensor(acts.reshape(-1), dtype=th.long, device=policy.device)
    else:
        a = th.as_tensor(acts.reshape(len(acts), -1), dtype=th.float32, device=policy.device)
    return o, a


def evaluate_policy_fit(policy, obs: np.ndarray, acts: np.ndarray, batch: int = 4096) -> dict:
    """Mean NLL and accuracy (Discrete) or action MSE (Box) of ``policy`` on (obs, acts)."""
    import torch as th

    nll, hits, sq, n = 0.0, 0.0, 0.0, len(obs)
    with th.no_grad():
        for i in range(0, n, batch):
            o, a = _tensors(policy, obs[i:i + batch], acts[i:i + batch])
            dist = policy.get_distribution(o)
            nll -= float(dist.log_prob(a).sum())
            mode = dist.mode()
            if isinstance(policy.action_space, gym.spaces.Discrete):
                hits += float((mode == a).sum())
            else:
                sq += float(((mode - a) ** 2).mean(dim=1).sum())
    out = {"loss": nll / max(n, 1)}
    if isinstance(policy.action_space, gym.spaces.Discrete):
        out["accuracy"] = hits / max(n, 1)
    else:
        out["mse"] = sq / max(n, 1)
    return out


def train_bc(model, demos: Demonstrations, cfg: dict, seed: int = 0,
             progress: bool = True, split_seed: int | None = None) -> list[dict[str, Any]]:
    """Fit ``model.policy`` to ``demos`` in place; return the per-epoch history.

    ``cfg`` keys: epochs, batch_size, learning_rate, l2_weight, ent_weight, val_fraction,
    patience (see hyperparams/bc.yml). ``split_seed``: hold out episodes by a per-episode draw
    (``_split``), so refits on growing data (DAgger) never validate on what they trained on."""
    import torch as th
    from tqdm import tqdm

    if len(demos) == 0:
        raise ValueError("no demonstrations to train on")
    policy = model.policy
    rng = np.random.default_rng(seed)
    th.manual_seed(seed)
    train_idx, val_idx = _split(demos, float(cfg.get("val_fraction", 0.1)), rng, split_seed)
    optimizer = th.optim.Adam(policy.parameters(), lr=float(cfg["learning_rate"]),
                              weight_decay=float(cfg.get("l2_weight", 0.0)))
    batch = int(cfg["batch_size"])
    ent_weight = float(cfg.get("ent_weight", 0.0))
    patience = int(cfg.get("patience", 10))
    history: list[dict[str, Any]] = []
    best, best_state, since_best = np.inf, None, 0
    policy.set_training_mode(True)
    bar = tqdm(range(int(cfg["epochs"])), desc="bc", unit="epoch", disable=not progress)
    for epoch in bar:
        t0 = time.perf_counter()
        order = rng.permutation(train_idx)
        losses = []
        for i in range(0, len(order), batch):
            idx = order[i:i + batch]
            o, a = _tensors(policy, demos.obs[idx], demos.acts[idx])
            _, log_prob, entropy = policy.evaluate_actions(o, a)
            loss = -log_prob.mean() - ent_weight * (entropy.mean() if entropy is not None else 0.0)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
        policy.set_training_mode(False)
        row: dict[str, Any] = {"epoch": epoch, "train_loss": float(np.mean(losses)),
                               "time_s": round(time.perf_counter() - t0, 3),
                               "train_samples": len(train_idx), "val_samples": len(val_idx)}
        score_idx = val_idx if len(val_idx) else train_idx
        fit = evaluate_policy_fit(policy, demos.obs[score_idx], demos.acts[score_idx])
        prefix = "val" if len(val_idx) else "train_eval"
        row.update({f"{prefix}_{k}": v for k, v in fit.items()})
        history.append(row)
        policy.set_training_mode(True)
        bar.set_postfix({k: f"{v:.4f}" for k, v in row.items()
                         if k.startswith(("train_loss", prefix))})
        if fit["loss"] < best - 1e-6:
            best, since_best = fit["loss"], 0
            best_state = copy.deepcopy(policy.state_dict())
        else:
            since_best += 1
            if len(val_idx) and since_best >= patience:
                break
    policy.set_training_mode(False)
    if best_state is not None:
        policy.load_state_dict(best_state)
    for row in history:
        row["best"] = False
    best_epoch = int(np.argmin([r.get("val_loss", r.get("train_eval_loss")) for r in history]))
    history[best_epoch]["best"] = True
    return history


def bc_summary(history: list[dict]) -> dict:
    """The kept (best) epoch's numbers."""
    best = next(r for r in history if r["best"])
    return {"epochs_run": len(history), "best_epoch": best["epoch"],
            **{k: v for k, v in best.items() if k not in ("epoch", "best", "time_s")}}


def prepare_dataset(path: str, env_id: str, env_config: dict | None,
                    max_episodes: int | None = None):
    """Load the dataset at ``path`` and check it against ``env_id``; return
    (demonstrations, env_config, observation_space, action_space, summary). ``env_config=None``
    means the config the dataset was recorded with."""
    from .common import check_spaces, env_spaces
    from .datasets import dataset_summary, load_dataset, recorded_env, to_demonstrations

    ds = load_dataset(path)
    rec_id, rec_config = recorded_env(ds)
    if env_config is None:
        env_config = rec_config
    obs_space, act_space = env_spaces(env_id, env_config)
    check_spaces(f"dataset {path}", ds.observation_space, ds.action_space, env_id, obs_space,
                 act_space, hint=f"It was recorded on {rec_id} with env config {rec_config}; "
                 "train with the same action/observation settings (--env-config)")
    return (to_demonstrations(ds, max_episodes), env_config, obs_space, act_space,
            dataset_summary(ds))


def run_bc(env_id: str, cfg: dict, dataset: str, out: str, seed: int = 0,
           progress: bool = True) -> dict:
    """Behaviour cloning from the Minari dataset ``dataset``; writes ``out/model.zip``,
    ``out/config.yml``, ``out/bc_history.json`` and ``out/metrics.json``."""
    from pathlib import Path

    from .common import save_model, set_torch_threads, write_json, write_yaml

    set_torch_threads(1)
    out_dir = Path(out)
    if (out_dir / "model.zip").exists():
        raise ValueError(f"{out} already holds a model; choose another --out")
    demos, env_config, obs_space, act_space, summary = prepare_dataset(
        dataset, env_id, cfg.get("env_config"), cfg.get("max_episodes"))
    cfg = {**cfg, "env_config": env_config}
    write_yaml(out_dir / "config.yml", {"algo": "bc", "env_id": env_id, "seed": seed,
                                        "dataset": str(dataset), "dataset_summary": summary, **cfg})
    start = time.perf_counter()
    model = make_policy_model(obs_space, act_space, cfg, seed)
    history = train_bc(model, demos, cfg, seed=seed, progress=progress)
    wall = time.perf_counter() - start
    save_model(model, out_dir / "model.zip", {"algo": "ppo", "env_id": env_id,
                                              "env_config": env_config,
                                              "trained_by": "bc", "episodes": demos.episodes,
                                              "expert_labels": len(demos)})
    write_json(out_dir / "bc_history.json", history)
    metrics = {"episodes": demos.episodes, "expert_labels": len(demos),
               "wall_time_s": round(wall, 1), **bc_summary(history)}
    write_json(out_dir / "metrics.json", metrics)
    return metrics
