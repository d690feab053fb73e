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

from ..traffic import sim
from ..traffic.ego_control import action_index
from ..traffic.neighbours import lane_frame
from ..traffic.road import RoadGeometry
from ..traffic.scene import EgoState, OracleState, Scene
from ..traffic.state import KEEP, LEFT, RIGHT
from .actions import MetaAction, SemanticAction, make_action_type
from .config import default_config, validate
from .info_keys import INFO_KEYS
from .mirrors import TrafficRoad
from .observations import make_observation_type
from .safety import ego_at_fault, leader_gap, time_to_collision


def ensure_xdg_runtime_dir() -> None:
    """Give SDL a private runtime directory (a fresh 0700 temporary directory, removed at
    exit) when ``XDG_RUNTIME_DIR`` is unset, so that a headless render prints no
    "XDG_RUNTIME_DIR is invalid or not set" error. Must run before pygame initialises."""
    if os.environ.get("XDG_RUNTIME_DIR"):
        return
    path = tempfile.mkdtemp(prefix="epsilon_gym-xdg-")
    os.environ["XDG_RUNTIME_DIR"] = path
    atexit.register(shutil.rmtree, path, ignore_errors=True)


class EpsilonEnv(AbstractEnv):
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
        """Return the lane geometry and the highway-env ``Road`` used for rendering."""
        raise NotImplementedError

    def _spawn(self) -> None:
        """Fill ``self.traffic`` (ego = vehicle 0), ``self.styles`` and ``self.intentions``."""
        raise NotImplementedError

    def _scenario_tick(self, dt: float) -> None:
        """Scenario behaviour run before every simulation tick (cut-ins, braking waves)."""

    def _reset(self) -> None:
        self.geometry, road = self._build_road()
        self.road = TrafficRoad(self, road)
        widths = self.geometry.widths
        ys = np.array([ln.points[0, 1] for ln in self.geometry.lanes[: self.main_lanes_count]])
        self.road_width = float(ys.max() - ys.min() + widths[0])
        self.road_center_y = float(0.5 * (ys.max() + ys.min()))
        seeds = self.np_random.integers(0, 2**63 - 1, size=3)
        self._perception_rng = np.random.default_rng(int(seeds[0]))
        self._event_rng = np.random.default_rng(int(seeds[1]))
        self.events: list[dict] = []
        self._spawn()
        n = self.traffic.n
        if not hasattr(self, "intentions") or len(self.intentions) != n:
            self.intentions = np.full(n, KEEP, dtype=np.int64)
        self._frame = lane_frame(self.geometry, self.traffic)
        self.traffic.lane = self._frame.nearest.copy()
        self._progress = 0.0
        self._scene_cache = None
        self._step_stats = self._empty_stats()
        self._crashed_at_fault = False
        self._episode_over = False
        self.vehicle = self.road.mirror(0)

    def _empty_stats(self) -> dict:
        return {"jerks": [0.0], "lat_acc": [0.0], "ttc": np.inf, "collision": False,
                "at_fault": False, "lane_change": False, "step_progress": 0.0}

    @property
    def main_lanes_count(self) -> int:
        return int(self.config["lanes_count"])

    @property
    def ego_lane(self) -> int:
        return int(self._frame.nearest[0])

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
        tr = self.traffic
        if action is not None:
            self.action_type.act(action)
        stats = self._empty_stats()
        lane_before = self.ego_lane
        x_before = float(tr.x[0])
        frame = self._frame
        for k in range(frames):
            self.action_type.tick()
            self._scenario_tick(dt)
            a_prev, h_prev = float(tr.accel[0]), float(tr.heading[0])
            gap, v_lead = leader_gap(tr, frame)
            stats["ttc"] = min(stats["ttc"], time_to_collision(gap, float(tr.speed[0]), v_lead))
            was_crashed = bool(tr.crashed[0])
            res = sim.step(self.geometry, tr, dt, frame)
            frame = lane_frame(self.geometry, tr)
            if k > 0 or self.steps > 0:
                stats["jerks"].append((float(tr.accel[0]) - a_prev) / dt)
            stats["lat_acc"].append(float(tr.speed[0]) * (float(tr.heading[0]) - h_prev) / dt)
            hit = int(res.ego_hit[()] if np.ndim(res.ego_hit) == 0 else res.ego_hit)
            if hit >= 0 and not was_crashed:
                stats["collision"] = True
                stats["at_fault"] = ego_at_fault(tr, frame, hit)
                self._crashed_at_fault = stats["at_fault"]
                self.events.append({"type": "collision", "time": self.time, "other": hit,
                                    "at_fault": stats["at_fault"]})
            self.steps += 1
            self._frame = frame
            if k < frames - 1 and self.viewer is not None and self.enable_auto_render:
                self._automatic_rendering()
        self.enable_auto_render = False
        stats["lane_change"] = self.ego_lane != lane_before
        stats["step_progress"] = float(tr.x[0]) - x_before
        self._progress += stats["step_progress"]
        self._step_stats = stats
        self._scene_cache = None

    # ---- reward / termination / info ------------------------------------------------------
    @property
    def offroad(self) -> bool:
        lane = self.ego_lane
        on = bool(self._frame.on[0, lane])
        return not on or abs(float(self._frame.d[0, lane])) > 0.5 * self.geometry.lanes[lane].width

    def _rewards(self, action) -> dict[str, float]:
        tr = self.traffic
        lo, hi = self.config["reward_speed_range"]
        v_fwd = float(tr.speed[0] * np.cos(tr.heading[0]))
        lanes = self.main_lanes_count
        return {
            "collision_reward": float(tr.crashed[0]),
            "high_speed_reward": float(np.clip((v_fwd - lo) / (hi - lo), 0.0, 1.0)),
            "lane_change_reward": float(self._step_stats["lane_change"]),
            "right_lane_reward": float(min(self.ego_lane, lanes - 1) / max(lanes - 1, 1)),
            "offroad_reward": float(self.offroad),
        }

    def _reward(self, action) -> float:
        terms = self._rewards(action)
        weights = {k: float(self.config[k]) for k in terms}
        r = sum(weights[k] * v for k, v in terms.items())
        if self.config["normalize_reward"]:
            lo = sum(w for w in weights.values() if w < 0)
            hi = sum(w for w in weights.values() if w > 0)
            if hi > lo:
                r = (r - lo) / (hi - lo)
        return float(r)

    def _is_terminated(self) -> bool:
        return bool(self.traffic.crashed[0]) or (self.config["offroad_terminal"] and self.offroad)

    def _is_truncated(self) -> bool:
        return self.time >= self.config["duration"] - 1e-9

    def _info(self, obs, action=None) -> dict:
        tr = self.traffic
        st = self._step_stats
        gap, _ = leader_gap(tr, self._frame)
        v = float(tr.speed[0])
        jerks = np.abs(np.asarray(st["jerks"]))
        info = {
            "time": float(self.time),
            "speed": v,
            "speed_limit": float(self.geometry.lanes[self.ego_lane].speed_limit),
            "crashed": bool(tr.crashed[0]),
            "collision": bool(st["collision"]),
            "at_fault": bool(st["at_fault"]),
            "offroad": bool(self.offroad),
            "lane": self.ego_lane,
            "lane_change": bool(st["lane_change"]),
            "acceleration": float(tr.accel[0]),
            "jerk": float(jerks.mean()),
            "max_abs_jerk": float(jerks.max()),
            "lateral_acceleration": float(np.max(np.abs(st["lat_acc"]))),
            "min_ttc": float(st["ttc"]),
            "time_headway": float(gap / v) if np.isfinite(gap) and v > 0.1 else float("inf"),
            "progress": float(self._progress),
            "step_progress": float(st["step_progress"]),
            "action": action,
            "rewards": self._rewards(action),
        }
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
            dt=1.0 / self.config["simulation_frequency"],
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
        lane exists, FASTER / SLOWER unless the target speed is the highest / lowest of
        ``target_speeds``. ``semantic``: the lateral LEFT / RIGHT actions (all three
        longitudinal ones) when that neighbour lane exists, KEEP always.
        ``NotImplementedError`` for the other action types."""
        at = self.action_type
        lane = self.ego_lane
        has_left = bool(self.geometry.left_ids[lane] >= 0)
        has_right = bool(self.geometry.right_ids[lane] >= 0)
        if isinstance(at, SemanticAction):
            lateral = [KEEP] + [LEFT] * has_left + [RIGHT] * has_right
            return sorted(action_index(lat, lon) for lat in lateral for lon in range(3))
        if isinstance(at, MetaAction):
            speeds = at.target_speeds
            current = at.target_speed if at.target_speed is not None else self.traffic.speed[0]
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
        tr.active = np.asarray(tr.active) & ~far
        env._frame = lane_frame(env.geometry, tr)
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
