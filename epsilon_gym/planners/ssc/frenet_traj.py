"""Frenet time profiles -> world-frame trajectory samples (through ``traffic/frenet.py``).

With kappa(s) the reference lane's curvature (left-positive) and q = 1 - kappa d, the ego's
velocity in the lane's local frame is (s' q, d') (time derivatives), so
  speed v = |(s' q, d')|, heading offset dpsi = atan2(d', s' q) (= atan2(dd/ds, 1 - kappa d)),
  world heading = lane heading - dpsi (y-down world, left-positive Frenet),
  accel = (A A' + d' d'') / v with A = s' q, A' = s'' q - s' (kappa_s s' d + kappa d'),
  curvature (left-positive) = (kappa s' + (A d'' - d' A') / v^2) / v.
Near standstill the heading offset is held at its last well-defined value and the curvature is
zero. Fails (returns None) where q <= q_min (the point is past the lane's centre of curvature).
"""

from __future__ import annotations

import numpy as np

from ...traffic.frenet import heading_to_world, lane_curvature, to_cartesian
from ...traffic.road import Lane

V_EPS = 0.2  # [m/s] below this the direction of motion is taken from the last moving sample
Q_MIN = 1e-2
KAPPA_MAX = 1.0  # [1/m] clip of the reported path curvature


def frenet_to_world(lane: Lane, s, sd, sdd, d, dd, ddd, dpsi0: float = 0.0) -> dict | None:
    """World samples (x, y, heading, speed, accel, curvature) of Frenet profiles on ``lane``:
    s [m], sd [m/s], sdd [m/s^2], d [m], dd [m/s], ddd [m/s^2] (arrays (M,)). ``dpsi0`` [rad]
    is the heading offset used while the first samples are at standstill."""
    s, sd, sdd, d, dd, ddd = (np.asarray(a, float) for a in (s, sd, sdd, d, dd, ddd))
    kappa = lane_curvature(lane, s)
    dkappa = (lane_curvature(lane, s + 0.5) - lane_curvature(lane, s - 0.5)) / 1.0
    q = 1.0 - kappa * d
    if np.any(q <= Q_MIN) or not np.all(np.isfinite(s + sd + sdd + d + dd + ddd)):
        return None
    x, y, _ = to_cartesian(lane, s, d)
    a_t = sd * q
    v = np.hypot(a_t, dd)
    moving = v > V_EPS
    dpsi = np.arctan2(dd, a_t)
    idx = np.where(moving, np.arange(len(v)), -1)
    idx = np.maximum.accumulate(idx)
    dpsi = np.where(idx >= 0, dpsi[np.maximum(idx, 0)], dpsi0)
    a_t_dot = sdd * q - sd * (dkappa * sd * d + kappa * dd)
    v_safe = np.where(moving, v, 1.0)
    accel = np.where(moving, (a_t * a_t_dot + dd * ddd) / v_safe, sdd)
    rate = kappa * sd + (a_t * ddd - dd * a_t_dot) / v_safe**2
    curvature = np.where(moving, np.clip(rate / v_safe, -KAPPA_MAX, KAPPA_MAX), 0.0)
    return {"x": x, "y": y, "heading": heading_to_world(lane, s, dpsi), "speed": v,
            "accel": accel, "curvature": curvature}
