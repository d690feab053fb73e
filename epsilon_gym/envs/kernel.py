"""The policy-step kernel shared by the single env (batch shape ()) and the vector env ((B,)).

One call advances every world of a ``World`` by one policy step (the action's ticks, the
scenario's behaviour, traffic.sim, collisions) and returns what the reward, termination and
info need, as arrays of the batch shape. Reward terms: docs/design/envs.md; batching:
docs/design/vector.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..traffic import sim
from ..traffic.scene import Route
from .safety import ego_at_fault, leader_gap, time_to_collision
from .world import World

ROUTE_LANE_TOLERANCE = 0.5  # [m] how far the ego's body may still reach out of its goal lane
ROUTE_PROGRESS_UNIT = 100.0  # [m] route_progress_reward is 1 per this much progress to the goal


@dataclass(frozen=True)
class StepStats:
    """What one policy step measured, per world (shape ``batch``): mean and max |longitudinal
    jerk| [m/s^3] and max |lateral acceleration| [m/s^2] over its ticks, the min
    time-to-collision [s] to the ego-lane leader, whether a collision happened (and was the
    ego's fault), whether the ego's lane changed, and the distance travelled [m]."""

    jerk: np.ndarray
    max_abs_jerk: np.ndarray
    lateral_acceleration: np.ndarray
    min_ttc: np.ndarray
    collision: np.ndarray
    at_fault: np.ndarray
    lane_change: np.ndarray
    step_progress: np.ndarray

    @classmethod
    def empty(cls, shape: tuple[int, ...]) -> StepStats:
        """The stats of no step (at reset)."""
        zero, no = np.zeros(shape), np.zeros(shape, dtype=bool)
        return cls(zero, zero, zero, np.full(shape, np.inf), no, no, no, zero)


@dataclass(frozen=True)
class RouteStatus:
    """Per world: the route is completed (the ego is in a goal lane past its start), failed
    (the ego passed its end elsewhere, or the episode ended without completing it), the
    distance [m] left to the point it must be reached by (inf: no route) and the ``progress``
    [m] the last step made on that distance (all of what was left when it completed)."""

    completed: np.ndarray
    failed: np.ndarray
    distance_to_goal: np.ndarray
    progress: np.ndarray

    @classmethod
    def none(cls, shape: tuple[int, ...]) -> RouteStatus:
        no = np.zeros(shape, dtype=bool)
        return cls(no, no, np.full(shape, np.inf), np.zeros(shape))


def advance(world: World, frames: int, dt: float, action_tick: Callable[[], None],
            scenario_tick: Callable[[World, float], None],
            after_tick: Callable[[int], None] | None = None) -> StepStats:
    """Advance every world by ``frames`` ticks of ``dt`` [s], in place. Per tick: the action
    type's ``tick``, the scenario's ``scenario_tick``, one ``traffic.sim.step``, the lane
    frame, collision bookkeeping; ``after_tick(k)`` (rendering) after tick k."""
    tr, geometry = world.traffic, world.geometry
    shape = world.batch_shape
    lane_before = world.ego_lane.copy()
    x_before = tr.x[..., 0].copy()
    jerk_sum, jerk_max, lat_max = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    jerk_count = np.ones(shape)  # the step's jerk list starts with one 0
    ttc = np.full(shape, np.inf)
    collision, at_fault = np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool)
    for k in range(frames):
        action_tick()
        scenario_tick(world, dt)
        a_prev, h_prev = tr.accel[..., 0].copy(), tr.heading[..., 0].copy()
        gap, v_lead = leader_gap(tr, world.frame)
        ttc = np.minimum(ttc, time_to_collision(gap, tr.speed[..., 0], v_lead))
        was_crashed = tr.crashed[..., 0].copy()
        hit = sim.step(geometry, tr, dt, world.frame).ego_hit
        world.refresh_frame()
        counted = world.ticks > 0  # no jerk across the episode's first tick
        jerk = np.abs((tr.accel[..., 0] - a_prev) / dt)
        jerk_sum = np.where(counted, jerk_sum + jerk, jerk_sum)
        jerk_count = jerk_count + counted
        jerk_max = np.where(counted, np.maximum(jerk_max, jerk), jerk_max)
        lat = np.abs(tr.speed[..., 0] * (tr.heading[..., 0] - h_prev) / dt)
        lat_max = np.maximum(lat_max, lat)
        new_hit = (hit >= 0) & ~was_crashed
        if np.any(new_hit):
            fault = ego_at_fault(tr, world.frame, hit)
            collision = collision | new_hit
            at_fault = np.where(new_hit, fault, at_fault)
            if world.log is not None:
                world.log.append({"type": "collision", "time": float(world.time),
                                  "other": int(hit), "at_fault": bool(fault)})
        world.ticks = world.ticks + 1
        if after_tick is not None:
            after_tick(k)
    step_progress = tr.x[..., 0] - x_before
    world.progress = world.progress + step_progress
    return StepStats(jerk=jerk_sum / jerk_count, max_abs_jerk=jerk_max,
                     lateral_acceleration=lat_max, min_ttc=ttc, collision=collision,
                     at_fault=at_fault, lane_change=world.ego_lane != lane_before,
                     step_progress=step_progress)


def route_status(world: World, route: Route | None, truncated: np.ndarray,
                 step_progress: np.ndarray | float = 0.0) -> RouteStatus:
    """Where each world's ego stands on ``route`` after a step (``truncated``: the step ended
    the episode by time; an uncompleted route then counts as failed) that moved the ego
    ``step_progress`` [m] along x (``StepStats.step_progress``; 0 at reset)."""
    if route is None:
        return RouteStatus.none(world.batch_shape)
    tr, frame, geometry = world.traffic, world.frame, world.geometry
    lane = world.ego_lane
    x = tr.x[..., 0]
    d = np.take_along_axis(frame.d[..., 0, :], lane[..., None], axis=-1)[..., 0]
    inside = (np.abs(d) <= 0.5 * (geometry.widths[lane] - tr.width[..., 0])
              + ROUTE_LANE_TOLERANCE)
    # past the end a goal lane counts even mid lane change (between two goal lanes)
    in_goal = np.isin(lane, route.goal_lanes) & (inside | (x > route.end_x))
    completed = in_goal & (x >= route.start_x)
    failed = ~completed & ((x > route.end_x) | truncated)
    distance = np.where(completed, 0.0, np.maximum(route.end_x - x, 0.0))
    before = np.maximum(route.end_x - (x - step_progress), 0.0)
    return RouteStatus(completed, failed, distance, before - distance)


def offroad(world: World) -> np.ndarray:
    """The ego's centre is outside its nearest lane (or off every lane), shape ``batch``."""
    lane = world.ego_lane[..., None]
    frame = world.frame
    on = np.take_along_axis(frame.on[..., 0, :], lane, axis=-1)[..., 0]
    d = np.take_along_axis(frame.d[..., 0, :], lane, axis=-1)[..., 0]
    return ~on | (np.abs(d) > 0.5 * world.geometry.widths[world.ego_lane])


def reward_terms(world: World, stats: StepStats, route: RouteStatus, config: dict,
                 main_lanes: int) -> dict[str, np.ndarray]:
    """The unweighted reward terms, named by their config weight keys, shape ``batch``."""
    tr = world.traffic
    lo, hi = config["reward_speed_range"]
    v_fwd = tr.speed[..., 0] * np.cos(tr.heading[..., 0])
    lane = world.ego_lane
    return {
        "collision_reward": tr.crashed[..., 0].astype(float),
        "high_speed_reward": np.clip((v_fwd - lo) / (hi - lo), 0.0, 1.0),
        "lane_change_reward": stats.lane_change.astype(float),
        "right_lane_reward": np.minimum(lane, main_lanes - 1) / max(main_lanes - 1, 1),
        "offroad_reward": offroad(world).astype(float),
        "route_reward": route.completed.astype(float),
        "route_failure_reward": route.failed.astype(float),
        "route_progress_reward": route.progress / ROUTE_PROGRESS_UNIT,
    }


def reward(terms: dict[str, np.ndarray], config: dict) -> np.ndarray:
    """The weighted sum of ``terms``, mapped onto [0, 1] with ``normalize_reward``."""
    weights = {k: float(config[k]) for k in terms}
    r = sum(weights[k] * v for k, v in terms.items())
    if config["normalize_reward"]:
        lo = sum(w for w in weights.values() if w < 0)
        hi = sum(w for w in weights.values() if w > 0)
        if hi > lo:
            r = (r - lo) / (hi - lo)
    return np.asarray(r, dtype=float)


def terminated(world: World, route: RouteStatus, config: dict) -> np.ndarray:
    """Crashed, off the road (with ``offroad_terminal``), the route completed, or the route
    failed before the time limit (a failure at the time limit is a truncation), shape
    ``batch``."""
    done = world.traffic.crashed[..., 0] | route.completed
    done = done | (route.failed & ~truncated(world, config))
    if config["offroad_terminal"]:
        done = done | offroad(world)
    return done


def truncated(world: World, config: dict) -> np.ndarray:
    """The episode reached its ``duration``, shape ``batch``."""
    return world.time >= config["duration"] - 1e-9


def infos(world: World, stats: StepStats, route: RouteStatus, config: dict,
          main_lanes: int) -> dict[str, np.ndarray]:
    """Every ``INFO_KEYS`` entry except ``action`` and ``rewards``, shape ``batch``."""
    tr = world.traffic
    gap, _ = leader_gap(tr, world.frame)
    v = tr.speed[..., 0]
    lane = world.ego_lane
    with np.errstate(divide="ignore", invalid="ignore"):
        headway = np.where(np.isfinite(gap) & (v > 0.1), gap / v, np.inf)
    return {
        "time": np.asarray(world.time, dtype=float),
        "speed": v,
        "speed_limit": world.geometry.speed_limits[lane],
        "crashed": tr.crashed[..., 0],
        "collision": stats.collision,
        "at_fault": stats.at_fault,
        "offroad": offroad(world),
        "lane": lane,
        "lane_change": stats.lane_change,
        "acceleration": tr.accel[..., 0],
        "jerk": stats.jerk,
        "max_abs_jerk": stats.max_abs_jerk,
        "lateral_acceleration": stats.lateral_acceleration,
        "min_ttc": stats.min_ttc,
        "time_headway": headway,
        "progress": np.asarray(world.progress, dtype=float),
        "step_progress": stats.step_progress,
        "route_completed": route.completed,
        "route_failed": route.failed,
        "distance_to_goal": route.distance_to_goal,
    }
