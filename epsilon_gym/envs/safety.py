"""Per-tick safety measures of the ego: time-to-collision, headway, and collision fault.

Batch-generic: vehicle arrays ``batch + (N,)``, results of shape ``batch``.
"""

from __future__ import annotations

import numpy as np

from ..traffic.neighbours import LaneFrame
from ..traffic.state import Traffic


def _pick(a: np.ndarray, vehicle, lane) -> np.ndarray:
    """``a[..., vehicle, lane]`` of a batch + (N, L) array, one vehicle and lane per world."""
    if a.ndim == 2:
        return a[vehicle, lane]
    rows = np.arange(a.shape[0])
    return a[rows, vehicle, lane]


def _of(a: np.ndarray, vehicle) -> np.ndarray:
    """``a[..., vehicle]`` of a batch + (N,) array (or an (N,) one shared by the batch)."""
    a = np.asarray(a)
    if np.ndim(vehicle) == 0:
        return a[..., vehicle]
    if a.ndim == 1:
        return a[vehicle]
    return a[np.arange(a.shape[0]), vehicle]


def leader_gap(tr: Traffic, frame: LaneFrame) -> tuple[np.ndarray, np.ndarray]:
    """Bumper gap [m] and speed [m/s] of the ego's leader in its nearest lane (inf, nan if
    none), shape ``batch``."""
    lane = frame.nearest[..., 0]
    lead = _pick(frame.leader, 0, lane)
    li = np.maximum(lead, 0)
    gap = (_pick(frame.s, li, lane) - _pick(frame.s, 0, lane)
           - 0.5 * (_of(tr.length, 0) + _of(tr.length, li)))
    v_lead = _of(tr.speed, li) * np.cos(_pick(frame.dpsi, li, lane))
    return np.where(lead >= 0, gap, np.inf), np.where(lead >= 0, v_lead, np.nan)


def time_to_collision(gap, v_ego, v_lead) -> np.ndarray:
    """Gap / closing speed [s]; inf when not closing or no leader (element-wise)."""
    gap, v_ego, v_lead = np.asarray(gap), np.asarray(v_ego), np.asarray(v_lead)
    closing = np.isfinite(gap) & np.isfinite(v_lead) & (v_ego > v_lead)
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.maximum(gap, 0.0) / (v_ego - v_lead)
    return np.where(closing, ttc, np.inf)


def ego_at_fault(tr: Traffic, frame: LaneFrame, other: np.ndarray) -> np.ndarray:
    """Whether a collision between the ego and ``other`` (shape ``batch``) is the ego's fault.

    Rule (in the spirit of nuPlan's at-fault classes): in the ego's lane frame, the ego is at
    fault if it drove into a vehicle ahead of it (other's centre ahead of the ego's, unless the
    other was moving laterally toward the ego faster than the ego toward it, i.e. cutting in),
    or if it moved laterally into the other faster than the other moved toward it. Being hit
    from behind, or by a vehicle cutting in, is not the ego's fault.
    """
    oi = np.maximum(np.asarray(other), 0)
    lane = frame.nearest[..., 0]
    ds = _pick(frame.s, oi, lane) - _pick(frame.s, 0, lane)
    dd = _pick(frame.d, oi, lane) - _pick(frame.d, 0, lane)
    lat_ego = _of(tr.speed, 0) * np.sin(_pick(frame.dpsi, 0, lane))
    lat_other = _of(tr.speed, oi) * np.sin(_pick(frame.dpsi, oi, lane))
    toward = np.where(dd != 0, np.sign(dd), 1.0)
    ego_toward = lat_ego * toward  # ego's lateral speed toward the other [m/s]
    other_toward = -lat_other * toward  # other's lateral speed toward the ego [m/s]
    cut_in = other_toward > np.maximum(ego_toward, 0.0) + 0.1  # the other cut in / swerved
    side_swipe = ego_toward > other_toward + 0.1  # caused by the ego's lane change
    return ~cut_in & ((ds > 0) | side_swipe)
