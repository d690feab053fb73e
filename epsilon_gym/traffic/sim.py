"""One tick of the traffic world: IDM + MOBIL + pure pursuit + kinematic bicycle + collisions.

The same function steps the env's traffic (one batch row) and the planner's imagined futures
(hundreds of rows). Vehicle 0 is the ego by convention: it is checked for collisions against
every vehicle; other vehicles are checked against their leaders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bicycle import MAX_STEER, bicycle_step
from .collision import boxes_overlap
from .idm import NO_GAP, idm_acceleration
from .neighbours import LaneFrame, lane_frame, take_lane, take_vehicle
from .road import RoadGeometry
from .state import Traffic

MIN_LOOKAHEAD, MAX_LOOKAHEAD = 6.0, 60.0  # [m] pure-pursuit look-ahead bounds


@dataclass
class TickResult:
    """What happened during one tick: the pre-tick lane frame and the ego's collision partner
    (index, -1 if none), shape ``batch``."""

    frame: LaneFrame
    ego_hit: np.ndarray


def _params(tr: Traffic, shape):
    b = lambda v: np.broadcast_to(v, shape)  # noqa: E731
    return {k: b(getattr(tr, k)) for k in (
        "length", "v0", "a", "b", "T", "s0", "delta", "b_max", "gap_offset", "politeness",
        "lc_threshold", "b_safe", "lookahead_time", "lc_delay",
    )}


def _idm_vs(p, me, lead, frame, lane, v_long, lane_end_gap):
    """IDM acceleration of vehicles ``me`` (index array, None = every vehicle itself) behind
    vehicles ``lead`` (-1 = none), measured along ``lane`` (per-vehicle lane ids). A lane end
    closer than the leader acts as a standing obstacle."""
    s_lane = take_lane(frame.s, lane)
    s_me = s_lane if me is None else take_vehicle(s_lane, me)
    half = 0.5 * p["length"]
    half_me = half if me is None else take_vehicle(half, me)
    gap = np.where(lead >= 0, take_vehicle(s_lane, lead) - s_me - half_me - take_vehicle(half, lead), NO_GAP)
    v_lead = take_vehicle(v_long, lead)
    at_end = lane_end_gap < gap
    gap = np.where(at_end, lane_end_gap, gap)
    v_lead = np.where(at_end, 0.0, v_lead)
    v_me = v_long if me is None else take_vehicle(v_long, me)
    dv = np.where(gap < NO_GAP, v_me - v_lead, 0.0)
    q = p if me is None else {k: take_vehicle(v, me, 1.0) for k, v in p.items()}
    return idm_acceleration(v_me, q["v0"], gap, dv, q["a"], q["b"], q["T"], q["s0"],
                            q["delta"], q["b_max"], q["gap_offset"])


def driver_accelerations(road: RoadGeometry, tr: Traffic, frame: LaneFrame) -> dict:
    """IDM accelerations [m/s^2] in the current and target lanes, and MOBIL lane choices.

    Returns ``accel`` (model acceleration), ``target_lane`` (after MOBIL), ``changed`` (bool).
    """
    shape = tr.x.shape
    p = _params(tr, shape)
    lane, tgt = frame.nearest, tr.target_lane
    v_long = tr.speed * np.cos(take_lane(frame.dpsi, lane))
    ends = np.array([ln.ends for ln in road.lanes])
    lengths = np.array([ln.length for ln in road.lanes])

    def end_gap(ln, me=None):
        s = take_lane(frame.s, ln)
        if me is not None:
            s = take_vehicle(s, me)
        return np.where(ends[ln], lengths[ln] - s - 0.5 * (p["length"] if me is None else take_vehicle(p["length"], me)), NO_GAP)

    lead_cur = take_lane(frame.leader, lane)
    a_cur = _idm_vs(p, None, lead_cur, frame, lane, v_long, end_gap(lane))
    lead_tgt = take_lane(frame.leader, tgt)
    a_tgt = _idm_vs(p, None, lead_tgt, frame, tgt, v_long, end_gap(tgt))
    accel = np.where(tgt != lane, np.minimum(a_cur, a_tgt), a_cur)

    # MOBIL for vehicles whose decision timer ran out and who are not changing lanes.
    due = tr.mobil & tr.active & ~tr.crashed & (tr.lc_timer <= 0) & (tgt == lane) & (tr.speed > 1)
    new_tgt = tgt.copy()
    if np.any(due):
        best_gain = np.full(shape, -np.inf)
        foll_cur = take_lane(frame.follower, lane)
        me = np.broadcast_to(np.arange(shape[-1]), shape)
        # old follower: behind me now, behind my leader after I leave
        a_fo_now = _idm_vs(p, foll_cur, me, frame, lane, v_long, NO_GAP)
        a_fo_after = _idm_vs(p, foll_cur, lead_cur, frame, lane, v_long, NO_GAP)
        d_old = np.where(foll_cur >= 0, a_fo_after - a_fo_now, 0.0)
        for side in (road.left_ids, road.right_ids):
            cand = side[lane]
            ok = due & (cand >= 0)
            if not np.any(ok):
                continue
            c = np.maximum(cand, 0)
            ok &= take_lane(frame.on, c)
            lead_new = take_lane(frame.leader, c)
            foll_new = take_lane(frame.follower, c)
            a_self = _idm_vs(p, None, lead_new, frame, c, v_long, end_gap(c))
            a_fn_before = _idm_vs(p, foll_new, lead_new, frame, c, v_long, NO_GAP)
            a_fn_after = _idm_vs(p, foll_new, me, frame, c, v_long, NO_GAP)
            d_new = np.where(foll_new >= 0, a_fn_after - a_fn_before, 0.0)
            safe = (np.where(foll_new >= 0, a_fn_after, 0.0) >= -p["b_safe"]) & (a_self >= -p["b_safe"])
            gain = a_self - a_cur + p["politeness"] * (d_new + d_old)
            choose = ok & safe & (gain > p["lc_threshold"]) & (gain > best_gain)
            new_tgt = np.where(choose, cand, new_tgt)
            best_gain = np.where(choose, gain, best_gain)
    changed = new_tgt != tgt
    return {"accel": accel, "target_lane": new_tgt, "changed": changed, "due": due,
            "v_long": v_long, "a_current_lane": a_cur}


def pure_pursuit_steer(tr: Traffic, frame: LaneFrame, lane: np.ndarray) -> np.ndarray:
    """World-frame front-wheel angle [rad] steering each vehicle onto the centre of ``lane``.

    Look-ahead distance L = clip(lookahead_time * v, 6, 60) m; the goal point is on the lane
    centre L ahead (curvature-corrected); delta = atan(2 * length * sin(alpha) / L).
    """
    d = take_lane(frame.d, lane)
    dpsi = take_lane(frame.dpsi, lane)
    kappa = take_lane(frame.kappa, lane)
    look = np.clip(tr.lookahead_time * tr.speed, MIN_LOOKAHEAD, MAX_LOOKAHEAD)
    alpha = np.arctan2(-d + 0.5 * kappa * look * look, look) - dpsi  # left-positive
    delta_left = np.arctan(2.0 * tr.length * np.sin(alpha) / look)
    return -np.clip(delta_left, -MAX_STEER, MAX_STEER)  # world frame: positive turns toward +y


def step(road: RoadGeometry, tr: Traffic, dt: float, frame: LaneFrame | None = None) -> TickResult:
    """Advance ``tr`` in place by dt [s]; returns the pre-tick frame and the ego's collisions."""
    if frame is None:
        frame = lane_frame(road, tr)
    model = driver_accelerations(road, tr, frame)
    tr.target_lane = model["target_lane"]
    tr.lc_timer = np.where(model["due"], tr.lc_delay, tr.lc_timer - dt)
    tr.lane = frame.nearest
    accel = np.where(np.isnan(tr.accel_cmd), model["accel"], tr.accel_cmd)
    steer = np.where(np.isnan(tr.steer_cmd), pure_pursuit_steer(tr, frame, tr.target_lane), tr.steer_cmd)
    accel = np.where(tr.crashed, -np.asarray(tr.b_max) * (tr.speed > 0), accel)
    steer = np.where(tr.crashed, 0.0, steer)
    active = tr.active
    tr.accel = np.where(active, accel, 0.0)
    tr.steer = np.where(active, steer, 0.0)
    x, y, h, v = bicycle_step(tr.x, tr.y, tr.heading, tr.speed, tr.accel, tr.steer, tr.length, dt)
    tr.x = np.where(active, x, tr.x)
    tr.y = np.where(active, y, tr.y)
    tr.heading = np.where(active, h, tr.heading)
    tr.speed = np.where(active, v, tr.speed)
    return TickResult(frame, check_collisions(tr, frame))


def check_collisions(tr: Traffic, frame: LaneFrame) -> np.ndarray:
    """Mark crashed vehicles in place: the ego (vehicle 0) against all, every other vehicle
    against its leaders in its lane and its target lane. Returns the ego's partner or -1."""
    L = np.broadcast_to(tr.length, tr.x.shape)
    W = np.broadcast_to(tr.width, tr.x.shape)
    ego_hits = boxes_overlap(
        tr.x[..., :1], tr.y[..., :1], tr.heading[..., :1], L[..., :1], W[..., :1],
        tr.x, tr.y, tr.heading, L, W,
    ) & tr.active
    ego_hits[..., 0] = False
    crashed = tr.crashed | ego_hits
    crashed[..., 0] |= ego_hits.any(axis=-1)
    n = tr.x.shape[-1]
    flat = crashed.reshape(-1)
    base = (np.arange(flat.size) // n * n).reshape(crashed.shape)
    for lead in (take_lane(frame.leader, frame.nearest), take_lane(frame.leader, tr.target_lane)):
        hit = (lead > 0) & boxes_overlap(
            tr.x, tr.y, tr.heading, L, W,
            take_vehicle(tr.x, lead), take_vehicle(tr.y, lead), take_vehicle(tr.heading, lead),
            take_vehicle(L, lead, 5.0), take_vehicle(W, lead, 2.0),
        ) & tr.active
        if np.any(hit):
            flat |= hit.reshape(-1)
            np.logical_or.at(flat, (base + lead)[hit], True)
    tr.crashed = flat.reshape(crashed.shape)
    first = np.argmax(ego_hits, axis=-1)
    return np.where(ego_hits.any(axis=-1), first, -1)
