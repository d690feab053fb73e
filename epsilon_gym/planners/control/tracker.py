"""Trajectory tracking for the env's ``continuous`` action: pure pursuit + speed feedback.

Action ``[a_norm, steer_norm]`` in [-1, 1]: acceleration 5 a_norm [m/s^2], front-wheel angle
(pi/4) steer_norm [rad], world frame (y down, positive steering turns toward +y). Both loops aim
at where the vehicle should be over the hold period ``dt``; the control law:
docs/design/epsilon.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.bicycle import ACCEL_RANGE, MAX_STEER, STEER_RANGE
from ...traffic.scene import EgoState, Trajectory


@dataclass(frozen=True)
class TrackerConfig:
    """Hold period ``dt`` [s]; look-ahead time [s] and minimum distance [m]; speed gain k_v
    [1/s] and position gain k_s [1/s^2]; the trajectory is extended straight past its end."""

    dt: float = 0.5
    lookahead_time: float = 0.6
    lookahead_min: float = 5.0
    k_v: float = 1.0
    k_s: float = 0.2


def _arc_length(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])


def _project(px: float, py: float, x: np.ndarray, y: np.ndarray,
             s: np.ndarray) -> tuple[float, float]:
    """Arc length of the foot of (px, py) on the polyline and the signed lateral error [m]
    (positive toward +y of the path direction, world frame)."""
    dx, dy = np.diff(x), np.diff(y)
    seg = np.maximum(dx * dx + dy * dy, 1e-12)
    u = np.clip(((px - x[:-1]) * dx + (py - y[:-1]) * dy) / seg, 0.0, 1.0)
    fx, fy = x[:-1] + u * dx, y[:-1] + u * dy
    k = int(np.argmin((px - fx) ** 2 + (py - fy) ** 2))
    n = np.sqrt(seg[k])
    lat = ((px - fx[k]) * -dy[k] + (py - fy[k]) * dx[k]) / n
    return float(s[k] + u[k] * n), float(lat)


@dataclass(frozen=True)
class TrackingDiagnostics:
    """One control step: lateral error [m] (toward +y of the path), speed error [m/s] and
    station error [m] (reference minus actual), commanded acceleration [m/s^2] and front-wheel
    angle [rad], pure-pursuit look-ahead distance [m]."""

    lateral_error: float
    speed_error: float
    station_error: float
    accel: float
    steer: float
    lookahead: float


class TrajectoryTracker:
    """Turns a world-frame ``Trajectory`` into the ``continuous`` action (see module docstring).
    ``last``: the latest ``TrackingDiagnostics`` (None before the first tracked step)."""

    def __init__(self, config: TrackerConfig | None = None) -> None:
        self.config = config or TrackerConfig()
        self.last: TrackingDiagnostics | None = None

    def control(self, ego: EgoState, traj: Trajectory, t: float) -> np.ndarray:
        """Action for the ego at ``t`` [s] since the trajectory's start."""
        cfg = self.config
        x, y = np.asarray(traj.x, float), np.asarray(traj.y, float)
        if len(x) < 2:
            return np.array([-1.0, 0.0], dtype=np.float32)
        # extend straight past the end so a goal point always exists
        ext = max(50.0, 3.0 * ego.speed)
        hx, hy = np.cos(traj.heading[-1]), np.sin(traj.heading[-1])
        x = np.append(x, x[-1] + ext * hx)
        y = np.append(y, y[-1] + ext * hy)
        s_path = _arc_length(x, y)
        keep = np.concatenate([[True], np.diff(s_path) > 1e-6])
        x, y, s_path = x[keep], y[keep], s_path[keep]
        s_ego, lat = _project(ego.x, ego.y, x, y, s_path)

        v = max(ego.speed, 0.0)
        look = max(cfg.lookahead_min, v * (cfg.lookahead_time + 0.5 * cfg.dt))
        gx = float(np.interp(s_ego + look, s_path, x))
        gy = float(np.interp(s_ego + look, s_path, y))
        alpha = np.arctan2(gy - ego.y, gx - ego.x) - ego.heading
        alpha = (alpha + np.pi) % (2 * np.pi) - np.pi
        dist = max(np.hypot(gx - ego.x, gy - ego.y), 1e-3)
        kappa = 2.0 * np.sin(alpha) / dist  # world frame, positive toward +y
        sin_beta = np.clip(0.5 * kappa * ego.length, -0.99, 0.99)
        steer = float(np.clip(np.arctan(2.0 * np.tan(np.arcsin(sin_beta))), -MAX_STEER, MAX_STEER))

        t_s = np.asarray(traj.t, float)
        s_time = _arc_length(np.asarray(traj.x, float), np.asarray(traj.y, float))
        v_now = float(np.interp(t, t_s, traj.speed))
        v_next = float(np.interp(t + cfg.dt, t_s, traj.speed))
        s_ref = float(np.interp(t, t_s, s_time))
        if t > t_s[-1]:
            s_ref += v_now * (t - t_s[-1])
        a_ff = (v_next - v_now) / cfg.dt
        e_s, e_v = s_ref - s_ego, v_now - v
        accel = float(np.clip(a_ff + cfg.k_v * e_v + cfg.k_s * e_s, -ACCEL_RANGE, ACCEL_RANGE))
        if v_now <= 0.05 and v_next <= 0.05 and v < 0.5:
            accel = -ACCEL_RANGE  # hold the stop
        self.last = TrackingDiagnostics(lateral_error=lat, speed_error=e_v, station_error=e_s,
                                        accel=accel, steer=steer, lookahead=look)
        return np.array([accel / ACCEL_RANGE, steer / STEER_RANGE], dtype=np.float32)
