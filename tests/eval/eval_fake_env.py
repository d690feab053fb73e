"""A tiny scripted env returning ``INFO_KEYS`` (and the route keys) and a seeded random agent,
for fast tests.

Importing this module registers the env ``eval_test/FakeDriving-v0`` and the agent ``eval-fake``.
Dynamics: 1-D, speed changes by ``(action - 1) * accel * dt`` per step. Seeds with
``seed % collide_mod == 0`` collide at step ``collide_step`` (at fault when the seed is even).
The environment variable ``EVAL_FAKE_STEP_SLEEP`` [s] slows each step (to kill a run mid-way).
Config ``die_seed``: in a worker process, that seed SIGKILLs its worker at step 2 (only once if
``die_mark``, a file path, is set: the file is created first); ``pid_dir``: each step leaves a
file named after its process id there. Config ``route``: ``[goal_lane, start, end]`` [m of
progress] (None: no route): the ego (lane 1, lane 2 from step 2) completes it in the goal lane
at progress >= start, fails it past end; either terminates the episode.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from epsilon_gym.agents import register_agent
from epsilon_gym.envs.info_keys import INFO_KEYS

ENV_ID = "eval_test/FakeDriving-v0"
AGENT = "eval-fake"
DEFAULTS = {"duration": 8, "dt": 0.5, "speed_limit": 30.0, "accel": 2.0,
            "collide_mod": 4, "collide_step": 3, "route": None}
ROUTE_KEYS = ("route_completed", "route_failed", "distance_to_goal")


class FakeDrivingEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(self, config: dict | None = None, render_mode: str | None = None):
        self.config = {**DEFAULTS, **(config or {})}
        self.render_mode = render_mode
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.action_space = spaces.Discrete(3)

    def _info(self, collision=False, lane_change=False, action=None) -> dict:
        info = {
            "time": self.t * self.config["dt"], "speed": self.speed,
            "speed_limit": self.config["speed_limit"], "crashed": self.crashed,
            "collision": collision, "at_fault": collision and self.seed_ % 2 == 0,
            "offroad": False, "lane": self.lane, "lane_change": lane_change,
            "acceleration": self.acc, "jerk": abs(self.jerk), "max_abs_jerk": abs(self.jerk),
            "lateral_acceleration": 0.5 if lane_change else 0.0,
            "min_ttc": 0.0 if collision else float("inf"),
            "time_headway": 2.0, "progress": self.progress, "step_progress": self.step_progress,
            "action": action, "rewards": {"speed": self.speed / 30.0},
            **self._route_info(),
        }
        assert set(INFO_KEYS) <= set(info)
        return {**{k: info[k] for k in INFO_KEYS}, **info}

    def _route_info(self) -> dict:
        route = self.config["route"]
        if route is None:
            return {"route_completed": False, "route_failed": False,
                    "distance_to_goal": float("inf")}
        lane, start, end = route
        done = self.lane == lane and self.progress >= start
        return {"route_completed": done, "route_failed": not done and self.progress > end,
                "distance_to_goal": max(end - self.progress, 0.0)}

    def _obs(self):
        return np.array([self.speed, float(self.lane)])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.seed_ = int(seed or 0)
        self.t, self.lane, self.crashed = 0, 1, False
        self.speed = 20.0 + float(self.np_random.uniform(0, 5))
        self.acc = self.jerk = self.progress = self.step_progress = 0.0
        return self._obs(), self._info()

    def _die_or_mark(self) -> None:
        c = self.config
        if c.get("pid_dir"):
            (Path(c["pid_dir"]) / str(os.getpid())).touch()
        if c.get("die_seed") != self.seed_ or self.t != 2 or mp.parent_process() is None:
            return
        mark = c.get("die_mark")
        if mark and Path(mark).exists():
            return
        if mark:
            Path(mark).touch()
        os.kill(os.getpid(), signal.SIGKILL)

    def step(self, action):
        time.sleep(float(os.environ.get("EVAL_FAKE_STEP_SLEEP", 0)))
        self._die_or_mark()
        c, dt = self.config, self.config["dt"]
        acc = (int(action) - 1) * c["accel"]
        self.jerk, self.acc = (acc - self.acc) / dt, acc
        self.speed = max(0.0, self.speed + acc * dt)
        self.step_progress = self.speed * dt
        self.progress += self.step_progress
        self.t += 1
        lane_change = self.t == 2
        self.lane += int(lane_change)
        collision = self.seed_ % c["collide_mod"] == 0 and self.t == c["collide_step"]
        self.crashed = self.crashed or collision
        route = self._route_info()
        terminated = self.crashed or route["route_completed"] or route["route_failed"]
        truncated = not terminated and self.t >= c["duration"]
        return (self._obs(), self.speed / 30.0, terminated, truncated,
                self._info(collision, lane_change, action))

    def render(self):
        frame = np.zeros((31, 47, 3), np.uint8)
        frame[:, : int(self.t * 47 / self.config["duration"])] = 200
        return frame


class FakeAgent:
    """Seeded random actions; a red corner as overlay."""

    def reset(self, env, seed=None):
        self.rng = np.random.default_rng(seed)

    def act(self, observation, info):
        return int(self.rng.integers(0, 3))

    def render_overlay(self, frame, env):
        frame[:4, :4] = (255, 0, 0)
        return frame


class BrokenAgent(FakeAgent):
    """Fails at the second step of seed 5."""

    def act(self, observation, info):
        if self.seed == 5 and info["time"] > 0:
            raise ZeroDivisionError("broken agent")
        return 1

    def reset(self, env, seed=None):
        self.seed = seed


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=FakeDrivingEnv)
register_agent(AGENT, FakeAgent)
register_agent(AGENT + "-broken", BrokenAgent)
