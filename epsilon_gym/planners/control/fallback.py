"""Fallback trajectories when the motion planner fails: keep, stop comfortably, or brake hard.

Order (issue 4): the previous trajectory if it has not expired and is collision-free against
the current scene (other vehicles predicted at constant velocity over ``check_horizon``);
else a comfortable stop along the current lane (``comfort_decel``), if it hits no vehicle
ahead of the ego; else maximum braking (``max_decel``, the continuous action's limit).
Vehicles behind are ignored for the two stops: braking cannot avoid them.
Every trajectory is world frame, t relative to ``meta["t0"]`` = the scene time it was made at.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.collision import boxes_overlap
from ...traffic.frenet import lane_curvature, to_cartesian, to_frenet
from ...traffic.scene import Scene, Trajectory


@dataclass(frozen=True)
class FallbackConfig:
    """Decelerations [m/s^2], the least remaining duration [s] of a reusable previous
    trajectory, the collision-check horizon [s] and step [s], the safety margin [m]."""

    comfort_decel: float = 3.0
    max_decel: float = 5.0
    min_remaining: float = 1.0
    check_horizon: float = 3.0
    check_dt: float = 0.1
    margin: float = 0.3
    sample_dt: float = 0.1


def _ego_poses(traj: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h = np.unwrap(np.asarray(traj.heading, float))
    return np.interp(t, traj.t, traj.x), np.interp(t, traj.t, traj.y), np.interp(t, traj.t, h)


def collides(scene: Scene, traj: Trajectory, tau: float, horizon: float, margin: float,
             ahead_only: bool = False, dt: float = 0.1) -> bool:
    """Whether ``traj`` (from its time ``tau`` [s] for ``horizon`` [s]) overlaps any perceived
    vehicle predicted at constant velocity (positions inflated by ``margin`` [m] plus twice
    the position noise std). ``ahead_only``: only vehicles ahead of the ego along its heading."""
    if scene.n == 0:
        return False
    rel = np.arange(0.0, horizon + 1e-9, dt)
    ex, ey, eh = _ego_poses(traj, np.minimum(tau + rel, traj.t[-1]))
    cols = np.ones(scene.n, dtype=bool)
    if ahead_only:
        e = scene.ego
        cols = (scene.x - e.x) * np.cos(e.heading) + (scene.y - e.y) * np.sin(e.heading) > 0.0
        if not np.any(cols):
            return False
    v, h = scene.speed[cols], scene.heading[cols]
    ax = scene.x[cols] + v * np.cos(h) * rel[:, None]
    ay = scene.y[cols] + v * np.sin(h) * rel[:, None]
    m = margin + 2.0 * scene.position_std
    hit = boxes_overlap(ex[:, None], ey[:, None], eh[:, None], scene.ego.length, scene.ego.width,
                        ax, ay, h[None], scene.length[cols][None], scene.width[cols][None], margin=m)
    return bool(hit.any())


def stop_trajectory(scene: Scene, decel: float, sample_dt: float = 0.1, kind: str = "stop") -> Trajectory:
    """Constant deceleration [m/s^2] to standstill along the ego's current lane, keeping its
    lateral offset, heading along the lane."""
    ego = scene.ego
    lane = scene.road.lanes[ego.lane]
    s0, d0 = (float(a) for a in to_frenet(lane, ego.x, ego.y))
    v0 = max(ego.speed, 0.0)
    t_stop = v0 / decel
    t = np.arange(0.0, max(t_stop, 1.0) + 0.5 + 1e-9, sample_dt)
    tm = np.minimum(t, t_stop)
    s = s0 + v0 * tm - 0.5 * decel * tm * tm
    x, y, heading = to_cartesian(lane, s, np.full_like(s, d0))
    speed = np.maximum(v0 - decel * t, 0.0)
    accel = np.where(t < t_stop, -decel, 0.0)
    curv = np.where(speed > 0.0, lane_curvature(lane, s), 0.0)
    return Trajectory(t=t, x=x, y=y, heading=heading, speed=speed, accel=accel, curvature=curv,
                      meta={"planner": "fallback", "kind": kind, "t0": scene.time})


def fallback_trajectory(scene: Scene, previous: Trajectory | None, now: float,
                        config: FallbackConfig | None = None) -> tuple[Trajectory, str]:
    """(trajectory, kind) with kind in {"previous", "comfort_stop", "max_brake"}; ``now`` [s]
    is the scene time, ``previous.meta["t0"]`` the time that trajectory started."""
    cfg = config or FallbackConfig()
    if previous is not None and len(previous.t) >= 2:
        tau = now - float(previous.meta.get("t0", now))
        remaining = float(previous.t[-1]) - tau
        if tau >= 0.0 and remaining >= cfg.min_remaining and not collides(
                scene, previous, tau, min(cfg.check_horizon, remaining), cfg.margin, dt=cfg.check_dt):
            return previous, "previous"
    stop = stop_trajectory(scene, cfg.comfort_decel, cfg.sample_dt, "comfort_stop")
    if not collides(scene, stop, 0.0, min(cfg.check_horizon, float(stop.t[-1])), cfg.margin,
                    ahead_only=True, dt=cfg.check_dt):
        return stop, "comfort_stop"
    return stop_trajectory(scene, cfg.max_decel, cfg.sample_dt, "max_brake"), "max_brake"
