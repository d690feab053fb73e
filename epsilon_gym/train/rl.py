"""PPO, DQN and SAC through stable-baselines3, with YAML hyperparameters (``config.resolve``).

Writes ``OUT/config.yml``, ``checkpoints/``, ``episodes.jsonl``, ``model.zip`` + ``model.json``
and ``metrics.json``; ``resume=True`` continues from the newest readable checkpoint of a run
with the same settings. Layout and resume rules: docs/design/train.md.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.callbacks import BaseCallback

from .callbacks import (
    AtomicCheckpointCallback,
    EpisodeLogCallback,
    FreezePolicyCallback,
    TqdmCallback,
    checkpoints,
    truncate_episode_log,
)
from .common import (
    VEC_KINDS,
    EnvFactory,
    action_type,
    check_spaces,
    env_spaces,
    save_model,
    to_plain,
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
    """``n_envs`` worlds of the env as an SB3 ``VecEnv``, seeded ``seed, seed + 1, ...``:
    ``kind="native"``: one batched vector env (``vec_env.Sb3VecEnv``; a ``VecMonitor`` for
    episode statistics, experts per world in ``VecExpertLabels``); ``"subproc"``: a
    ``SubprocVecEnv`` of single envs (``DummyVecEnv`` for one); ``"dummy"``: a ``DummyVecEnv``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    check_vec_kind(kind)
    if kind == "native":
        from .vec_env import make_sb3_vec_env

        return make_sb3_vec_env(env_id, env_config or {}, n_envs, seed, monitor, expert)
    factory = EnvFactory(env_id, env_config or {}, expert=expert, monitor=monitor)
    if kind == "subproc" and n_envs > 1:
        venv = SubprocVecEnv([factory] * n_envs, start_method="spawn")
    else:
        venv = DummyVecEnv([factory] * n_envs)
    venv.seed(seed)
    return venv


def check_vec_kind(kind: str) -> None:
    """``ValueError`` unless ``kind`` is one of ``VEC_KINDS``."""
    if kind not in VEC_KINDS:
        raise ValueError(f"vec_env must be one of {', '.join(VEC_KINDS)}, got {kind!r}")


def _check_action_space(algo: str, env_id: str, env_config: dict, act_space: gym.Space) -> None:
    if not isinstance(act_space, SPACES[algo]):
        need = " or ".join(s.__name__ for s in SPACES[algo])
        kind = action_type(env_config)
        fix = ('env_config: {action: {type: continuous}}' if algo == "sac"
               else 'env_config: {action: {type: semantic}}')
        raise ValueError(f"{algo} needs a {need} action space; {env_id} with action type {kind!r} "
                         f"has {act_space}. Set {fix} (in --hyperparams, or --env-config)")


def model_kwargs(algo: str, cfg: dict) -> dict:
    """The SB3 constructor kwargs of the resolved config ``cfg`` (schedules, policy kwargs)."""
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
                         "(use the same net_arch/activation_fn in bc and ppo configs): "
                         f"{exc}") from None


# Settings a resumed run may change: how long it runs and how it saves; the seed of the env
# resets from the checkpoint on (a resumed run is not bit-identical to an uninterrupted one:
# the envs' states are not checkpointed); init_from (the checkpoint holds the weights).
RESUME_MAY_CHANGE = ("n_timesteps", "checkpoint_freq", "keep_checkpoints", "vec_env", "seed",
                     "init_from")


def _run_config(algo: str, env_id: str, cfg: dict, seed: int, init_from: str | None) -> dict:
    """What ``config.yml`` holds: everything that shapes the run, as YAML reads it back."""
    return as_yaml_reads({"algo": algo, "env_id": env_id, "seed": seed, "init_from": init_from,
                          **cfg})


def as_yaml_reads(data: dict) -> dict:
    """``data`` as ``write_yaml`` then ``yaml.safe_load`` give it back (for comparisons)."""
    import yaml

    return yaml.safe_load(yaml.safe_dump(to_plain(data), sort_keys=False))


def check_resume_config(path: Path, new: dict,
                        may_change: tuple[str, ...] = RESUME_MAY_CHANGE) -> None:
    """Refuse (``ValueError`` naming each differing key, old and new) to resume the run whose
    ``config.yml`` is ``path`` with a config that differs beyond ``may_change``."""
    import yaml

    try:
        old = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ValueError(f"--resume: cannot read {path} ({exc}); use another --out") from None
    keys = (set(old) | set(new)) - set(may_change)
    diff = {k: (old.get(k), new.get(k)) for k in sorted(keys) if old.get(k) != new.get(k)}
    if diff:
        shown = "; ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in diff.items())
        raise ValueError(f"--resume: the run in {path.parent} was started with other settings "
                         f"({shown}); resume with the same ones, or use another --out")


def load_newest_checkpoint(cls, found: list[tuple[int, Path]], **load_kwargs):
    """(steps, path, model) of the newest checkpoint in ``found`` that loads; unreadable ones
    (a truncated file) are skipped with a warning naming them. None if none is left."""
    for steps, path in reversed(found):
        try:
            return steps, path, cls.load(path, **load_kwargs)
        except Exception as exc:  # zipfile/pickle/torch errors of a damaged file
            warnings.warn(f"skipping unreadable checkpoint {path}: {type(exc).__name__}: {exc}",
                          stacklevel=2)
    return None


def _resume_model(cls, algo: str, out: Path, venv, total: int):
    """The model of the newest readable checkpoint in ``out`` (its replay buffer and the
    episode log cut back to it), or None."""
    ckpt_dir = out / "checkpoints"
    got = load_newest_checkpoint(cls, checkpoints(ckpt_dir), env=venv, device="cpu",
                                 tensorboard_log=str(out / "tb"))
    if got is None:
        print(f"--resume: no readable checkpoint in {ckpt_dir}; starting from scratch")
        return None
    steps, path, model = got
    buf = ckpt_dir / f"model_replay_buffer_{steps}_steps.pkl"
    if hasattr(model, "load_replay_buffer") and buf.is_file():
        model.load_replay_buffer(buf)
    truncate_episode_log(out / "episodes.jsonl", steps)
    print(f"resuming {algo} from {path} ({steps} of {total} steps)")
    return model


def _new_model(cls, algo: str, cfg: dict, out: Path, venv, seed: int,
               init_from: str | None, env_id: str):
    (out / "episodes.jsonl").unlink(missing_ok=True)
    model = cls(env=venv, seed=seed, device="cpu", tensorboard_log=str(out / "tb"),
                verbose=0, **model_kwargs(algo, cfg))
    if init_from:
        load_init_policy(model, init_from, env_id)
    return model


class PhaseTimes(BaseCallback):
    """Wall and process CPU time [s] of the two phases of ``learn``: ``rollout`` from each
    rollout's start to its end (env steps, policy inference, the buffer and its advantages, the
    other callbacks' per-step work, checkpoints) and ``update`` from a rollout's end to the next
    one's start or the end of training (the gradient updates and logging). CPU time tells the
    work apart from waiting on a shared machine."""

    def __init__(self) -> None:
        super().__init__()
        self.rollout_s = self.update_s = self.rollout_cpu_s = self.update_cpu_s = 0.0
        self._mark: tuple[float, float] | None = None
        self._in_rollout = False

    def _lap(self, in_rollout: bool) -> None:
        now = time.perf_counter(), time.process_time()
        if self._mark is not None:
            wall, cpu = now[0] - self._mark[0], now[1] - self._mark[1]
            if self._in_rollout:
                self.rollout_s, self.rollout_cpu_s = self.rollout_s + wall, self.rollout_cpu_s + cpu
            else:
                self.update_s, self.update_cpu_s = self.update_s + wall, self.update_cpu_s + cpu
        self._mark, self._in_rollout = now, in_rollout

    def _on_rollout_start(self) -> None:
        self._lap(True)

    def _on_rollout_end(self) -> None:
        self._lap(False)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._lap(False)
        self._mark = None


def _callbacks(cfg: dict, out: Path, total: int, n_envs: int, progress: bool) -> list:
    save_every = max(int(cfg.get("checkpoint_freq", 10_000)) // n_envs, 1)
    callbacks = [TqdmCallback(total, disable=not progress),
                 AtomicCheckpointCallback(save_every, str(out / "checkpoints"),
                                          keep=int(cfg.get("keep_checkpoints", 3))),
                 EpisodeLogCallback(out / "episodes.jsonl")]
    if int(cfg.get("freeze_policy_steps") or 0) > 0:
        callbacks.append(FreezePolicyCallback(int(cfg["freeze_policy_steps"])))
    return callbacks


def _check_run_dir(out: Path, resume: bool, run_config: dict) -> bool:
    """Whether ``out`` holds a run; refuse one without ``resume`` or with other settings."""
    held = bool(checkpoints(out / "checkpoints")) or (out / "model.zip").exists()
    if held and not resume:
        raise ValueError(f"{out} already holds a run; use --resume to continue it or another --out")
    if held and (out / "config.yml").is_file():
        check_resume_config(out / "config.yml", run_config)
    return held


def run_rl(algo: str, env_id: str, cfg: dict, out: str | Path, seed: int = 0,
           resume: bool = False, init_from: str | None = None, progress: bool = True) -> dict:
    """Train ``algo`` on ``env_id`` with the resolved config ``cfg``; return the metrics. Every
    check (spaces, ``--resume`` against the stored ``config.yml``) runs before any file is
    written."""
    from .common import set_torch_threads

    set_torch_threads(1)
    out = Path(out)
    cls = algo_class(algo)
    env_config = dict(cfg.get("env_config") or {})
    obs_space, act_space = env_spaces(env_id, env_config)
    _check_action_space(algo, env_id, env_config, act_space)
    if init_from and algo != "ppo":
        raise ValueError("--init-from works with ppo only (a BC model is a PPO policy)")
    check_vec_kind(cfg.get("vec_env", "native"))
    run_config = _run_config(algo, env_id, cfg, seed, init_from)
    _check_run_dir(out, resume, run_config)
    total, n_envs = int(cfg["n_timesteps"]), int(cfg.get("n_envs", 1))
    write_yaml(out / "config.yml", run_config)
    venv = make_vec_env(env_id, env_config, n_envs, cfg.get("vec_env", "native"), seed)
    start = time.perf_counter()
    try:
        model = _resume_model(cls, algo, out, venv, total) if resume else None
        resumed = model is not None
        if model is None:
            model = _new_model(cls, algo, cfg, out, venv, seed, init_from, env_id)
        done_before = model.num_timesteps
        phases = PhaseTimes()
        if total > model.num_timesteps:
            model.learn(total - model.num_timesteps,
                        callback=[phases, *_callbacks(cfg, out, total, n_envs, progress)],
                        reset_num_timesteps=not resumed, tb_log_name=algo)
    finally:
        venv.close()
    wall = time.perf_counter() - start
    save_model(model, out / "model.zip", {"algo": algo, "env_id": env_id,
                                          "env_config": env_config, "trained_by": algo,
                                          "timesteps": int(model.num_timesteps)})
    steps = model.num_timesteps - done_before
    metrics = {"algo": algo, "env_id": env_id, "timesteps": int(model.num_timesteps),
               "timesteps_this_session": int(steps),
               "wall_time_s": round(wall, 1), "n_envs": n_envs,
               "vec_env": cfg.get("vec_env", "native"),
               "steps_per_s": round(steps / max(wall, 1e-9), 1),
               "rollout_s": round(phases.rollout_s, 3), "update_s": round(phases.update_s, 3),
               "rollout_cpu_s": round(phases.rollout_cpu_s, 3),
               "update_cpu_s": round(phases.update_cpu_s, 3),
               "rollout_steps_per_s": round(steps / max(phases.rollout_s, 1e-9), 1),
               "observation_space": str(obs_space), "action_space": str(act_space)}
    write_json(out / "metrics.json", metrics)
    return metrics
