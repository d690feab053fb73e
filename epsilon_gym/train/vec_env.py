"""A gymnasium ``VectorEnv`` (autoreset NEXT_STEP) as a stable-baselines3 ``VecEnv``.

SB3 wants a done world's reset observation in the same step as the done: ``Sb3VecEnv`` resets
the done worlds at once with ``reset(options={"reset_mask": done})`` and keeps the last
observation in ``infos[i]["terminal_observation"]``. ``native_vec_env`` builds the batched
env of an id (its ``vector_entry_point``; gymnasium's sync vector env if it has none);
``VecExpertLabels`` labels every world's state with its own expert (DAgger).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from .expert import EXPERT_KEY, LATENCY_KEY

TERMINAL_OBS = "terminal_observation"
TRUNCATED = "TimeLimit.truncated"


def unbatch_infos(infos: dict[str, Any], n: int,
                  rows: Sequence[int] | None = None) -> list[dict[str, Any]]:
    """gymnasium's batched info (``key`` -> (n, ...) array, ``_key`` -> (n,) bool mask; nested
    dicts alike) as ``n`` per-world dicts holding only each world's masked keys (or one dict
    per world of ``rows``, in that order). 1-D numeric arrays become Python scalars, other
    arrays their rows."""
    picked = list(range(n)) if rows is None else [int(i) for i in rows]
    full_keys, full_cols, partial = [], [], []
    for key, value in infos.items():
        if key[:1] == "_" and key[1:] in infos:
            continue
        if isinstance(value, dict):
            column: Sequence[Any] = unbatch_infos(value, n, picked)
        elif isinstance(value, np.ndarray) and value.ndim == 1 and value.dtype != object:
            column = value.tolist() if rows is None else value[picked].tolist()
        else:
            column = list(value) if rows is None else [value[i] for i in picked]
        mask = infos.get("_" + key)
        if mask is None or mask.all():
            full_keys.append(key)
            full_cols.append(column)
        else:
            has = np.asarray(mask)[picked].tolist()
            partial.append((key, column, [j for j, h in enumerate(has) if h]))
    out = ([dict(zip(full_keys, row)) for row in zip(*full_cols)]
           if full_keys else [{} for _ in picked])
    for key, column, worlds in partial:
        for j in worlds:
            out[j][key] = column[j]
    return out


def _rows(obs: Any, index: np.ndarray) -> Any:
    """The rows ``index`` of a batched observation (array or dict of arrays), copied."""
    if isinstance(obs, dict):
        return {k: _rows(v, index) for k, v in obs.items()}
    return np.array(obs[index], copy=True)


def _row(obs: Any, i: int) -> Any:
    if isinstance(obs, dict):
        return {k: _row(v, i) for k, v in obs.items()}
    return obs[i]


def _put_rows(dst: Any, index: np.ndarray, src: Any) -> Any:
    """``dst`` (a copy) with rows ``index`` taken from ``src``."""
    if isinstance(dst, dict):
        return {k: _put_rows(dst[k], index, src[k]) for k in dst}
    out = np.array(dst, copy=True)
    out[index] = src[index]
    return out


class Sb3VecEnv(VecEnv):
    """SB3's ``VecEnv`` over a gymnasium ``VectorEnv`` in NEXT_STEP autoreset mode.

    ``step_wait`` returns observations in which a done world's row is already its reset
    observation (the done worlds are reset together through ``options={"reset_mask": done}``,
    with no seed: each world goes on with its own random stream), ``infos[i]`` with
    ``"terminal_observation"`` (done worlds only) and ``"TimeLimit.truncated"`` (truncated and
    not terminated), and the reset infos in ``reset_infos``. ``seed(s)`` seeds world ``i`` with
    ``s + i`` at the next ``reset()``. A vector env of sub-envs (gymnasium's sync one) answers
    ``get_attr`` / ``set_attr`` / ``env_method`` per sub-env; a batched one (the worlds are
    rows of one state) answers ``get_attr`` with its own attribute for every world, and
    ``set_attr`` for all worlds at once.
    """

    def __init__(self, venv: VectorEnv) -> None:
        if not isinstance(venv, VectorEnv):
            raise ValueError(f"venv must be a gymnasium VectorEnv, got {type(venv).__name__}")
        mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if AutoresetMode(mode) != AutoresetMode.NEXT_STEP:
            raise ValueError(f"venv autoreset_mode must be {AutoresetMode.NEXT_STEP}, got {mode}")
        self.venv = venv
        self._sub_envs: list[gym.Env] | None = getattr(venv, "envs", None)
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self.metadata = dict(venv.metadata)

    @property
    def spec(self):
        """The env spec of the vector env (``VecMonitor`` reads its id)."""
        return getattr(self.venv, "spec", None)

    # ---- reset and step ------------------------------------------------------------------------
    def _seed_argument(self) -> int | list[int | None] | None:
        seeds = self._seeds
        if all(s is None for s in seeds):
            return None
        if all(s is not None for s in seeds) and list(seeds) == list(
                range(seeds[0], seeds[0] + self.num_envs)):
            return int(seeds[0])
        return list(seeds)

    def _options_argument(self) -> dict | None:
        first = self._options[0]
        if any(o != first for o in self._options[1:]):
            raise ValueError("set_options: the worlds of one vector env take one options dict; "
                             "got different options per world")
        return dict(first) if first else None

    def reset(self) -> Any:
        obs, infos = self.venv.reset(seed=self._seed_argument(), options=self._options_argument())
        self.reset_infos = unbatch_infos(infos, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        terminated, truncated = np.asarray(terminated, bool), np.asarray(truncated, bool)
        dones = terminated | truncated
        infos = {**infos, TRUNCATED: truncated & ~terminated}
        world_infos = unbatch_infos(infos, self.num_envs)
        if dones.any():
            done = np.flatnonzero(dones)
            last = _rows(obs, done)
            reset_obs, reset_info = self.venv.reset(options={"reset_mask": dones.copy()})
            obs = _put_rows(obs, done, reset_obs)
            reset_infos = unbatch_infos(reset_info, self.num_envs, done)
            for j, i in enumerate(done):
                world_infos[i][TERMINAL_OBS] = _row(last, j)
                self.reset_infos[i] = reset_infos[j]
        return obs, np.asarray(rewards, dtype=np.float32), dones, world_infos

    def close(self) -> None:
        self.venv.close()

    # ---- attributes and methods ------------------------------------------------------------
    def _targets(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of each selected world: per sub-env, or the batched env's own."""
        targets = self._targets(indices)
        if self._sub_envs is not None:
            return [self._sub_envs[i].get_wrapper_attr(attr_name) for i in targets]
        value = getattr(self.venv, attr_name)
        return [value for _ in targets]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute per sub-env, or on the batched env (all worlds only)."""
        targets = self._targets(indices)
        if self._sub_envs is not None:
            for i in targets:
                setattr(self._sub_envs[i], attr_name, value)
        elif sorted(targets) == list(range(self.num_envs)):
            setattr(self.venv, attr_name, value)
        else:
            raise NotImplementedError(
                f"set_attr({attr_name!r}) on worlds {targets}: the worlds of "
                f"{type(self.venv).__name__} share one batched state; set it for all worlds "
                "(indices=None)")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        """Call the method of each selected sub-env (vector envs of sub-envs only)."""
        if self._sub_envs is None:
            raise NotImplementedError(
                f"env_method({method_name!r}): {type(self.venv).__name__} steps its worlds as "
                "one batch and has no per-world env objects; call the vector env itself "
                "(Sb3VecEnv.venv)")
        return [self._sub_envs[i].get_wrapper_attr(method_name)(*method_args, **method_kwargs)
                for i in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        """Whether each selected sub-env is wrapped in ``wrapper_class`` (batched worlds:
        never; wrap the SB3 vec env instead, e.g. ``VecMonitor``)."""
        from stable_baselines3.common.env_util import is_wrapped

        targets = self._targets(indices)
        if self._sub_envs is None:
            return [False for _ in targets]
        return [is_wrapped(self._sub_envs[i], wrapper_class) for i in targets]

    def world_envs(self) -> list[gym.Env]:
        """The env of each world, for agents that read the env (experts: ``reset(env, seed)``,
        ``env.unwrapped.perceive()``): the sub-envs of a sync vector env."""
        if self._sub_envs is None:
            raise NotImplementedError(
                f"the worlds of {type(self.venv).__name__} are rows of one batch, not envs; "
                "agents that read the env (planner experts) need "
                "native_vec_env(..., per_world=True)")
        return list(self._sub_envs)

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            warnings.warn(f"render mode is {self.render_mode}, get_images needs 'rgb_array'",
                          stacklevel=2)
            return [None for _ in range(self.num_envs)]
        frames = self.venv.render()
        if frames is None:
            return [None for _ in range(self.num_envs)]
        return list(frames)


def native_vec_env(env_id: str, env_config: dict | None, num_envs: int,
                   render_mode: str | None = None, per_world: bool = False) -> VectorEnv:
    """``num_envs`` worlds of ``env_id`` as one gymnasium ``VectorEnv``: the id's batched
    vector env (``vector_entry_point``), else gymnasium's sync vector env of the single env.
    ``per_world``: agents will read each world's env (``perceive()`` is a single-env method),
    so the sync one, whose worlds are envs (``Sb3VecEnv.world_envs``)."""
    from ..agents.episode import check_env_id

    if num_envs < 1:
        raise ValueError(f"num_envs must be >= 1, got {num_envs}")
    check_env_id(env_id)
    kwargs: dict[str, Any] = {"render_mode": render_mode} if render_mode else {}
    if env_config:
        kwargs["config"] = dict(env_config)
    batched = gym.spec(env_id).vector_entry_point is not None and not per_world
    return gym.make_vec(env_id, num_envs=num_envs,
                        vectorization_mode="vector_entry_point" if batched else "sync", **kwargs)


def make_sb3_vec_env(env_id: str, env_config: dict | None, num_envs: int, seed: int | None = None,
                     monitor: bool = True, expert: str | None = None) -> VecEnv:
    """``Sb3VecEnv(native_vec_env(...))``, seeded ``seed, seed + 1, ...`` at the first
    ``reset()``; in a ``VecMonitor`` (episode statistics in ``info["episode"]``) if
    ``monitor``; with per-world ``expert`` labels (``VecExpertLabels``) if ``expert``."""
    venv: VecEnv = Sb3VecEnv(native_vec_env(env_id, env_config, num_envs,
                                            per_world=bool(expert)))
    if monitor:
        from stable_baselines3.common.vec_env import VecMonitor

        venv = VecMonitor(venv)
    if expert:
        venv = VecExpertLabels(venv, expert)
    if seed is not None:
        venv.seed(seed)
    return venv


class VecExpertLabels(VecEnvWrapper):
    """Puts the expert's action for each world's returned state in ``infos[i]["expert_action"]``
    (``None`` on done steps: the next state is the reset one, labelled in
    ``reset_infos[i]["expert_action"]``) and its latency [s] in ``"expert_latency_s"``, with one
    expert (any ``make_agent`` name) per world, reset on every reset of its world. The vec env
    (or the one it wraps) is an ``Sb3VecEnv`` whose worlds are envs (``world_envs``); they step
    together, the experts act one world at a time."""

    def __init__(self, venv: VecEnv, expert_name: str, **expert_kwargs: Any) -> None:
        from ..agents import make_agent

        super().__init__(venv)
        base = venv.unwrapped
        if not isinstance(base, Sb3VecEnv):
            raise ValueError(f"VecExpertLabels needs an Sb3VecEnv, got {type(base).__name__}")
        self.base = base
        self.worlds = base.world_envs()
        self.experts = [make_agent(expert_name, **expert_kwargs) for _ in range(self.num_envs)]
        self._next_seeds: list[int | None] = [None] * self.num_envs

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._next_seeds = list(self.venv.seed(seed))
        return self._next_seeds

    def _label(self, i: int, obs: Any, info: dict) -> None:
        t = time.perf_counter()
        action = self.experts[i].act(obs, info)
        info[EXPERT_KEY] = np.asarray(action).copy() if np.ndim(action) else action
        info[LATENCY_KEY] = time.perf_counter() - t

    def _reset_world(self, i: int, obs: Any, seed: int | None) -> None:
        self.experts[i].reset(self.worlds[i], seed=seed)
        self._label(i, _row(obs, i), self.base.reset_infos[i])

    def reset(self) -> Any:
        seeds, self._next_seeds = self._next_seeds, [None] * self.num_envs
        obs = self.venv.reset()
        for i in range(self.num_envs):
            self._reset_world(i, obs, seeds[i])
        self.reset_infos = self.base.reset_infos
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in range(self.num_envs):
            if dones[i]:
                infos[i][EXPERT_KEY], infos[i][LATENCY_KEY] = None, 0.0
                self._reset_world(i, obs, None)
            else:
                self._label(i, _row(obs, i), infos[i])
        self.reset_infos = self.base.reset_infos
        return obs, rewards, dones, infos
