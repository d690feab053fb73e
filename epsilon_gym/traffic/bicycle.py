"""The one kinematic bicycle model (centre of gravity at mid-length, as in highway-env)."""

from __future__ import annotations

import numpy as np

MAX_STEER = np.pi / 4  # [rad] front-wheel angle limit
MAX_SPEED = 40.0  # [m/s]
# Actuator scales of the env's ``continuous`` action (shared by the env and the trackers):
ACCEL_RANGE = 5.0  # [m/s^2] acceleration = ACCEL_RANGE * a, a in [-1, 1]
STEER_RANGE = np.pi / 4  # [rad] front-wheel angle = STEER_RANGE * delta, delta in [-1, 1]


def bicycle_step(x, y, heading, speed, accel, steer, length, dt):
    """Advance the kinematic bicycle by dt [s] (forward Euler), world frame.

    beta = atan(tan(steer)/2); x' = v cos(heading+beta); y' = v sin(heading+beta);
    heading' = v sin(beta) / (length/2); v' = accel. Speed is kept in [0, MAX_SPEED].
    Returns (x, y, heading, speed).
    """
    steer = np.minimum(np.maximum(steer, -MAX_STEER), MAX_STEER)  # = clip (nonzero bounds)
    beta = np.arctan(0.5 * np.tan(steer))
    hb = heading + beta
    x = x + speed * np.cos(hb) * dt
    y = y + speed * np.sin(hb) * dt
    heading = heading + speed * np.sin(beta) / (0.5 * length) * dt
    speed = np.clip(speed + accel * dt, 0.0, MAX_SPEED)
    return x, y, heading, speed
