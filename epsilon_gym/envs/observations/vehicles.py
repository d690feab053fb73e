"""Per-vehicle quantities of the traffic arrays as highway-env's ``Vehicle.to_dict`` names them.

World frame is highway-env's (x forward, y down); velocities [m/s], angles [rad], lane offsets
[m] on each vehicle's nearest lane. Shared by the highway-env observation types; batch-generic
(vehicle arrays ``batch + (N,)``, row indices ``batch + (R,)``).
"""

from __future__ import annotations

import numpy as np

MAX_SPEED = 40.0  # [m/s] highway-env's Vehicle.MAX_SPEED (default normalisation ranges)


def lmap(v: np.ndarray, x: tuple[float, float], y: tuple[float, float]) -> np.ndarray:
    """Linear map of ``v`` from the interval ``x`` onto ``y``."""
    return y[0] + (v - x[0]) * (y[1] - y[0]) / (x[1] - x[0])


def gather(a: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Vehicle array ``a`` (``batch + (N,)``, or ``(N,)`` broadcast over the batch) at the
    vehicle indices ``rows`` (``batch + (R,)``): shape ``batch + (R,)``."""
    a = np.asarray(a)
    return np.take_along_axis(np.broadcast_to(a, rows.shape[:-1] + a.shape[-1:]), rows, axis=-1)


def on_lane(a: np.ndarray, rows: np.ndarray, lane: np.ndarray) -> np.ndarray:
    """Lane-frame array ``a`` (``batch + (N, L)``) of the vehicles ``rows`` on the lanes
    ``lane`` (both ``batch + (R,)``)."""
    per_row = np.take_along_axis(a, rows[..., None], axis=-2)
    return np.take_along_axis(per_row, lane[..., None], axis=-1)[..., 0]


def vehicle_features(env, rows: np.ndarray, names: list[str]) -> dict[str, np.ndarray]:
    """The absolute features ``names`` of the vehicles ``rows`` (``batch + (R,)`` indices;
    ``cos_d``/``sin_d`` are 0: no vehicle here has a destination), each ``batch + (R,)``."""
    tr, frame = env.traffic, env._frame
    rows = np.asarray(rows, dtype=np.int64)
    h, v = gather(tr.heading, rows), gather(tr.speed, rows)
    lane = gather(frame.nearest, rows)
    cols = {
        "presence": lambda: np.ones(rows.shape),
        "x": lambda: gather(tr.x, rows).astype(float),
        "y": lambda: gather(tr.y, rows).astype(float),
        "vx": lambda: v * np.cos(h),
        "vy": lambda: v * np.sin(h),
        "heading": lambda: h.astype(float),
        "cos_h": lambda: np.cos(h),
        "sin_h": lambda: np.sin(h),
        "cos_d": lambda: np.zeros(rows.shape),
        "sin_d": lambda: np.zeros(rows.shape),
        "long_off": lambda: on_lane(frame.s, rows, lane),
        "lat_off": lambda: -on_lane(frame.d, rows, lane),  # d is left-positive, y (right) is down
        "ang_off": lambda: -on_lane(frame.dpsi, rows, lane),
    }
    return {name: cols[name]() for name in names}


def ego_lane_distance(env) -> np.ndarray:
    """Every vehicle's longitudinal distance [m] from the ego along the ego's nearest lane
    (highway-env's ``Vehicle.lane_distance_to``), shape ``batch + (N,)``."""
    frame = env._frame
    s = np.take_along_axis(frame.s, frame.nearest[..., :1, None], axis=-1)[..., 0]
    return s - s[..., :1]
