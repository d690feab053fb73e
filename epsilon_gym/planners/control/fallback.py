"""Fallback trajectories when the motion planner fails: keep the previous one, stop comfortably,
follow the behaviour decision's own rollout, or brake hard (``fallback_trajectory``).

World frame; a trajectory's ``t`` is relative to ``meta.t0``, the scene time it was made at.
The order and the validity rules: docs/design/epsilon.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.collision import boxes_overlap
from ...traffic.frenet import lane_curvature, to_cartesian, to_frenet
from ...traffic.scene import Scene, Trajectory, TrajectoryMeta
from ..decision import Decision
from ..ssc.grid import interp_rows


@dataclass(frozen=True)
class FallbackConfig:
    """Decelerations [m/s^2], the least remaining duration [s] of a reusable previous
    trajectory, the collision-check horizon [s] and step [s], the safety margin [m], the
    speed excess over the decision's ego rollout [m/s] that invalidates the previous plan."""

    comfort_decel: float = 3.0
    max_decel: float = 5.0
    min_remaining: float = 1.0
    check_horizon: float = 3.0
    check_dt: float = 0.1
    margin: float = 0.3
    speed_tolerance: float = 1.5
    sample_dt: float = 0.1


def predictions(scene: Scene, rel: np.ndarray, decision: Decision | None = None) -> list[tuple]:
    """Other vehicles' (x, y, heading, length, width) at relative times rel (T,), arrays (T, M):
    constant velocity from the scene, plus the decision's rollout when given."""
    out = []
    if scene.n:
        h = scene.heading
        out.append((scene.x + scene.speed * np.cos(h) * rel[:, None],
                    scene.y + scene.speed * np.sin(h) * rel[:, None],
                    np.broadcast_to(h, (len(rel), scene.n)), scene.length, scene.width))
    ag = decision.agents if decision is not None else None
    if ag is not None and ag.m:
        t = decision.times_from(scene.time)
        m = ag.m
        xs = np.asarray(ag.x, float).reshape(len(t), m)
        ys = np.asarray(ag.y, float).reshape(len(t), m)
        hs = np.unwrap(np.asarray(ag.heading, float).reshape(len(t), m), axis=0)
        length = np.broadcast_to(np.asarray(ag.length, float), (m,))
        width = np.broadcast_to(np.asarray(ag.width, float), (m,))
        out.append((interp_rows(t, xs, rel), interp_rows(t, ys, rel), interp_rows(t, hs, rel),
                    length, width))
    return out


def _ego_poses(traj: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h = np.unwrap(np.asarray(traj.heading, float))
    return np.interp(t, traj.t, traj.x), np.interp(t, traj.t, traj.y), np.interp(t, traj.t, h)


def collides(scene: Scene, traj: Trajectory, tau: float, horizon: float, margin: float,
             ahead_only: bool = False, dt: float = 0.1, decision: Decision | None = None) -> bool:
    """Whether ``traj`` (from its time ``tau`` [s], for ``horizon`` [s]) overlaps a predicted
    vehicle (``predictions``), boxes inflated by ``margin`` [m] plus twice the position noise
    std. ``ahead_only``: only vehicles ahead of the ego along its heading now."""
    rel = np.arange(0.0, horizon + 1e-9, dt)
    ex, ey, eh = _ego_poses(traj, np.minimum(tau + rel, traj.t[-1]))
    e = scene.ego
    m = margin + 2.0 * scene.position_std
    for ax, ay, ah, length, width in predictions(scene, rel, decision):
        cols = np.ones(ax.shape[1], dtype=bool)
        if ahead_only:
            cols = (ax[0] - e.x) * np.cos(e.heading) + (ay[0] - e.y) * np.sin(e.heading) > 0.0
        if not np.any(cols):
            continue
        hit = boxes_overlap(ex[:, None], ey[:, None], eh[:, None], e.length, e.width,
                            ax[:, cols], ay[:, cols], ah[:, cols], length[cols][None],
                            width[cols][None], margin=m)
        if hit.any():
            return True
    return False


def stop_trajectory(scene: Scene, decel: float, sample_dt: float = 0.1,
                    kind: str = "stop") -> Trajectory:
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
                      meta=TrajectoryMeta(t0=scene.time, planner="fallback", kind=kind))


def _faster_than_decision(prev: Trajectory, tau: float, horizon: float, decision: Decision,
                          now: float, tol: float) -> bool:
    t = decision.times_from(now)
    rel = np.arange(0.0, horizon + 1e-9, 0.1)
    v_prev = np.interp(np.minimum(tau + rel, prev.t[-1]), prev.t, prev.speed)
    v_dec = np.interp(rel, t, np.asarray(decision.ego.speed, float))
    return bool(np.any(v_prev > v_dec + tol))


def decision_trajectory(scene: Scene, decision: Decision) -> Trajectory:
    """The decision's ego rollout (at least two samples) as a trajectory (world frame, t from
    the scene time; curvature from the heading change per arc length). Unlike the stops it is
    checked against every vehicle when reused as the previous trajectory."""
    es = decision.ego
    x, y = np.asarray(es.x, float), np.asarray(es.y, float)
    heading = np.unwrap(np.asarray(es.heading, float))
    speed = np.asarray(es.speed, float)
    ds = np.maximum(np.gradient(np.r_[0.0, np.cumsum(np.hypot(np.diff(x), np.diff(y)))]), 1e-3)
    curvature = np.where(speed > 0.5, np.gradient(heading) / ds, 0.0)
    return Trajectory(t=decision.times_from(scene.time), x=x, y=y, heading=heading, speed=speed,
                      accel=np.asarray(es.accel, float), curvature=curvature,
                      meta=TrajectoryMeta(t0=scene.time, planner="eudm_rollout", kind="decision",
                                          ref_lane=int(decision.target_lane)))


def fallback_trajectory(scene: Scene, previous: Trajectory | None, now: float,
                        config: FallbackConfig | None = None,
                        decision: Decision | None = None) -> tuple[Trajectory, str]:
    """(trajectory, kind) with kind in {"previous", "comfort_stop", "decision", "max_brake"};
    ``now`` [s] is the scene time, ``previous.meta.t0`` the time that trajectory started;
    ``decision`` (optional) the current behaviour decision, used to judge validity
    (docs/design/epsilon.md)."""
    cfg = config or FallbackConfig()
    if previous is not None and len(previous.t) >= 2:
        tau = previous.age(now)
        remaining = float(previous.t[-1]) - tau
        horizon = min(cfg.check_horizon, remaining)
        if tau >= 0.0 and remaining >= cfg.min_remaining \
                and not (decision is not None and _faster_than_decision(
                    previous, tau, horizon, decision, now, cfg.speed_tolerance)) \
                and not collides(scene, previous, tau, horizon, cfg.margin, dt=cfg.check_dt,
                                 decision=decision,
                                 ahead_only=previous.meta.planner == "fallback"):
            return previous, "previous"
    stop = stop_trajectory(scene, cfg.comfort_decel, cfg.sample_dt, "comfort_stop")
    horizon = min(cfg.check_horizon, float(stop.t[-1]))
    if not (decision is not None and _faster_than_decision(stop, 0.0, horizon, decision, now,
                                                           cfg.speed_tolerance)) \
            and not collides(scene, stop, 0.0, horizon, cfg.margin, ahead_only=True,
                             dt=cfg.check_dt, decision=decision):
        return stop, "comfort_stop"
    brake = stop_trajectory(scene, cfg.max_decel, cfg.sample_dt, "max_brake")
    if decision is not None and len(decision.ego.t) >= 2:
        horizon = min(cfg.check_horizon, float(brake.t[-1]))
        if collides(scene, brake, 0.0, horizon, cfg.margin, ahead_only=True, dt=cfg.check_dt,
                    decision=decision):
            seed = decision_trajectory(scene, decision)
            horizon = min(cfg.check_horizon, float(seed.t[-1]))
            if not collides(scene, seed, 0.0, horizon, cfg.margin, dt=cfg.check_dt,
                            decision=decision):
                return seed, "decision"
    return brake, "max_brake"
