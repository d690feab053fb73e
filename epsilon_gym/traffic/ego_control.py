"""The ego controller behind the ``semantic`` action space, shared by the env and the planners.

A semantic action is (lateral, longitudinal), index ``3 * lateral + longitudinal``: lateral
KEEP / LEFT / RIGHT picks the lane pure pursuit tracks, longitudinal ACCELERATE / MAINTAIN /
DECELERATE the IDM desired speed (car following stays on). Details: docs/design/traffic.md.
"""

from __future__ import annotations

import numpy as np

from .state import LEFT, RIGHT, Traffic

ACCELERATE, MAINTAIN, DECELERATE = 0, 1, 2
LONGITUDINAL_NAMES = ("A", "M", "D")

SPEED_GAP = 10.0  # [m/s] EPSILON's acc_cmd_vel_gap / dec_cmd_vel_gap
AGGRESSIVE_RATIO = 0.25  # EPSILON's lon_aggressive_ratio

# Ego IDM / pure-pursuit parameters (EPSILON's `sim.ego` where it applies; docs/design/traffic.md)
EGO_PARAMS = dict(a=1.5, b=1.67, T=1.0, s0=2.0, delta=4.0, b_max=6.0, gap_offset=0.0,
                  politeness=0.0, lc_threshold=0.1, b_safe=2.0, lookahead_time=1.5, lc_delay=1.0)


def action_index(lateral: int, longitudinal: int) -> int:
    return 3 * int(lateral) + int(longitudinal)


def split_action(action: int) -> tuple[int, int]:
    """Semantic action index -> (lateral, longitudinal)."""
    a = int(action)
    if not 0 <= a < 9:
        raise ValueError(f"semantic action must be an integer in 0..8, got {action!r}")
    return a // 3, a % 3


def target_lane_for(lateral, nearest, left_ids: np.ndarray, right_ids: np.ndarray) -> np.ndarray:
    """Lane id a lateral action steers to, from the nearest lane id (vectorised)."""
    nearest = np.asarray(nearest)
    left = left_ids[nearest]
    right = right_ids[nearest]
    lateral = np.asarray(lateral)
    tgt = np.where((lateral == LEFT) & (left >= 0), left, nearest)
    return np.where((lateral == RIGHT) & (right >= 0), right, tgt)


def desired_speed_for(longitudinal, speed, v_ref) -> np.ndarray:
    """IDM desired speed [m/s] of a longitudinal action (vectorised)."""
    lon = np.asarray(longitudinal)
    v = np.asarray(speed, dtype=float)
    return np.where(lon == ACCELERATE, np.minimum(v + SPEED_GAP, v_ref),
                    np.where(lon == MAINTAIN, np.minimum(v, v_ref),
                             np.minimum(np.maximum(v - SPEED_GAP, 0.0), v_ref)))


def apply_semantic(tr: Traffic, idx: int, lateral, longitudinal, nearest, left_ids, right_ids,
                   v_ref) -> None:
    """Set vehicle ``idx``'s target lane and IDM parameters for a semantic action, in place.

    Works on unbatched (N,) and batched (B, N) worlds (lateral/longitudinal/nearest/v_ref
    broadcast over the batch). The vehicle's driver-parameter arrays must be writable with the
    world's batch shape (the planner tiles them).
    """
    tr.target_lane[..., idx] = target_lane_for(lateral, nearest, left_ids, right_ids)
    tr.mobil[..., idx] = False
    tr.accel_cmd[..., idx] = np.nan
    tr.steer_cmd[..., idx] = np.nan
    tr.v0[..., idx] = desired_speed_for(longitudinal, tr.speed[..., idx], v_ref)
    scale = np.where(np.asarray(longitudinal) == ACCELERATE, 1.0 - AGGRESSIVE_RATIO, 1.0)
    tr.s0[..., idx] = EGO_PARAMS["s0"] * scale
    tr.T[..., idx] = EGO_PARAMS["T"] * scale
