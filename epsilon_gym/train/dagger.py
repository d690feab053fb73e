"""DAgger: roll out the learner (beta-mixed with the expert), label every visited state with the
expert, aggregate, retrain with the BC trainer, round after round.

State (``OUT/dagger/data.npz``, ``history.json``) is saved atomically after every round, so
``resume=True`` continues after the last finished one. Layout and rules: docs/design/train.md.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_path
from .bc import bc_summary, make_policy_model, train_bc
from .callbacks import episode_success
from .common import save_model, set_torch_threads, write_json
from .datasets import Demonstrations
from .expert import EXPERT_KEY

ROLLOUT_SEED_OFFSET = 500_000  # rollout env seeds: seed + offset + 1000 * round (+ env index)


def beta_for_round(cfg: dict, r: int) -> float:
    """The probability of executing the expert's action in round ``r`` (>= 1)."""
    kind = cfg.get("beta_schedule", "linear")
    start = float(cfg.get("beta_start", 1.0))
    if kind == "constant":
        beta = start
    elif kind == "linear":
        rounds = max(int(cfg.get("beta_rounds", 1)), 1)
        beta = start * max(0.0, 1.0 - (r - 1) / rounds)
    elif kind == "exponential":
        beta = start * float(cfg.get("beta_decay", 0.5)) ** (r - 1)
    else:
        raise ValueError(f"beta_schedule must be constant, linear or exponential, got {kind!r}")
    return float(np.clip(beta, 0.0, 1.0))


def _stack(actions: list) -> np.ndarray:
    return np.stack([np.asarray(a) for a in actions])


def rollout_round(venv, policy, episodes: int, beta: float, rng: np.random.Generator,
                  deterministic: bool = True, first_episode_id: int = 0):
    """Run ``episodes`` mixed-policy episodes; return (obs, expert labels, episode ids, stats).

    Every visited non-terminal state is returned with the expert's label, including those of
    episodes still running when the quota is reached."""
    obs = venv.reset()
    n = venv.num_envs
    labels = [ri[EXPERT_KEY] for ri in venv.reset_infos]
    ep_ids = np.arange(first_episode_id, first_episode_id + n)
    next_id = first_episode_id + n
    returns, expert_steps = np.zeros(n), 0
    out_obs, out_act, out_ep, finished = [], [], [], []
    while len(finished) < episodes:
        learner, _ = policy.predict(obs, deterministic=deterministic)
        use_expert = rng.random(n) < beta
        expert = _stack(labels)
        action = np.where(use_expert.reshape((n,) + (1,) * (expert.ndim - 1)), expert,
                          np.asarray(learner).reshape(expert.shape).astype(expert.dtype))
        expert_steps += int(use_expert.sum())
        out_obs.append(np.asarray(obs, dtype=np.float32).copy())
        out_act.append(expert)
        out_ep.append(ep_ids.copy())
        obs, rewards, dones, infos = venv.step(action)
        returns += rewards
        for i in range(n):
            if dones[i]:
                info = infos[i]
                finished.append({"return": float(returns[i]), "success": episode_success(info)})
                returns[i] = 0.0
                ep_ids[i] = next_id
                next_id += 1
                labels[i] = venv.reset_infos[i][EXPERT_KEY]
            else:
                labels[i] = infos[i][EXPERT_KEY]
    stats = {"rollout_episodes": len(finished),
             "rollout_success": float(np.mean([f["success"] for f in finished])),
             "rollout_return": float(np.mean([f["return"] for f in finished])),
             "expert_action_fraction": expert_steps / max(1, n * len(out_obs))}
    return (np.concatenate(out_obs), np.concatenate(out_act), np.concatenate(out_ep), stats,
            next_id)


def _save_state(state_dir: Path, data: Demonstrations, rounds: np.ndarray, history: list) -> None:
    """The data first, then the history: a kill between the two leaves labels of a round the
    history does not list, which ``_load_state`` drops."""
    with atomic_path(state_dir / "data.npz") as tmp:
        np.savez_compressed(tmp, obs=data.obs, acts=data.acts, episode=data.episode, round=rounds)
    write_json(state_dir / "history.json", history)


def _load_state(state_dir: Path):
    history = json.loads((state_dir / "history.json").read_text())
    with np.load(state_dir / "data.npz") as z:
        keep = z["round"] <= history[-1]["round"]
        data = Demonstrations(z["obs"][keep], z["acts"][keep], z["episode"][keep])
        rounds = z["round"][keep]
    return data, rounds, history


@dataclass
class _Run:
    """What a DAgger run carries from round to round."""

    data: Demonstrations
    rounds_of: np.ndarray  # the round of each label
    model: Any
    history: list


def _initial_data(cfg: dict, demos: Demonstrations | None, obs_space,
                  act_space) -> Demonstrations:
    """The first ``initial_episodes`` demonstrations, or an empty set."""
    n0 = int(cfg.get("initial_episodes", 0))
    if demos is not None and n0 > 0:
        data = demos.first_episodes(n0)
        if data.episodes < n0:
            raise ValueError(f"initial_episodes = {n0} but the dataset has {data.episodes}")
        return data
    shape = (0,) + tuple(act_space.shape)
    return Demonstrations(np.zeros((0,) + obs_space.shape, np.float32),
                          np.zeros(shape, act_space.dtype), np.zeros(0, np.int64))


def _start(cfg: dict, out: Path, demos, obs_space, act_space, seed: int, resume: bool,
           progress: bool, meta: dict) -> _Run:
    """The run stored in ``out`` (``resume``), or round 0: clone the initial demonstrations."""
    from stable_baselines3 import PPO

    state_dir = out / "dagger"
    if (state_dir / "history.json").is_file():
        if not resume:
            raise ValueError(f"{out} already holds a DAgger run; use --resume or another --out")
        data, rounds_of, history = _load_state(state_dir)
        print(f"resuming DAgger after round {history[-1]['round']}")
        return _Run(data, rounds_of, PPO.load(history[-1]["model"], device="cpu"), history)
    data = _initial_data(cfg, demos, obs_space, act_space)
    rounds_of = np.zeros(len(data), dtype=np.int64)
    model = make_policy_model(obs_space, act_space, cfg["bc"], seed)
    history = [_fit_round(model, data, cfg["bc"], seed, 0, None, {}, out, progress, len(data),
                          meta, split_seed=seed)]
    _save_state(state_dir, data, rounds_of, history)
    return _Run(data, rounds_of, model, history)


def _round(run: _Run, r: int, venv, cfg: dict, out: Path, obs_space, act_space, seed: int,
           progress: bool, meta: dict, next_ep: int) -> int:
    """Roll out, label, aggregate and refit round ``r``; save the state. Returns the next
    rollout episode id."""
    beta = beta_for_round(cfg, r)
    venv.seed(seed + ROLLOUT_SEED_OFFSET + 1000 * r)
    rng = np.random.default_rng([seed, r])
    t0 = time.perf_counter()
    obs, acts, eps, stats, next_ep = rollout_round(
        venv, run.model.policy, int(cfg["episodes_per_round"]), beta, rng,
        bool(cfg.get("deterministic", True)), next_ep)
    stats["rollout_time_s"] = round(time.perf_counter() - t0, 1)
    run.data = run.data.append(obs, acts.reshape((len(acts),) + tuple(act_space.shape)), eps)
    run.rounds_of = np.concatenate([run.rounds_of, np.full(len(obs), r)])
    if not cfg.get("warm_start", True):
        run.model = make_policy_model(obs_space, act_space, cfg["bc"], seed + r)
    run.history.append(_fit_round(run.model, run.data, cfg["bc"], seed + r, r, beta, stats, out,
                                  progress, len(obs), meta, split_seed=seed))
    _save_state(out / "dagger", run.data, run.rounds_of, run.history)
    h = run.history[-1]
    print(f"dagger round {r}: beta {beta:.2f}, +{h['new_labels']} labels "
          f"(total {h['expert_labels']}), rollout success {stats['rollout_success']:.2f}")
    return next_ep


def run_dagger(env_id: str, cfg: dict, out: str | Path, demos: Demonstrations | None,
               obs_space, act_space, seed: int = 0, resume: bool = False,
               progress: bool = True) -> dict:
    """Run DAgger with the resolved config ``cfg`` (hyperparams/dagger.yml); return metrics."""
    from .rl import check_vec_kind, make_vec_env

    check_vec_kind(cfg.get("vec_env", "native"))
    set_torch_threads(1)
    out = Path(out)
    env_config = dict(cfg.get("env_config") or {})
    meta = {"algo": "ppo", "env_id": env_id, "env_config": env_config, "trained_by": "dagger",
            "expert": cfg["expert"]}
    start = time.perf_counter()
    run = _start(cfg, out, demos, obs_space, act_space, seed, resume, progress, meta)
    total_rounds = int(cfg["rounds"])
    next_ep = int(run.data.episode.max()) + 1 if len(run.data) else 0
    next_ep = max(next_ep, 1_000_000)  # rollout episode ids never clash with dataset ids
    venv = None
    try:
        for r in range(len(run.history), total_rounds + 1):
            if venv is None:
                venv = make_vec_env(env_id, env_config, int(cfg.get("n_envs", 1)),
                                    cfg.get("vec_env", "native"), seed, expert=cfg["expert"],
                                    monitor=False)
            next_ep = _round(run, r, venv, cfg, out, obs_space, act_space, seed, progress, meta,
                             next_ep)
    finally:
        if venv is not None:
            venv.close()
    history = run.history
    save_model(run.model, out / "model.zip",
               {**meta, "expert_labels": history[-1]["expert_labels"]})
    metrics = {"rounds": total_rounds, "expert_labels": history[-1]["expert_labels"],
               "wall_time_s": round(sum(h.get("rollout_time_s", 0.0) + h["train_time_s"]
                                        for h in history), 1),  # all sessions: rollouts + fits
               "wall_time_s_this_session": round(time.perf_counter() - start, 1),
               "history": history}
    write_json(out / "metrics.json", metrics)
    return metrics


def _fit_round(model, data: Demonstrations, bc_cfg: dict, seed: int, r: int, beta,
               stats: dict, out: Path, progress: bool, new_labels: int, meta: dict,
               split_seed: int) -> dict:
    """Refit ``model`` on all labels so far. Its held-out episodes are drawn per episode from
    ``split_seed`` (the run's seed), the same in every round: a warm-started model is never
    validated on labels it trained on in an earlier round."""
    t0 = time.perf_counter()
    row = {"round": r, "beta": beta, "new_labels": int(new_labels), "expert_labels": len(data),
           **stats}
    if len(data):
        history = train_bc(model, data, bc_cfg, seed=seed, progress=progress,
                           split_seed=split_seed)
        row["fit"] = bc_summary(history)
    row["train_time_s"] = round(time.perf_counter() - t0, 1)
    path = save_model(model, out / "rounds" / f"round-{r:02d}" / "model.zip",
                      {**meta, "round": r, "expert_labels": len(data)})
    row["model"] = str(path)
    return row
