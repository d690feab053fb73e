"""DAgger: roll out the learner (beta-mixed with the expert), label every visited state with the
expert, aggregate, retrain.

Round 0 clones the first ``initial_episodes`` demonstrations. Round ``r >= 1`` runs
``episodes_per_round`` episodes in ``n_envs`` envs wrapped in ``ExpertActionWrapper``: at each
step the expert's action is executed with probability ``beta_r`` (else the learner's), and the
expert's action is stored as the label of the state either way. The learner is then retrained
on everything so far (warm-started from the previous round by default) with the BC trainer.

Output folder ``OUT``: ``rounds/round-RR/model.zip`` (each round's policy), ``dagger/data.npz``
(aggregated states and labels) and ``dagger/history.json`` (per-round beta, label counts,
rollout success, fit) written atomically after every round, so ``resume=True`` continues
after the last finished round; ``model.zip`` + ``model.json`` (final policy), ``metrics.json``.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from .bc import bc_summary, make_policy_model, train_bc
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
                finished.append({"return": float(returns[i]),
                                 "success": bool(info.get("TimeLimit.truncated", False)
                                                 and not info.get("crashed", False))})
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
    state_dir.mkdir(parents=True, exist_ok=True)
    tmp = state_dir / f".data.{os.getpid()}.tmp.npz"
    np.savez_compressed(tmp, obs=data.obs, acts=data.acts, episode=data.episode, round=rounds)
    os.replace(tmp, state_dir / "data.npz")
    write_json(state_dir / "history.json", history)


def _load_state(state_dir: Path):
    with np.load(state_dir / "data.npz") as z:
        data = Demonstrations(z["obs"], z["acts"], z["episode"])
        rounds = z["round"]
    return data, rounds, json.loads((state_dir / "history.json").read_text())


def run_dagger(env_id: str, cfg: dict, out: str | Path, demos: Demonstrations | None,
               obs_space, act_space, seed: int = 0, resume: bool = False,
               progress: bool = True) -> dict:
    """Run DAgger with the resolved config ``cfg`` (hyperparams/dagger.yml); return metrics."""
    from stable_baselines3 import PPO

    from .rl import make_vec_env

    set_torch_threads(1)
    out = Path(out)
    state_dir = out / "dagger"
    bc_cfg = cfg["bc"]
    env_config = dict(cfg.get("env_config") or {})
    meta = {"algo": "ppo", "env_id": env_id, "env_config": env_config, "trained_by": "dagger",
            "expert": cfg["expert"]}
    start = time.perf_counter()
    if (state_dir / "history.json").is_file():
        if not resume:
            raise ValueError(f"{out} already holds a DAgger run; use --resume or another --out")
        data, rounds_of, history = _load_state(state_dir)
        model = PPO.load(history[-1]["model"], device="cpu")
        print(f"resuming DAgger after round {history[-1]['round']}")
    else:
        n0 = int(cfg.get("initial_episodes", 0))
        if demos is not None and n0 > 0:
            data = demos.first_episodes(n0)
            if data.episodes < n0:
                raise ValueError(f"initial_episodes = {n0} but the dataset has {data.episodes}")
        else:
            shape = (0,) + tuple(act_space.shape)
            data = Demonstrations(np.zeros((0,) + obs_space.shape, np.float32),
                                  np.zeros(shape, act_space.dtype), np.zeros(0, np.int64))
        rounds_of = np.zeros(len(data), dtype=np.int64)
        model = make_policy_model(obs_space, act_space, bc_cfg, seed)
        history = [_fit_round(model, data, bc_cfg, seed, 0, None, {}, out, progress, len(data),
                              meta)]
        _save_state(state_dir, data, rounds_of, history)
    total_rounds = int(cfg["rounds"])
    next_ep = int(data.episode.max()) + 1 if len(data) else 0
    next_ep = max(next_ep, 1_000_000)  # rollout episode ids never clash with dataset ids
    venv = None
    try:
        for r in range(len(history), total_rounds + 1):
            if venv is None:
                venv = make_vec_env(env_id, env_config, int(cfg.get("n_envs", 1)),
                                    cfg.get("vec_env", "subproc"), seed, expert=cfg["expert"],
                                    monitor=False)
            beta = beta_for_round(cfg, r)
            venv.seed(seed + ROLLOUT_SEED_OFFSET + 1000 * r)
            rng = np.random.default_rng([seed, r])
            t0 = time.perf_counter()
            obs, acts, eps, stats, next_ep = rollout_round(
                venv, model.policy, int(cfg["episodes_per_round"]), beta, rng,
                bool(cfg.get("deterministic", True)), next_ep)
            stats["rollout_time_s"] = round(time.perf_counter() - t0, 1)
            data = data.append(obs, acts.reshape((len(acts),) + tuple(act_space.shape)), eps)
            rounds_of = np.concatenate([rounds_of, np.full(len(obs), r)])
            if not cfg.get("warm_start", True):
                model = make_policy_model(obs_space, act_space, bc_cfg, seed + r)
            history.append(_fit_round(model, data, bc_cfg, seed + r, r, beta, stats, out,
                                      progress, len(obs), meta))
            _save_state(state_dir, data, rounds_of, history)
            h = history[-1]
            print(f"dagger round {r}: beta {beta:.2f}, +{h['new_labels']} labels "
                  f"(total {h['expert_labels']}), rollout success {stats['rollout_success']:.2f}")
    finally:
        if venv is not None:
            venv.close()
    save_model(model, out / "model.zip", {**meta, "expert_labels": history[-1]["expert_labels"]})
    metrics = {"rounds": total_rounds, "expert_labels": history[-1]["expert_labels"],
               "wall_time_s": round(sum(h.get("rollout_time_s", 0.0) + h["train_time_s"]
                                        for h in history), 1),  # all sessions: rollouts + fits
               "wall_time_s_this_session": round(time.perf_counter() - start, 1),
               "history": history}
    write_json(out / "metrics.json", metrics)
    return metrics


def _fit_round(model, data: Demonstrations, bc_cfg: dict, seed: int, r: int, beta,
               stats: dict, out: Path, progress: bool, new_labels: int, meta: dict) -> dict:
    t0 = time.perf_counter()
    row = {"round": r, "beta": beta, "new_labels": int(new_labels), "expert_labels": len(data),
           **stats}
    if len(data):
        history = train_bc(model, data, bc_cfg, seed=seed, progress=progress)
        row["fit"] = bc_summary(history)
    row["train_time_s"] = round(time.perf_counter() - t0, 1)
    path = save_model(model, out / "rounds" / f"round-{r:02d}" / "model.zip",
                      {**meta, "round": r, "expert_labels": len(data)})
    row["model"] = str(path)
    return row
