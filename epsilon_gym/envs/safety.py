"""Per-tick safety measures of the ego: time-to-collision, headway, and collision fault."""

from __future__ import annotations

import numpy as np

from ..traffic.neighbours import LaneFrame
from ..traffic.state import Traffic


def leader_gap(tr: Traffic, frame: LaneFrame) -> tuple[float, float]:
    """Bumper gap [m] and speed [m/s] of the ego's leader in its nearest lane (inf, nan if none)."""
    lane = int(frame.nearest[0])
    lead = int(frame.leader[0, lane])
    if lead < 0:
        return np.inf, np.nan
    gap = frame.s[lead, lane] - frame.s[0, lane] - 0.5 * (tr.length[0] + tr.length[lead])
    return float(gap), float(tr.speed[lead] * np.cos(frame.dpsi[lead, lane]))


def time_to_collision(gap: float, v_ego: float, v_lead: float) -> float:
    """Gap / closing speed [s]; inf when not closing or no leader."""
    if not np.isfinite(gap) or not np.isfinite(v_lead) or v_ego <= v_lead:
        return np.inf
    return max(gap, 0.0) / (v_ego - v_lead)


def ego_at_fault(tr: Traffic, frame: LaneFrame, other: int) -> bool:
    """Whether a collision between the ego and ``other`` is the ego's fault.

    Rule (in the spirit of nuPlan's at-fault classes): in the ego's lane frame, the ego is at
    fault if it drove into a vehicle ahead of it (other's centre ahead of the ego's, unless the
    other was moving laterally toward the ego faster than the ego toward it, i.e. cutting in),
    or if it moved laterally into the other faster than the other moved toward it. Being hit
    from behind, or by a vehicle cutting in, is not the ego's fault.
    """
    lane = int(frame.nearest[0])
    ds = frame.s[other, lane] - frame.s[0, lane]
    dd = frame.d[other, lane] - frame.d[0, lane]
    lat_ego = tr.speed[0] * np.sin(frame.dpsi[0, lane])
    lat_other = tr.speed[other] * np.sin(frame.dpsi[other, lane])
    toward = np.sign(dd) if dd != 0 else 1.0
    ego_toward = lat_ego * toward  # ego's lateral speed toward the other [m/s]
    other_toward = -lat_other * toward  # other's lateral speed toward the ego [m/s]
    if other_toward > max(ego_toward, 0.0) + 0.1:
        return False  # the other vehicle cut in / swerved into the ego
    if ds > 0:
        return True  # rear-ended a vehicle ahead
    return ego_toward > other_toward + 0.1  # side-swipe caused by the ego's lane change
