"""Route completion and failure as the kernel scores them (envs/kernel.py::route_status)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import epsilon_gym  # noqa: F401
from epsilon_gym.envs import kernel
from epsilon_gym.traffic.frenet import to_cartesian


def _place(env, lane: int, x: float, d: float = 0.0):
    """Put the ego on ``lane`` at world x [m], offset d [m] (left-positive)."""
    ln = env.geometry.lanes[lane]
    s = float(np.interp(x, ln.points[:, 0], ln.s_cum))
    ex, ey, eh = to_cartesian(ln, s, d)
    tr = env.traffic
    tr.x[0], tr.y[0], tr.heading[0] = float(ex), float(ey), float(eh)
    env.world.refresh_frame()
    return kernel.route_status(env.world, env.route(), np.array(False))


def test_exit_route_completes_in_the_exit_lane_and_fails_past_the_gore():
    env = gym.make("epsilon_gym/Exit-v0").unwrapped
    env.reset(seed=0)
    inside = _place(env, 4, env.exit_start_x + 10.0)
    assert inside.completed and not inside.failed and inside.distance_to_goal == 0.0
    straddling = _place(env, 4, env.exit_start_x + 10.0, d=2.2)  # body half in lane 3
    assert not straddling.completed and not straddling.failed
    before = _place(env, 3, env.exit_start_x - 50.0)
    assert not before.completed and before.distance_to_goal == env.gore_x - (
        env.exit_start_x - 50.0)
    missed = _place(env, 3, env.gore_x + 1.0)
    assert missed.failed and not missed.completed


def test_lane_drop_counts_a_goal_lane_past_the_closure_even_mid_change():
    env = gym.make("epsilon_gym/LaneDrop-v0").unwrapped
    env.reset(seed=0)
    status = _place(env, 1, env.closure_x + 1.0, d=1.9)  # between open lanes 0 and 1
    assert status.completed and not status.failed


def test_timeout_before_the_goal_is_a_route_failure_and_no_route_reports_inf():
    env = gym.make("epsilon_gym/Exit-v0").unwrapped
    env.reset(seed=0)
    _place(env, 1, env.exit_start_x - 300.0)
    status = kernel.route_status(env.world, env.route(), np.array(True))
    assert status.failed and not status.completed
    highway = gym.make("epsilon_gym/Highway-v0").unwrapped
    _, info = highway.reset(seed=0)
    assert not info["route_completed"] and not info["route_failed"]
    assert info["distance_to_goal"] == float("inf")


def test_progress_reward_pays_the_distance_to_the_goal_and_nothing_for_waiting():
    """A step's route progress is the distance it gained on the route's end; completing pays
    all that was left, so every episode that reaches the goal earns the same progress reward
    however fast, and one that stands still earns none (the route scenarios' reward is not
    normalised: survival alone is worth 0)."""
    env = gym.make("epsilon_gym/Exit-v0").unwrapped
    env.reset(seed=0)
    x0 = env.exit_start_x - 300.0
    _place(env, 3, x0)
    moved = _place(env, 3, x0 + 20.0)
    again = kernel.route_status(env.world, env.route(), np.array(False), 20.0)
    assert moved.progress == 0.0 and again.progress == np.float64(20.0)
    _place(env, 4, env.exit_start_x + 10.0)
    done = kernel.route_status(env.world, env.route(), np.array(False), 30.0)
    assert done.completed and done.progress == env.gore_x - (env.exit_start_x + 10.0 - 30.0)
    terms = kernel.reward_terms(env.world, env._stats, done, env.config, env.main_lanes_count)
    assert terms["route_progress_reward"] == done.progress / kernel.ROUTE_PROGRESS_UNIT
    assert not env.config["normalize_reward"] and env.config["high_speed_reward"] == 0.0
    _place(env, 3, x0)
    still = kernel.route_status(env.world, env.route(), np.array(False), 0.0)
    idle = kernel.reward_terms(env.world, kernel.StepStats.empty(()), still, env.config,
                               env.main_lanes_count)
    assert kernel.reward(idle, env.config) == 0.0  # no crash, no progress: no reward
    highway = gym.make("epsilon_gym/Highway-v0").unwrapped
    _, info = highway.reset(seed=0)
    assert info["rewards"]["route_progress_reward"] == 0.0  # no route: no term
