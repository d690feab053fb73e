"""The native vector env: B worlds of one scenario stepped as one numpy batch.

``gym.make_vec(id, num_envs=B, vectorization_mode="vector_entry_point")``. World i behaves as
the single env reset with seed ``seed + i`` (same spawn, same kernel); autoreset follows
gymnasium's default (next step). Design and limits: docs/design/vector.md.
"""

from __future__ import annotations

from dataclasses import fields, replace
from functools import lru_cache, partial
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..traffic.neighbours import lane_frame
from ..traffic.state import Traffic, make_traffic, take_rows
from . import kernel
from .actions import make_action_type
from .kernel import RouteStatus, StepStats
from .observations import make_observation_type
from .world import Spawn, World, WorldOwner

BATCHED_OBSERVATIONS = ("kinematics", "Kinematics", "OccupancyGrid", "TimeToCollision")


@lru_cache(maxsize=32)
def _array_fields(cls: type) -> tuple[str, ...]:
    """The field names of the dataclass ``cls``."""
    return tuple(f.name for f in fields(cls))


def _padded(items: list[np.ndarray], n: int, fill: Any = 0) -> np.ndarray:
    """Unbatched (M_i,) arrays stacked into one (k, n) array, each padded with ``fill``
    (dtype of the first item)."""
    first = np.asarray(items[0])
    out = np.full((len(items), n), fill, dtype=first.dtype)
    for j, a in enumerate(items):
        a = np.asarray(a)
        m = a.shape[-1]
        if m > n:
            raise ValueError(f"a world of {m} vehicles does not fit {n} slots")
        out[j, :m] = a
    return out


def _padded_dataclass(items: list[Any], n: int) -> Any:
    """Equal dataclasses of (M_i,) arrays (or None) stacked into one of (k, n) arrays,
    zero-padded."""
    if items[0] is None:
        return None
    return replace(items[0], **{name: _padded([getattr(it, name) for it in items], n)
                                for name in _array_fields(type(items[0]))
                                if isinstance(getattr(items[0], name), np.ndarray)})


def _padded_traffic(items: list[Traffic], padding: Traffic) -> Traffic:
    """Unbatched worlds stacked into one (k, n) Traffic, the slots past each world's vehicles
    taken from ``padding`` (an unbatched world of n inactive vehicles)."""
    n, k = padding.n, len(items)
    counts = [tr.n for tr in items]
    if max(counts) > n:
        raise ValueError(f"a world of {max(counts)} vehicles does not fit {n} slots")
    out = {}
    for name in _array_fields(Traffic):
        pad = getattr(padding, name)
        values = [getattr(tr, name) for tr in items]
        first = np.asarray(values[0])
        dtype = pad.dtype if first.dtype == pad.dtype else np.result_type(pad, first)
        arr = np.empty((k, n), dtype=dtype)
        arr[:] = pad
        for j, (m, v) in enumerate(zip(counts, values, strict=True)):
            arr[j, :m] = v
        out[name] = arr
    return Traffic(**out)


def _write_rows(batch: Any, rows: np.ndarray, new: Any, num: int) -> None:
    """Write the ``(len(rows), ...)`` arrays of the dataclass ``new`` into rows ``rows`` of
    ``batch`` (the same dataclass over ``num`` worlds), in place."""
    if batch is None:
        return
    one = int(rows[0]) if len(rows) == 1 else None  # one row: basic indexing is cheaper
    for name in _array_fields(type(batch)):
        arr = getattr(batch, name)
        if not isinstance(arr, np.ndarray):  # a flag shared by every world
            continue
        value = getattr(new, name)
        if not arr.flags.writeable or arr.ndim != value.ndim or arr.shape[0] != num:
            arr = np.array(np.broadcast_to(arr, (num,) + value.shape[1:]))  # its own array
            setattr(batch, name, arr)
        if one is None:
            arr[rows] = value
        else:
            arr[one] = value[0]


def _world_rows(world: World, rows: np.ndarray) -> World:
    """The worlds ``rows`` of a batch of ``num`` worlds, as a batch of their own (copies)."""
    out = take_rows(world, rows, min_ndim=1)
    out.traffic = take_rows(world.traffic, rows)
    out.frame = take_rows(world.frame, rows)
    out.scenario = take_rows(world.scenario, rows)
    return out


class _RowsOwner(WorldOwner):
    """The vector env seen through some of its worlds (``world``: those rows only), as an
    observation type's owner: what a partial reset observes. Everything but the world is the
    vector env's."""

    def __init__(self, env: EpsilonVectorEnv) -> None:
        self._env = env
        self.world: World | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.world.batch_shape

    @property
    def ego_lane(self) -> np.ndarray:
        return self.world.ego_lane


class EpsilonVectorEnv(WorldOwner, VectorEnv):
    """``num_envs`` worlds of the scenario ``env_class`` (an ``EpsilonEnv`` subclass) with
    ``config``, stepped together. Observations ``(B, V, F)`` (the kinematics types), rewards,
    terminations, truncations ``(B,)``, infos a dict of arrays with ``_key`` masks."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, env_class: type, num_envs: int, config: dict | None = None,
                 render_mode: str | None = None, max_episode_steps: int | None = None) -> None:
        if not isinstance(num_envs, (int, np.integer)) or isinstance(num_envs, bool) \
                or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the native vector env does not "
                             "render; use gym.make for rendering")
        self.template = env_class(config=config)
        self.template.reset(seed=0)
        cfg = self.template.config
        obs_type = cfg["observation"]["type"]
        if obs_type not in BATCHED_OBSERVATIONS:
            raise ValueError(
                f"config['observation']['type'] = {obs_type!r} is not batched by the native "
                f"vector env (allowed: {list(BATCHED_OBSERVATIONS)}); use "
                f"vectorization_mode='sync' or 'async' for it")
        self.config = cfg
        self.num_envs = int(num_envs)
        self.render_mode = None
        self.max_episode_steps = max_episode_steps
        self.geometry = self.template.geometry
        self.road = self.template.road
        self.road_width = self.template.road_width
        self.road_center_y = self.template.road_center_y
        self.PERCEPTION_DISTANCE = self.template.PERCEPTION_DISTANCE
        self._route = self.template.route()
        self.single_action_space = self.template.action_space
        self.single_observation_space = self.template.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.n_slots = self._slot_count()
        self._padding = make_traffic(self.n_slots, active=False, mobil=False)
        self.action_type = make_action_type(self, cfg["action"])
        self.observation_type = make_observation_type(self, cfg["observation"])
        # a partial reset observes the reset worlds alone where the observation of a world
        # reads only its World (not the action type's per-world state)
        self._rows_owner = _RowsOwner(self)
        self._rows_observation = (
            make_observation_type(self._rows_owner, cfg["observation"])
            if getattr(self.observation_type, "world_only", False) else None)
        self._obs: np.ndarray | None = None  # the last observation returned
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self.world: World | None = None
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._np_random, self._np_random_seed = seeding.np_random(None)

    def _slot_count(self) -> int:
        """Vehicle slots per world: the largest world this config can spawn."""
        cfg = self.config
        return 1 + int(cfg["vehicles_count"]) + int(cfg.get("ramp_vehicles_count", 0))

    # ---- the owner interface of the action and observation types ---------------------------
    @property
    def batch_shape(self) -> tuple[int, ...]:
        return (self.num_envs,)

    @property
    def main_lanes_count(self) -> int:
        return self.template.main_lanes_count

    @property
    def ego_lane(self) -> np.ndarray:
        return self.world.ego_lane

    @property
    def reference_speed(self) -> np.ndarray:
        limits = self.geometry.speed_limits[self.world.ego_lane]
        return np.minimum(float(self.config["ego_desired_speed"]), limits)

    # ---- spawning ----------------------------------------------------------------------------
    def _spawn_world(self, i: int, seed: int | None) -> tuple[Spawn, int]:
        """World i's next spawn and event key, drawn from its own generator (seeded anew when
        ``seed`` is given), exactly as the single env's ``_new_world`` draws them."""
        if seed is not None or self._rngs[i] is None:
            self._rngs[i], _ = seeding.np_random(seed)
        self.template._np_random = self._rngs[i]
        return self.template._draw_spawn(perception=False)

    def _reset_rows(self, rows: np.ndarray, seeds: list[int | None]) -> None:
        """Respawn the worlds ``rows``: their spawns padded to ``n_slots`` and stacked, one
        lane frame for them all (a world's frame does not depend on the others)."""
        drawn = [self._spawn_world(int(i), seeds[int(i)]) for i in rows]
        spawns = [sp for sp, _ in drawn]
        n = self.n_slots
        traffic = _padded_traffic([sp.traffic for sp in spawns], self._padding)
        frame = lane_frame(self.geometry, traffic)
        counts = np.array([sp.traffic.n for sp in spawns])
        traffic.lane = np.where(np.arange(n) < counts[:, None], frame.nearest, traffic.lane)
        styles = _padded([sp.styles for sp in spawns], n, -1)
        intentions = _padded([sp.intentions for sp in spawns], n, 0)
        scenario = _padded_dataclass([sp.scenario for sp in spawns], n)
        keys = [key for _, key in drawn]
        if self.world is None or len(rows) == self.num_envs:
            b = self.num_envs
            self.world = World(
                geometry=self.geometry, traffic=traffic, frame=frame, styles=styles,
                intentions=intentions, scenario=scenario, time=np.zeros(b),
                ticks=np.zeros(b, dtype=np.int64), key=np.array(keys, dtype=np.uint64),
                progress=np.zeros(b))
        else:
            w, b = self.world, self.num_envs
            _write_rows(w.traffic, rows, traffic, b)
            _write_rows(w.frame, rows, frame, b)
            _write_rows(w.scenario, rows, scenario, b)
            w.styles[rows], w.intentions[rows] = styles, intentions
            w.time[rows], w.ticks[rows], w.progress[rows] = 0.0, 0, 0.0
            w.key[rows] = keys
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[rows] = True
        self.action_type.reset_worlds(mask)

    # ---- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every world (or those of ``options["reset_mask"]``); ``seed``: None, an int
        (world i gets seed + i) or a list of one seed per world."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: a list of {self.num_envs} seeds (one per world) was "
                                 f"expected, got {len(seeds)}")
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},) with at least one True, got {mask!r}")
            if self.world is None and not mask.all():
                raise ValueError("options['reset_mask']: the first reset must reset every world")
        rows = np.flatnonzero(mask)
        self._reset_rows(rows, seeds)
        self._autoreset[rows] = False
        actions = self._sample_actions(mask)
        # a partial reset observes and describes only the reset worlds; the others keep their
        # last observation (as gymnasium's own vector envs do)
        partial = self._obs is not None and not mask.all()
        world = _world_rows(self.world, rows) if partial else self.world
        shape = world.batch_shape
        route = kernel.route_status(world, self._route, np.zeros(shape, dtype=bool))
        info = self._infos(StepStats.empty(shape), route, actions[rows] if partial else actions,
                           mask, world=world, rows=rows if partial else None)
        if not partial:
            self._obs = self.observation_type.observe()
        elif self._rows_observation is None:
            self._obs = self._obs.copy()
            self._obs[rows] = self.observation_type.observe()[rows]
        else:
            self._rows_owner.world = world
            self._obs = self._obs.copy()
            self._obs[rows] = self._rows_observation.observe()
            self._rows_owner.world = None
        return self._obs.copy(), info

    def step(self, actions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if self.world is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        actions = np.asarray(actions)
        self.action_type.act_batch(actions)
        cfg, world = self.config, self.world
        frames = int(round(cfg["simulation_frequency"] / cfg["policy_frequency"]))
        dt = 1.0 / cfg["simulation_frequency"]
        world.time = world.time + 1.0 / cfg["policy_frequency"]
        stats = kernel.advance(world, frames, dt, self.action_type.tick,
                               self.template._scenario_tick)
        reset = self._autoreset.copy()
        if reset.any():
            self._reset_rows(np.flatnonzero(reset), [None] * self.num_envs)
            stats = StepStats(**{f.name: np.where(reset, getattr(StepStats.empty(
                self.batch_shape), f.name), getattr(stats, f.name)) for f in fields(stats)})
        truncated = kernel.truncated(world, cfg)
        route = kernel.route_status(world, self._route, truncated, stats.step_progress)
        terminated = kernel.terminated(world, route, cfg)
        if self.max_episode_steps is not None:
            steps = np.round(world.time * cfg["policy_frequency"])
            truncated = truncated | (steps >= self.max_episode_steps)
        terms = kernel.reward_terms(world, stats, route, cfg, self.main_lanes_count)
        rewards = np.where(reset, 0.0, kernel.reward(terms, cfg))
        terminated, truncated = terminated & ~reset, truncated & ~reset
        self._autoreset = terminated | truncated
        info = self._infos(stats, route, actions, np.ones(self.num_envs, dtype=bool), terms)
        self._obs = self.observation_type.observe()
        return self._obs.copy(), rewards, terminated, truncated, info

    def _sample_actions(self, mask: np.ndarray) -> np.ndarray:
        """A reset info's ``action``: a sample of the action space for the worlds in ``mask``
        (zeros elsewhere)."""
        space = self.action_space
        space.seed(int(self._np_random.integers(2**31)))
        return np.where(mask.reshape((-1,) + (1,) * (len(space.shape) - 1)), space.sample(),
                        0).astype(space.dtype)

    def _infos(self, stats: StepStats, route: RouteStatus, actions: np.ndarray,
               mask: np.ndarray, terms: dict | None = None, world: World | None = None,
               rows: np.ndarray | None = None) -> dict[str, Any]:
        """The info of the worlds in ``mask``; ``world``: only the worlds ``rows`` (stats,
        route and actions of those rows), the others zero."""
        cfg = self.config
        world = self.world if world is None else world
        values = kernel.infos(world, stats, route, cfg, self.main_lanes_count)
        values["action"] = actions
        if terms is None:
            terms = kernel.reward_terms(world, stats, route, cfg, self.main_lanes_count)
        values["rewards"] = {k: np.asarray(v, dtype=float) for k, v in terms.items()}
        if rows is not None:
            values = _scattered(values, rows, self.num_envs)
        return _masked(values, mask)

    def close_extras(self, **kwargs) -> None:
        self.template.close()


def _scattered(values: dict[str, Any], rows: np.ndarray, num: int) -> dict[str, Any]:
    """Per-world values of the worlds ``rows`` (nested dicts likewise) as arrays over all
    ``num`` worlds, zero (False) elsewhere."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        if isinstance(v, dict):
            out[k] = _scattered(v, rows, num)
            continue
        v = np.asarray(v)
        full = np.zeros((num,) + v.shape[1:], dtype=v.dtype)
        full[rows] = v
        out[k] = full
    return out


def _masked(values: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """gymnasium's vector info layout: every key with its ``_key`` bool mask (nested dicts
    likewise)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        out[k] = _masked(v, mask) if isinstance(v, dict) else np.asarray(v)
        out[f"_{k}"] = mask.copy()
    return out


def __getattr__(name: str):
    """The registered ``vector_entry_point`` strings ``epsilon_gym.envs.vector:<EnvClass>``:
    a factory ``(num_envs, **kwargs) -> EpsilonVectorEnv`` of that scenario class (one of
    ``envs.scenarios`` / ``envs.route_scenarios``)."""
    from . import route_scenarios, scenarios

    for module in (scenarios, route_scenarios):
        env_class = getattr(module, name, None)
        if isinstance(env_class, type) and name.endswith("Env"):
            return partial(EpsilonVectorEnv, env_class)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
