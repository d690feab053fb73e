"""Frenet time profiles -> world-frame trajectory samples (through ``traffic/frenet.py``).

Exact kinematics with q = 1 - kappa d (kappa the reference lane's left-positive curvature); near
standstill the heading offset holds its last well-defined value. The formulas:
docs/design/ssc.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...traffic.frenet import heading_to_world, lane_curvature, to_cartesian
from ...traffic.road import Lane

V_EPS = 0.2  # [m/s] below this the direction of motion is taken from the last moving sample
Q_MIN = 1e-2
KAPPA_MAX = 1.0  # [1/m] clip of the reported path curvature


@dataclass(frozen=True)
class WorldSamples:
    """World-frame samples (M,): x, y [m], heading [rad], speed [m/s], accel [m/s^2],
    curvature [1/m] (left-positive)."""

    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    curvature: np.ndarray


def frenet_to_world(lane: Lane, s, sd, sdd, d, dd, ddd,
                    dpsi0: float = 0.0) -> WorldSamples | None:
    """World samples of Frenet profiles on ``lane`` (None where q <= ``Q_MIN``):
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
    return WorldSamples(x=x, y=y, heading=heading_to_world(lane, s, dpsi), speed=v,
                        accel=accel, curvature=curvature)
