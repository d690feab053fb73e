"""PPO, DQN and SAC through stable-baselines3, with YAML hyperparameters (``config.resolve``).

Output folder ``OUT``: ``config.yml`` (resolved), ``tb/`` (TensorBoard), ``checkpoints/``
(``model_<steps>_steps.zip``, atomic, newest ``keep_checkpoints`` kept (0: all); newest replay
buffer for DQN/SAC),
``episodes.jsonl`` (one line per training episode), ``model.zip`` + ``model.json`` (final model
and its sidecar), ``metrics.json``. ``resume=True`` continues from the newest checkpoint up to
``n_timesteps``. ``init_from`` (PPO only) copies a BC model's policy weights into the new model.
"""

from __future__ import annotations

import time
from pathlib import Path

import gymnasium as gym

from .callbacks import (
    AtomicCheckpointCallback,
    EpisodeLogCallback,
    FreezePolicyCallback,
    TqdmCallback,
    checkpoints,
    truncate_episode_log,
)
from .common import (
    EnvFactory,
    action_type,
    check_spaces,
    env_spaces,
    save_model,
    write_json,
    write_yaml,
)
from .config import RL_WRAPPER_KEYS, policy_kwargs, schedule

SPACES = {"ppo": (gym.spaces.Discrete, gym.spaces.Box), "dqn": (gym.spaces.Discrete,),
          "sac": (gym.spaces.Box,)}


def algo_class(algo: str):
    """The SB3 class for ``ppo``, ``dqn`` or ``sac``."""
    import stable_baselines3 as sb3

    table = {"ppo": sb3.PPO, "dqn": sb3.DQN, "sac": sb3.SAC}
    if algo not in table:
        raise ValueError(f"unknown RL algorithm {algo!r}; choose from {', '.join(table)}")
    return table[algo]


def make_vec_env(env_id: str, env_config: dict, n_envs: int, kind: str, seed: int,
                 expert: str | None = None, monitor: bool = True):
    """``n_envs`` copies of the env in a ``SubprocVecEnv`` (``kind="subproc"``) or
    ``DummyVecEnv``, seeded ``seed, seed + 1, ...``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    factory = EnvFactory(env_id, env_config or {}, expert=expert, monitor=monitor)
    if kind == "subproc" and n_envs > 1:
        venv = SubprocVecEnv([factory] * n_envs, start_method="spawn")
    elif kind in ("subproc", "dummy"):
        venv = DummyVecEnv([factory] * n_envs)
    else:
        raise ValueError(f"vec_env must be 'subproc' or 'dummy', got {kind!r}")
    venv.seed(seed)
    return venv


def _check_action_space(algo: str, env_id: str, env_config: dict, act_space: gym.Space) -> None:
    if not isinstance(act_space, SPACES[algo]):
        need = " or ".join(s.__name__ for s in SPACES[algo])
        kind = action_type(env_config)
        fix = ('env_config: {action: {type: continuous}}' if algo == "sac"
               else 'env_config: {action: {type: semantic}}')
        raise ValueError(f"{algo} needs a {need} action space; {env_id} with action type {kind!r} "
                         f"has {act_space}. Set {fix} (in --config, or --env-config)")


def _model_kwargs(algo: str, cfg: dict) -> dict:
    kwargs = {k: v for k, v in cfg.items() if k not in RL_WRAPPER_KEYS}
    kwargs["policy_kwargs"] = policy_kwargs(kwargs.get("policy_kwargs"))
    if "learning_rate" in kwargs:
        kwargs["learning_rate"] = schedule(kwargs["learning_rate"])
    if algo == "ppo" and "clip_range" in kwargs:
        kwargs["clip_range"] = schedule(kwargs["clip_range"])
    return kwargs


def load_init_policy(model, init_from: str | Path, env_id: str) -> None:
    """Copy the policy weights of the PPO zip ``init_from`` (e.g. a BC model) into ``model``."""
    from stable_baselines3 import PPO

    p = Path(init_from)
    if not p.is_file():
        raise FileNotFoundError(f"--init-from model {str(p)!r} does not exist")
    try:
        src = PPO.load(p, device="cpu")
    except Exception as exc:
        raise ValueError(f"--init-from {p} is not a PPO model zip: {exc}") from None
    check_spaces(f"--init-from model {p}", src.observation_space, src.action_space, env_id,
                 model.observation_space, model.action_space)
    try:
        model.policy.load_state_dict(src.policy.state_dict())
    except RuntimeError as exc:
        raise ValueError(f"--init-from {p}: its network does not match the PPO policy_kwargs "
                         f"(use the same net_arch/activation_fn in bc and ppo configs): {exc}") from None


def run_rl(algo: str, env_id: str, cfg: dict, out: str | Path, seed: int = 0,
           resume: bool = False, init_from: str | None = None, progress: bool = True) -> dict:
    """Train ``algo`` on ``env_id`` with the resolved config ``cfg``; return the metrics."""
    from .common import set_torch_threads

    set_torch_threads(1)
    out = Path(out)
    cls = algo_class(algo)
    env_config = dict(cfg.get("env_config") or {})
    obs_space, act_space = env_spaces(env_id, env_config)
    _check_action_space(algo, env_id, env_config, act_space)
    if init_from and algo != "ppo":
        raise ValueError("--init-from works with ppo only (a BC model is a PPO policy)")
    ckpt_dir = out / "checkpoints"
    found = checkpoints(ckpt_dir)
    if not resume and (found or (out / "model.zip").exists()):
        raise ValueError(f"{out} already holds a run; use --resume to continue it or another --out")
    total = int(cfg["n_timesteps"])
    n_envs = int(cfg.get("n_envs", 1))
    write_yaml(out / "config.yml", {"algo": algo, "env_id": env_id, "seed": seed,
                                    "init_from": init_from, **cfg})
    venv = make_vec_env(env_id, env_config, n_envs, cfg.get("vec_env", "subproc"), seed)
    start = time.perf_counter()
    try:
        if resume and found:
            steps, path = found[-1]
            model = cls.load(path, env=venv, device="cpu", tensorboard_log=str(out / "tb"))
            buf = ckpt_dir / f"model_replay_buffer_{steps}_steps.pkl"
            if hasattr(model, "load_replay_buffer") and buf.is_file():
                model.load_replay_buffer(buf)
            truncate_episode_log(out / "episodes.jsonl", steps)
            print(f"resuming {algo} from {path} ({steps} of {total} steps)")
        else:
            if resume:
                print(f"--resume: no checkpoint in {ckpt_dir}; starting from scratch")
            (out / "episodes.jsonl").unlink(missing_ok=True)
            model = cls(env=venv, seed=seed, device="cpu", tensorboard_log=str(out / "tb"),
                        verbose=0, **_model_kwargs(algo, cfg))
            if init_from:
                load_init_policy(model, init_from, env_id)
        save_every = max(int(cfg.get("checkpoint_freq", 10_000)) // n_envs, 1)
        callbacks = [TqdmCallback(total, disable=not progress),
                     AtomicCheckpointCallback(save_every, str(ckpt_dir),
                                              keep=int(cfg.get("keep_checkpoints", 3))),
                     EpisodeLogCallback(out / "episodes.jsonl")]
        if int(cfg.get("freeze_policy_steps") or 0) > 0:
            callbacks.append(FreezePolicyCallback(int(cfg["freeze_policy_steps"])))
        done_before = model.num_timesteps
        if total > model.num_timesteps:
            model.learn(total - model.num_timesteps, callback=callbacks,
                        reset_num_timesteps=not (resume and found), tb_log_name=algo)
    finally:
        venv.close()
    wall = time.perf_counter() - start
    save_model(model, out / "model.zip", {"algo": algo, "env_id": env_id, "env_config": env_config,
                                          "trained_by": algo, "timesteps": int(model.num_timesteps)})
    metrics = {"algo": algo, "env_id": env_id, "timesteps": int(model.num_timesteps),
               "timesteps_this_session": int(model.num_timesteps - done_before),
               "wall_time_s": round(wall, 1), "n_envs": n_envs,
               "steps_per_s": round((model.num_timesteps - done_before) / max(wall, 1e-9), 1),
               "observation_space": str(obs_space), "action_space": str(act_space)}
    write_json(out / "metrics.json", metrics)
    return metrics
