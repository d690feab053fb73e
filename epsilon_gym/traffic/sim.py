"""One tick of the traffic world: IDM + MOBIL + pure pursuit + kinematic bicycle + collisions.

The same function steps the env's traffic (unbatched, shape (N,)) and the planner's imagined
futures (shape (B, N)). Vehicle 0 is the ego by convention: it is checked for collisions
against every vehicle; other vehicles are checked against their leaders.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .bicycle import MAX_STEER, bicycle_step
from .collision import boxes_overlap
from .idm import NO_GAP, idm_acceleration
from .neighbours import LaneFrame, gather_rows, lane_frame, take_lane, take_vehicle
from .road import RoadGeometry
from .state import Traffic

MIN_LOOKAHEAD, MAX_LOOKAHEAD = 6.0, 60.0  # [m] pure-pursuit look-ahead bounds
LANE_CHANGE_REACH = 1.5  # a lane is a lane-change candidate within 1.5 lane widths


class IdmColumn(IntEnum):
    """Columns of an IDM table (``_Idm.table``): one row per vehicle, seen along one lane."""

    S = 0  # [m] arc length along the table's lane
    V = 1  # [m/s] speed along the vehicle's nearest lane
    HALF_LENGTH = 2  # [m]
    V0 = 3  # [m/s] IDM desired speed
    A = 4  # [m/s^2] IDM maximum acceleration
    B = 5  # [m/s^2] IDM comfortable deceleration
    T = 6  # [s] IDM time headway
    S0 = 7  # [m] IDM minimum gap
    DELTA = 8  # IDM acceleration exponent
    B_MAX = 9  # [m/s^2] hardest braking
    GAP_OFFSET = 10  # [m] added to desired and actual gap


# ``Traffic`` fields stored in the columns V0 .. GAP_OFFSET, in column order
IDM_FIELDS = ("v0", "a", "b", "T", "s0", "delta", "b_max", "gap_offset")
C = IdmColumn


@dataclass
class TickResult:
    """What happened during one tick: the pre-tick lane frame and the ego's collision partner
    (index, -1 if none), shape ``batch``."""

    frame: LaneFrame
    ego_hit: np.ndarray


@dataclass(frozen=True)
class DriverDecision:
    """The traffic model's choices for one tick, shapes ``batch + (N,)``.

    ``accel`` [m/s^2]: model acceleration (min over current and target lane while changing);
    ``target_lane``: lane ids after MOBIL; ``fire``: vehicles whose decision clock fired (every
    ``lc_delay`` seconds on a fixed phase); ``due``: those that took a MOBIL decision.
    """

    accel: np.ndarray
    target_lane: np.ndarray
    fire: np.ndarray
    due: np.ndarray


def _fit(v, shape) -> np.ndarray:
    """``v`` broadcast to ``shape`` (no-op when it already has it)."""
    v = np.asarray(v)
    return v if v.shape == shape else np.broadcast_to(v, shape)


def _rows(table: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Rows ``idx`` (-1 -> row 0, mask it yourself) of a per-vehicle table (…, N, K)."""
    return gather_rows(table, np.maximum(idx, 0))


class _Idm:
    """IDM evaluations for (follower, leader) pairs along given lanes, sharing per-tick data.

    A *table* stacks, per vehicle, its position along one lane with its speed, half-length and
    IDM parameters (columns ``IdmColumn``), so each evaluation gathers its followers and
    leaders in two indexing ops.
    """

    def __init__(self, road: RoadGeometry, tr: Traffic, frame: LaneFrame, v_long: np.ndarray):
        self.frame = frame
        shape = tr.x.shape
        per_vehicle = (v_long, 0.5 * np.asarray(tr.length), *(getattr(tr, k) for k in IDM_FIELDS))
        self.common = [_fit(v, shape) for v in per_vehicle]
        self.ends = np.array([ln.ends for ln in road.lanes])
        self.lane_len = np.array([ln.length for ln in road.lanes])

    def table(self, lane: np.ndarray) -> np.ndarray:
        """Per-vehicle rows indexed by ``IdmColumn``, positions along ``lane``."""
        return np.stack([take_lane(self.frame.s, lane), *self.common], axis=-1)

    def end_gap(self, lane: np.ndarray, table: np.ndarray) -> np.ndarray | float:
        """Gap [m] from each vehicle's front bumper to the end of ``lane``, seen as a standing
        obstacle only once it is closer than the comfortable stopping distance
        v^2 / (2 b) + s0 + 10 m (a driver on an acceleration lane does not crawl toward its
        end from afar); NO_GAP otherwise or if the lane goes on."""
        if not self.ends.any():
            return NO_GAP
        gap = self.lane_len[lane] - table[..., C.S] - table[..., C.HALF_LENGTH]
        v, b, s0 = table[..., C.V], table[..., C.B], table[..., C.S0]
        near = self.ends[lane] & (gap < v * v / (2.0 * b) + s0 + 10.0)
        return np.where(near, gap, NO_GAP)

    def accel(self, table, me, lead, end_gap=NO_GAP) -> np.ndarray:
        """IDM acceleration of vehicles ``me`` (None: every vehicle itself; -1: none -> 0)
        behind ``lead`` (-1: free road), along the lane ``table`` was built for."""
        q = table if me is None else _rows(table, me)
        ld = _rows(table, lead)
        has_lead = lead >= 0
        gap = np.where(has_lead,
                       ld[..., C.S] - q[..., C.S] - q[..., C.HALF_LENGTH] - ld[..., C.HALF_LENGTH],
                       NO_GAP)
        v_lead = ld[..., C.V]
        if not np.isscalar(end_gap):
            at_end = end_gap < gap
            gap = np.where(at_end, end_gap, gap)
            v_lead = np.where(at_end, 0.0, v_lead)
        v = q[..., C.V]
        dv = np.where(gap < NO_GAP, v - v_lead, 0.0)
        a = idm_acceleration(v, q[..., C.V0], gap, dv, q[..., C.A], q[..., C.B], q[..., C.T],
                             q[..., C.S0], q[..., C.DELTA], q[..., C.B_MAX], q[..., C.GAP_OFFSET])
        return a if me is None else np.where(me >= 0, a, 0.0)


def driver_accelerations(road: RoadGeometry, tr: Traffic, frame: LaneFrame) -> DriverDecision:
    """IDM accelerations [m/s^2] in the current and target lanes, and MOBIL lane choices."""
    lane, tgt = frame.nearest, tr.target_lane
    v_long = tr.speed * np.cos(take_lane(frame.dpsi, lane))
    idm = _Idm(road, tr, frame, v_long)
    t_cur = idm.table(lane)
    lead_cur = take_lane(frame.leader, lane)
    a_cur = idm.accel(t_cur, None, lead_cur, idm.end_gap(lane, t_cur))
    changing = tgt != lane
    fire = tr.lc_timer <= 1e-9  # MOBIL decision clocks (every lc_delay, fixed phase)
    accel, abort = _follow_target_lane(idm, tr, frame, a_cur, changing, fire)
    accel = _follow_merge_lane(idm, road, frame, changing, accel)
    accel = _yield_to_merging(idm, road, tr, frame, changing, accel)
    on_ending_lane = idm.ends[lane]
    due = (fire & tr.mobil & tr.active & ~tr.crashed & ~changing
           & ((tr.speed > 1.0) | on_ending_lane))
    new_tgt = tgt
    if np.any(due):
        new_tgt = _mobil_choice(idm, road, tr, frame, t_cur, lead_cur, a_cur, due)
    if abort is not None:
        new_tgt = np.where(abort, lane, new_tgt)
    if np.any(fire & tr.mobil):
        new_tgt = _resolve_conflicts(tr, frame, lane, new_tgt)
    return DriverDecision(accel=accel, target_lane=new_tgt, fire=fire, due=due)


def _follow_target_lane(
    idm: _Idm, tr: Traffic, frame: LaneFrame, a_cur: np.ndarray, changing: np.ndarray,
    fire: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Vehicles changing lanes follow the leaders of both lanes (min of the two accelerations);
    at its decision clock a MOBIL driver aborts a lane change that became unsafe for the new
    follower, as drivers do when someone closes the gap. Returns (accel, abort or None)."""
    if not np.any(changing):
        return a_cur, None
    tgt = tr.target_lane
    t_tgt = idm.table(tgt)
    a_tgt = idm.accel(t_tgt, None, take_lane(frame.leader, tgt), idm.end_gap(tgt, t_tgt))
    accel = np.where(changing, np.minimum(a_cur, a_tgt), a_cur)
    if not np.any(changing & fire & tr.mobil):
        return accel, None
    me = np.broadcast_to(np.arange(tr.n), tr.x.shape)
    a_fn = idm.accel(t_tgt, take_lane(frame.follower, tgt), me)
    return accel, changing & fire & tr.mobil & (a_fn < -1.5 * np.asarray(tr.b_safe))


def _follow_merge_lane(idm: _Idm, road: RoadGeometry, frame: LaneFrame, changing: np.ndarray,
                       accel: np.ndarray) -> np.ndarray:
    """Vehicles on an ending lane beside the lane they must merge into also follow that lane's
    leader (they slot in behind a gap instead of racing the main-road traffic)."""
    lane = frame.nearest
    on_ending_lane = idm.ends[lane]
    if not np.any(on_ending_lane):
        return accel
    merge_to = road.left_ids[lane]
    c = np.maximum(merge_to, 0)
    beside = on_ending_lane & (merge_to >= 0) & ~changing & (
        np.abs(take_lane(frame.d, c)) < LANE_CHANGE_REACH * road.widths[c])
    if not np.any(beside):
        return accel
    a_merge = idm.accel(idm.table(c), None, take_lane(frame.leader, c))
    return np.where(beside, np.minimum(accel, a_merge), accel)


def _yield_to_merging(idm: _Idm, road: RoadGeometry, tr: Traffic, frame: LaneFrame,
                      changing: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Courtesy: polite drivers (politeness >= 0.5) on a lane that an ending lane merges into
    also follow the merging vehicle ahead of them, opening a gap for it."""
    lane = frame.nearest
    for k in np.flatnonzero(idm.ends & (road.left_ids >= 0)):
        m = road.left_ids[k]
        polite = (lane == m) & (np.asarray(tr.politeness) >= 0.5) & ~changing
        if not np.any(polite):
            continue
        ramp_lead = frame.leader[..., k]
        d_m = take_vehicle(frame.d[..., m], ramp_lead)
        merging = polite & (ramp_lead >= 0) & (np.abs(d_m) < LANE_CHANGE_REACH * road.widths[m])
        if np.any(merging):
            lane_k = np.full(lane.shape, k)
            a_yield = idm.accel(idm.table(lane_k), None, np.where(merging, ramp_lead, -1))
            accel = np.where(merging, np.minimum(accel, a_yield), accel)
    return accel


def _mobil_choice(idm: _Idm, road: RoadGeometry, tr: Traffic, frame: LaneFrame,
                  t_cur: np.ndarray, lead_cur: np.ndarray, a_cur: np.ndarray,
                  due: np.ndarray) -> np.ndarray:
    """MOBIL (Kesting, Treiber & Helbing 2007) target lanes for the ``due`` vehicles: the
    adjacent lane with the best safe incentive above the threshold, else the current target."""
    lane = frame.nearest
    new_tgt = tr.target_lane.copy()
    best_gain = np.full(tr.x.shape, -np.inf)
    me = np.broadcast_to(np.arange(tr.n), tr.x.shape)
    foll_cur = take_lane(frame.follower, lane)
    # old follower: behind me now, behind my leader once I leave
    d_old = idm.accel(t_cur, foll_cur, lead_cur) - idm.accel(t_cur, foll_cur, me)
    b_safe = np.asarray(tr.b_safe)
    for side in (road.left_ids, road.right_ids):
        cand = side[lane]
        ok = due & (cand >= 0)
        if not np.any(ok):
            continue
        c = np.maximum(cand, 0)
        d_c = take_lane(frame.d, c)
        ok &= take_lane(frame.on, c) & (np.abs(d_c) < LANE_CHANGE_REACH * road.widths[c])
        if not np.any(ok):
            continue
        t_c = idm.table(c)
        lead_new = take_lane(frame.leader, c)
        foll_new = take_lane(frame.follower, c)
        a_self = idm.accel(t_c, None, lead_new, idm.end_gap(c, t_c))
        a_fn_after = idm.accel(t_c, foll_new, me)
        d_new = a_fn_after - idm.accel(t_c, foll_new, lead_new)
        safe = (a_fn_after >= -b_safe) & (a_self >= -b_safe)
        gain = a_self - a_cur + np.asarray(tr.politeness) * (d_new + d_old)
        choose = ok & safe & (gain > np.asarray(tr.lc_threshold)) & (gain > best_gain)
        new_tgt = np.where(choose, cand, new_tgt)
        best_gain = np.where(choose, gain, best_gain)
    return new_tgt


def _resolve_conflicts(tr: Traffic, frame: LaneFrame, lane: np.ndarray,
                       tgt: np.ndarray) -> np.ndarray:
    """Two MOBIL drivers changing into the same lane side by side: the rear one stays."""
    moving = (tgt != lane) & tr.mobil
    if np.count_nonzero(moving) < 2:
        return tgt
    s_t = take_lane(frame.s, tgt)
    same = (tgt[..., :, None] == tgt[..., None, :]) & moving[..., :, None] & moving[..., None, :]
    ds = s_t[..., None, :] - s_t[..., :, None]  # j ahead of i when > 0
    length = np.asarray(tr.length)
    clearance = 0.5 * (length[..., :, None] + length[..., None, :]) \
        + np.asarray(tr.s0)[..., :, None] + 0.5 * tr.speed[..., :, None]
    conflict = same & (ds >= 0) & (ds < clearance)
    n = tr.n
    conflict &= ~np.eye(n, dtype=bool)
    yield_ = conflict.any(axis=-1)
    return np.where(yield_, lane, tgt)


def pure_pursuit_steer(tr: Traffic, frame: LaneFrame, lane: np.ndarray) -> np.ndarray:
    """World-frame front-wheel angle [rad] steering each vehicle onto the centre of ``lane``.

    Look-ahead distance L = clip(lookahead_time * v, 6, 60) m; the goal point is on the lane
    centre L ahead (curvature-corrected); delta = atan(2 * length * sin(alpha) / L).
    """
    d = take_lane(frame.d, lane)
    dpsi = take_lane(frame.dpsi, lane)
    look = np.clip(tr.lookahead_time * tr.speed, MIN_LOOKAHEAD, MAX_LOOKAHEAD)
    lateral = -d
    if np.any(frame.kappa):
        lateral = lateral + 0.5 * take_lane(frame.kappa, lane) * look * look
    alpha = np.arctan2(lateral, look) - dpsi  # left-positive
    delta_left = np.arctan(2.0 * tr.length * np.sin(alpha) / look)
    return -np.clip(delta_left, -MAX_STEER, MAX_STEER)  # world frame: positive turns toward +y


def step(road: RoadGeometry, tr: Traffic, dt: float,
         frame: LaneFrame | None = None) -> TickResult:
    """Advance ``tr`` in place by dt [s]; ``frame`` is ``lane_frame(road, tr)`` if already known.
    Returns the pre-tick frame and the ego's collision partner."""
    if frame is None:
        frame = lane_frame(road, tr)
    model = driver_accelerations(road, tr, frame)
    tr.target_lane = model.target_lane
    # each vehicle's MOBIL clock fires every lc_delay seconds, keeping its phase
    tr.lc_timer = np.where(model.fire, tr.lc_timer + tr.lc_delay, tr.lc_timer) - dt
    tr.lane = frame.nearest
    accel = np.where(np.isnan(tr.accel_cmd), model.accel, tr.accel_cmd)
    steer = np.where(np.isnan(tr.steer_cmd), pure_pursuit_steer(tr, frame, tr.target_lane),
                     tr.steer_cmd)
    if np.any(tr.crashed):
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


def _overlap_pairs(tr: Traffic, i, j, L, W) -> np.ndarray:
    """Box overlap of vehicles i and j (index arrays of equal shape, -1 = no partner), with a
    cheap circle pre-check so the separating-axis test only runs when boxes are close."""
    xi, yi = take_vehicle(tr.x, i), take_vehicle(tr.y, i)
    xj, yj = take_vehicle(tr.x, j), take_vehicle(tr.y, j)
    Li, Wi = take_vehicle(L, i), take_vehicle(W, i)
    Lj, Wj = take_vehicle(L, j), take_vehicle(W, j)
    r = 0.5 * (np.hypot(Li, Wi) + np.hypot(Lj, Wj))
    near = (i >= 0) & (j >= 0) & ((xi - xj) ** 2 + (yi - yj) ** 2 < r * r)
    if not np.any(near):
        return near
    hit = boxes_overlap(xi, yi, take_vehicle(tr.heading, i), Li, Wi,
                        xj, yj, take_vehicle(tr.heading, j), Lj, Wj)
    return near & hit


def check_collisions(tr: Traffic, frame: LaneFrame) -> np.ndarray:
    """Mark crashed vehicles in place: the ego (vehicle 0) against all, every other vehicle
    against its leaders in its lane and its target lane. Returns the ego's partner or -1."""
    shape = tr.x.shape
    n = shape[-1]
    L = _fit(tr.length, shape)
    W = _fit(tr.width, shape)
    me = _fit(np.arange(n), shape)
    valid = tr.active & (me > 0)
    lead_cur = take_lane(frame.leader, frame.nearest)
    lead_tgt = take_lane(frame.leader, tr.target_lane)
    # one batch of candidate pairs: (ego, every vehicle), (vehicle, its two leaders)
    i = np.concatenate([np.zeros(shape, dtype=np.int64),
                        np.where(valid & (lead_cur > 0), me, -1),
                        np.where(valid & (lead_tgt > 0), me, -1)], axis=-1)
    j = np.concatenate([np.where(valid, me, -1), lead_cur, lead_tgt], axis=-1)
    j = np.where(i >= 0, j, -1)
    hit = _overlap_pairs(tr, i, j, L, W)
    ego_hits = hit[..., :n]
    if not np.any(hit):
        return np.full(shape[:-1], -1, dtype=np.int64)
    flat = tr.crashed.reshape(-1).copy()
    base = (np.arange(hit.size) // (3 * n) * n).reshape(hit.shape)
    np.logical_or.at(flat, (base + i)[hit], True)
    np.logical_or.at(flat, (base + j)[hit], True)
    tr.crashed = flat.reshape(shape)
    first = np.argmax(ego_hits, axis=-1)
    return np.where(ego_hits.any(axis=-1), first, -1)
