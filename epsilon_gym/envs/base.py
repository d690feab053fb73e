"""The interactive highway env: highway-env's ``AbstractEnv`` stepped by ``traffic/`` arrays.

highway-env provides config handling, the road network and rendering; the traffic is the array
world of ``epsilon_gym.traffic``; ``env.road`` / ``env.vehicle`` are highway-env objects that read
those arrays on access (envs/mirrors.py).
Reward terms, termination and design notes: docs/design/envs.md.
"""

from __future__ import annotations

import atexit
import copy
import os
import shutil
import tempfile

import numpy as np
from gymnasium.error import ResetNeeded
from highway_env.envs.common.abstract import AbstractEnv

from ..traffic.ego_control import action_index
from ..traffic.neighbours import lane_frame
from ..traffic.road import RoadGeometry
from ..traffic.scene import EgoState, OracleState, Route, Scene
from ..traffic.state import KEEP, LEFT, RIGHT
from . import kernel
from .actions import MetaAction, SemanticAction, make_action_type, side_lanes
from .config import default_config, validate
from .info_keys import INFO_KEYS
from .kernel import StepStats
from .mirrors import TrafficRoad
from .observations import make_observation_type
from .world import Spawn, World, WorldOwner


def ensure_xdg_runtime_dir() -> None:
    """Give SDL a private runtime directory (a fresh 0700 temporary directory, removed at
    exit) when ``XDG_RUNTIME_DIR`` is unset, so that a headless render prints no
    "XDG_RUNTIME_DIR is invalid or not set" error. Must run before pygame initialises."""
    if os.environ.get("XDG_RUNTIME_DIR"):
        return
    path = tempfile.mkdtemp(prefix="epsilon_gym-xdg-")
    os.environ["XDG_RUNTIME_DIR"] = path
    atexit.register(shutil.rmtree, path, ignore_errors=True)


class EpsilonEnv(WorldOwner, AbstractEnv):
    """Base class of the epsilon_gym scenarios. Subclasses build the road and the population
    (``_build_road``, ``_spawn``) and may add per-tick behaviour (``_scenario_tick``)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    # ---- configuration -------------------------------------------------------------------
    @classmethod
    def default_config(cls) -> dict:
        return default_config()

    def configure(self, config: dict | None) -> None:
        """Merge ``config`` into the current config after checking it (``ValueError`` naming
        the key on bad input; nothing is changed then)."""
        if config:
            validate(config, self.default_config())
            merged = {**self.config, **config}
            validate(merged, self.default_config())
            self._check_config(merged)
        super().configure(config)

    def _check_config(self, config: dict) -> None:
        """Scenario-specific checks of a complete config (raise ``ValueError``)."""

    def define_spaces(self) -> None:
        """Build the action and observation types. The space objects are kept across resets
        while they are unchanged, so a seed given to ``env.action_space.seed`` survives reset
        (highway-env recreates them on every reset)."""
        self.action_type = make_action_type(self, self.config["action"])
        self.observation_type = make_observation_type(self, self.config["observation"])
        action_space = self.action_type.space()
        observation_space = self.observation_type.space()
        if self.action_space != action_space:
            self.action_space = action_space
        if self.observation_space != observation_space:
            self.observation_space = observation_space

    # ---- scene ----------------------------------------------------------------------------
    def _build_road(self) -> tuple[RoadGeometry, object]:
        """Return the lane geometry and the highway-env ``Road`` used for rendering. The
        geometry depends on the config only (the worlds of a vector env share it)."""
        raise NotImplementedError

    def _spawn(self) -> Spawn:
        """A new unbatched world (ego = vehicle 0), drawn from ``self.np_random``."""
        raise NotImplementedError

    def _scenario_tick(self, world: World, dt: float) -> None:
        """Scenario behaviour run before every simulation tick (cut-ins, braking waves), in
        place on ``world``; batch-generic (``world.batch_shape`` () or (B,))."""

    def route(self) -> Route | None:
        """The ego's navigation goal (None: none), from the config and ``self.geometry``."""
        return None

    def _draw_spawn(self, perception: bool = True) -> tuple[Spawn, int]:
        """Draw an unbatched world from ``self.np_random`` (the geometry must be built): its
        spawn (styles and intentions as arrays) and its event key. ``tr.lane`` is set by the
        caller from the lane frame (``_new_world``). ``perception``: also seed the perception
        noise generator (a world without ``perceive()`` skips it; the draws are the same)."""
        seeds = self.np_random.integers(0, 2**63 - 1, size=3)
        if perception:
            self._perception_rng = np.random.default_rng(int(seeds[0]))
        spawn = self._spawn()
        n = spawn.traffic.n
        intentions = spawn.intentions
        if intentions is None or len(intentions) != n:
            intentions = np.full(n, KEEP, dtype=np.int64)
        return Spawn(spawn.traffic, np.asarray(spawn.styles), np.asarray(intentions),
                     spawn.scenario), int(seeds[1])

    def _new_world(self) -> World:
        """Spawn an unbatched world from ``self.np_random`` (the geometry must be built)."""
        spawn, key = self._draw_spawn()
        tr = spawn.traffic
        frame = lane_frame(self.geometry, tr)
        tr.lane = frame.nearest.copy()
        return World(geometry=self.geometry, traffic=tr, frame=frame, styles=spawn.styles,
                     intentions=spawn.intentions, scenario=spawn.scenario, time=np.array(0.0),
                     ticks=np.array(0), key=np.array(key, dtype=np.uint64),
                     progress=np.array(0.0))

    def _reset(self) -> None:
        self.geometry, road = self._build_road()
        self.road = TrafficRoad(self, road)
        widths = self.geometry.widths
        ys = np.array([ln.points[0, 1] for ln in self.geometry.lanes[: self.main_lanes_count]])
        self.road_width = float(ys.max() - ys.min() + widths[0])
        self.road_center_y = float(0.5 * (ys.max() + ys.min()))
        self._route = self.route()
        self.world = self._new_world()
        self.world.log = []
        shape = self.world.batch_shape
        self._stats = StepStats.empty(shape)
        self._route_status = kernel.route_status(self.world, self._route, np.array(False))
        self._terms = self._reward_terms()
        self._scene_cache = None
        self._episode_over = False
        self.action_type.reset_worlds(np.array(True))
        self.vehicle = self.road.mirror(0)

    # ---- the world's arrays ----------------------------------------------------------------
    @property
    def styles(self) -> np.ndarray:
        return self.world.styles

    @property
    def intentions(self) -> np.ndarray:
        return self.world.intentions

    @property
    def events(self) -> list[dict]:
        """The episode's events (collisions, scenario events), oldest first."""
        return self.world.log

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return ()

    @property
    def main_lanes_count(self) -> int:
        return int(self.config["lanes_count"])

    @property
    def ego_lane(self) -> int:
        return int(self.world.frame.nearest[0])

    @property
    def reference_speed(self) -> float:
        """The ego's desired speed capped by its lane's speed limit [m/s]."""
        limit = self.geometry.lanes[self.ego_lane].speed_limit
        return float(min(self.config["ego_desired_speed"], limit))

    # ---- stepping -------------------------------------------------------------------------
    def step(self, action):
        """One policy step. Raises ``ValueError`` for an action outside the action space and
        ``gymnasium.error.ResetNeeded`` once the episode has ended (call ``reset()``)."""
        if self._episode_over:
            raise ResetNeeded("the episode has ended (terminated or truncated): "
                              "call reset() before step()")
        self.action_type.check(action)
        obs, reward, terminated, truncated, info = super().step(action)
        self._episode_over = bool(terminated or truncated)
        return obs, reward, terminated, truncated, info

    def _simulate(self, action=None) -> None:
        frames = int(round(self.config["simulation_frequency"] / self.config["policy_frequency"]))
        dt = 1.0 / self.config["simulation_frequency"]
        if action is not None:
            self.action_type.act(action)
        world = self.world
        world.time = np.array(float(self.time))

        def render_between(k: int) -> None:
            if k < frames - 1 and self.viewer is not None and self.enable_auto_render:
                self._automatic_rendering()

        self._stats = kernel.advance(world, frames, dt, self.action_type.tick,
                                     self._scenario_tick, render_between)
        self.steps = int(world.ticks)
        self.enable_auto_render = False
        self._route_status = kernel.route_status(world, self._route,
                                                 kernel.truncated(world, self.config),
                                                 self._stats.step_progress)
        self._terms = self._reward_terms()
        self._scene_cache = None

    # ---- reward / termination / info ------------------------------------------------------
    @property
    def offroad(self) -> bool:
        return bool(kernel.offroad(self.world))

    def _reward_terms(self) -> dict[str, np.ndarray]:
        """The reward terms of the state after the last step (or reset), computed once."""
        return kernel.reward_terms(self.world, self._stats, self._route_status, self.config,
                                   self.main_lanes_count)

    def _rewards(self, action) -> dict[str, float]:
        return {k: float(v) for k, v in self._terms.items()}

    def _reward(self, action) -> float:
        return float(kernel.reward(self._terms, self.config))

    def _is_terminated(self) -> bool:
        return bool(kernel.terminated(self.world, self._route_status, self.config))

    def _is_truncated(self) -> bool:
        return bool(kernel.truncated(self.world, self.config))

    def _info(self, obs, action=None) -> dict:
        self.world.time = np.array(float(self.time))
        values = kernel.infos(self.world, self._stats, self._route_status, self.config,
                              self.main_lanes_count)
        info = {k: np.asarray(v).item() for k, v in values.items()}
        info["action"] = action
        info["rewards"] = self._rewards(action)
        info = {k: info[k] for k in INFO_KEYS}
        assert tuple(info) == INFO_KEYS
        return info

    # ---- perception -----------------------------------------------------------------------
    def perceive(self) -> Scene:
        """What the ego's sensors report now: its own state (exact), the other vehicles within
        ``sensor_range`` with Gaussian noise of the configured stds on position, speed and
        heading, the lane geometry and speed limit. Never driver parameters or intentions.
        The same call within one step returns the same (cached) scene."""
        if self._scene_cache is not None:
            return self._scene_cache
        tr = self.traffic
        noise = self.config["perception_noise"]
        pos_std = float(noise.get("position_std", 0.0))
        spd_std = float(noise.get("speed_std", 0.0))
        hdg_std = float(noise.get("heading_std", 0.0))
        dist = np.hypot(tr.x - tr.x[0], tr.y - tr.y[0])
        idx = np.flatnonzero(tr.active & (dist <= self.config["sensor_range"]))
        idx = idx[idx != 0]
        m = len(idx)
        rng = self._perception_rng
        lane = self.ego_lane
        ego = EgoState(
            x=float(tr.x[0]), y=float(tr.y[0]), heading=float(tr.heading[0]),
            speed=float(tr.speed[0]),
            accel=float(tr.accel[0]), length=float(tr.length[0]), width=float(tr.width[0]),
            lane=lane, target_lane=int(tr.target_lane[0]),
        )
        self._scene_cache = Scene(
            time=float(self.time), ego=ego, road=self.geometry,
            speed_limit=float(self.geometry.lanes[lane].speed_limit),
            desired_speed=float(self.config["ego_desired_speed"]),
            ids=idx.copy(),
            x=tr.x[idx] + rng.normal(0.0, pos_std, m) if pos_std else tr.x[idx].copy(),
            y=tr.y[idx] + rng.normal(0.0, pos_std, m) if pos_std else tr.y[idx].copy(),
            heading=(tr.heading[idx] + rng.normal(0.0, hdg_std, m) if hdg_std
                     else tr.heading[idx].copy()),
            speed=(np.maximum(tr.speed[idx] + rng.normal(0.0, spd_std, m), 0.0) if spd_std
                   else tr.speed[idx].copy()),
            length=np.asarray(tr.length)[idx].copy(), width=np.asarray(tr.width)[idx].copy(),
            position_std=pos_std, speed_std=spd_std, heading_std=hdg_std,
            dt=1.0 / self.config["simulation_frequency"], route=self._route,
        )
        return self._scene_cache

    def oracle_state(self) -> OracleState:
        """Hidden ground truth for the explicitly named oracle ablation and for tests: the true
        traffic arrays, each vehicle's style index and lateral intention. Planners never read
        it except ``eudm-oracle``."""
        return OracleState(traffic=self.traffic.copy(), styles=self.styles.copy(),
                           intentions=self.intentions.copy())

    # ---- highway-env API on the arrays -----------------------------------------------------
    def get_available_actions(self) -> list[int]:
        """The action indices available now, ascending. ``meta`` and ``DiscreteMetaAction``
        (as highway-env defines it): IDLE always, LANE_LEFT / LANE_RIGHT when that neighbour
        lane is beside the ego here (``actions.side_lanes``), FASTER / SLOWER unless the target
        speed is the highest / lowest of ``target_speeds``. ``semantic``: the lateral LEFT /
        RIGHT actions (all three longitudinal ones) when that neighbour lane is beside the ego,
        KEEP always.
        ``NotImplementedError`` for the other action types."""
        at = self.action_type
        left, right = side_lanes(self)
        has_left, has_right = bool(left >= 0), bool(right >= 0)
        if isinstance(at, SemanticAction):
            lateral = [KEEP] + [LEFT] * has_left + [RIGHT] * has_right
            return sorted(action_index(lat, lon) for lat in lateral for lon in range(3))
        if isinstance(at, MetaAction):
            speeds = at.target_speeds
            current = at.current_target_speed()
            idx = at.speed_index(float(current))
            labels = {"IDLE", *["LANE_LEFT"] * has_left, *["LANE_RIGHT"] * has_right,
                      *["FASTER"] * (idx < len(speeds) - 1), *["SLOWER"] * (idx > 0)}
            return sorted(i for i, label in at.actions.items() if label in labels)
        raise NotImplementedError(f"get_available_actions() is defined for the discrete meta "
                                  f"action spaces (semantic, meta, DiscreteMetaAction), not for "
                                  f"{at.name!r}")

    def simplify(self) -> EpsilonEnv:
        """A copy of the env (``copy.deepcopy``, without viewer) in which the vehicles farther
        than ``PERCEPTION_DISTANCE`` [m] from the ego are deactivated (``traffic.active``
        False: neither simulated nor perceived), as highway-env's ``simplify`` removes them
        from the road (rl-agents' tree search plans on such copies)."""
        env = copy.deepcopy(self)
        tr = env.traffic
        far = np.hypot(tr.x - tr.x[0], tr.y - tr.y[0]) >= self.PERCEPTION_DISTANCE
        far[0] = False
        tr.active[far] = False
        env.world.refresh_frame()
        env._scene_cache = None
        return env

    def to_finite_mdp(self):
        """Not available: highway-env's finite MDP is built by predicting ``road.vehicles``
        with highway-env's own kinematics on its lane/speed grid of an ``MDPVehicle`` ego,
        which are not this env's dynamics (``epsilon_gym.traffic.sim``)."""
        raise NotImplementedError(
            "to_finite_mdp() is not available in epsilon_gym: highway-env's finite MDP needs an "
            "MDPVehicle ego and highway-env's own vehicle dynamics, while this env's traffic is "
            "simulated by epsilon_gym.traffic.sim; plan on copy.deepcopy(env) or env.simplify() "
            "and step the copy instead")

    # ---- rendering ------------------------------------------------------------------------
    def render(self):
        if self.viewer is None:
            ensure_xdg_runtime_dir()
        return super().render()
