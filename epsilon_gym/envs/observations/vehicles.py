"""Per-vehicle quantities of the traffic arrays as highway-env's ``Vehicle.to_dict`` names them.

World frame is highway-env's (x forward, y down); velocities [m/s], angles [rad], lane offsets
[m] on each vehicle's nearest lane. Shared by the highway-env observation types.
"""

from __future__ import annotations

import numpy as np

MAX_SPEED = 40.0  # [m/s] highway-env's Vehicle.MAX_SPEED (default normalisation ranges)


def lmap(v: np.ndarray, x: tuple[float, float], y: tuple[float, float]) -> np.ndarray:
    """Linear map of ``v`` from the interval ``x`` onto ``y``."""
    return y[0] + (v - x[0]) * (y[1] - y[0]) / (x[1] - x[0])


def vehicle_features(env, rows: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
    """The absolute features ``names`` of the vehicles ``rows`` (``cos_d``/``sin_d`` are 0:
    no vehicle here has a destination)."""
    tr, frame = env.traffic, env._frame
    h, v = tr.heading[rows], tr.speed[rows]
    lane = frame.nearest[rows]
    cols = {
        "presence": lambda: np.ones(len(rows)),
        "x": lambda: tr.x[rows].astype(float),
        "y": lambda: tr.y[rows].astype(float),
        "vx": lambda: v * np.cos(h),
        "vy": lambda: v * np.sin(h),
        "heading": lambda: h.astype(float),
        "cos_h": lambda: np.cos(h),
        "sin_h": lambda: np.sin(h),
        "cos_d": lambda: np.zeros(len(rows)),
        "sin_d": lambda: np.zeros(len(rows)),
        "long_off": lambda: frame.s[rows, lane],
        "lat_off": lambda: -frame.d[rows, lane],  # d is left-positive, y (right) is down
        "ang_off": lambda: -frame.dpsi[rows, lane],
    }
    return {name: cols[name]() for name in names}


def ego_lane_distance(env) -> np.ndarray:
    """Every vehicle's longitudinal distance [m] from the ego along the ego's nearest lane
    (highway-env's ``Vehicle.lane_distance_to``)."""
    frame = env._frame
    s = frame.s[:, int(frame.nearest[0])]
    return s - s[0]
