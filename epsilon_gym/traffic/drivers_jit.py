"""The traffic tick's driver models (IDM + MOBIL, ``sim.driver_accelerations``) as one numba
kernel: a loop over worlds and vehicles that evaluates per vehicle only the IDM pairs its rules
need, on a per-world table of each vehicle's IDM parts (speed, free term) computed once. Same
model, rules and placement convention as the numpy reference in sim.py; docs/design/traffic.md,
"Compiled tick", states how closely they agree and what they cost."""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

from .idm import NO_GAP, idm_free_term_jit, idm_interaction_jit, maximum_jit, minimum_jit
from .neighbours import LaneFrame
from .road import RoadGeometry
from .sim import LANE_CHANGE_REACH, DriverDecision
from .state import Traffic

_MERGE_DECEL = 1.5  # abort a lane change when the new follower brakes harder than 1.5 b_safe

# one compiled signature for every layout: 'A' arrays accept C-contiguous, strided and
# broadcast views alike; per-vehicle fields are (rows, N) or (1, N) where the batch shares them
_F2, _F3 = (types.Array(types.float64, k, "A", readonly=True) for k in (2, 3))
_I2, _I3 = (types.Array(types.int64, k, "A", readonly=True) for k in (2, 3))
_B2, _B3 = (types.Array(types.boolean, k, "A", readonly=True) for k in (2, 3))
_SIGNATURE = (
    _F3, _F3, _F3, _B3, _I3, _I3, _I2, types.boolean,  # frame: s d dpsi on leader follower nearest
    _F2, _F2, _I2, _F2, _B2, _B2, _B2,  # speed heading target_lane lc_timer mobil crashed active
    *(_F2,) * 12,  # length v0 a b T s0 delta b_max gap_offset politeness lc_threshold b_safe
    types.Array(types.float64, 2, "C", readonly=True),  # road lanes (_LANE_ROWS, L)
    types.Array(types.float64, 2, "C"), types.Array(types.int64, 2, "C"),  # accel, target
    types.Array(types.boolean, 3, "C"),  # (fire, due)
)
_IDM = ("length", "v0", "a", "b", "T", "s0", "delta", "b_max", "gap_offset")
_MOBIL = ("politeness", "lc_threshold", "b_safe")

# columns of the per-world vehicle table: speed along the nearest lane v [m/s], max(v, 0), the
# IDM free term, half length [m], 2 sqrt(a b), s0 + gap_offset [m], then parameters
_V, _VP, _FREE, _HALF, _TWO_SQRT_AB, _S_BASE, _A, _T, _B_MAX, _OFF, _B, _S0 = range(12)
_POL, _THR, _B_SAFE, _LENGTH, _SPEED = range(12, 17)
# rows of the road block: lane length [m], width [m], left / right lane id (-1: none), ends
LEN, WIDTH, LEFT, RIGHT, ENDS = range(5)

# Helpers never allocate: compiled without reference counting (numba's private ``_nrt`` flag),
# whose atomic updates on every array argument cost more than their arithmetic.
_helper = njit(cache=True, _nrt=False, error_model="numpy")


@_helper
def _at(a, r, i):
    """Entry (r, i) of a (rows, N) field, or (0, i) where the batch shares it ((1, N))."""
    return a[r if a.shape[0] != 1 else 0, i]


@_helper
def _pair(f, lf, lead, ll, end, r, s, tab, road):
    """IDM acceleration [m/s^2] of vehicle ``f`` (at its s on lane ``lf``) behind ``lead`` (at
    its s on lane ``ll``; -1: none) in world r; 0 when f is -1. ``end``: lane lf's end is a
    standing obstacle once closer than v^2 / (2 b) + s0 + 10 m (ending lanes only)."""
    if f < 0:
        return 0.0
    s_f = s[r, f, lf]
    v = tab[f, _V]
    gap, v_lead = NO_GAP, 0.0
    if lead >= 0:
        gap = s[r, lead, ll] - s_f - tab[f, _HALF] - tab[lead, _HALF]
        v_lead = tab[lead, _V]
    if end and road[ENDS, lf] != 0.0:
        to_end = road[LEN, lf] - s_f - tab[f, _HALF]
        if to_end < v * v / (2.0 * tab[f, _B]) + tab[f, _S0] + 10.0 and to_end < gap:
            gap, v_lead = to_end, 0.0
    dv = v - v_lead if gap < NO_GAP else 0.0
    return idm_interaction_jit(tab[f, _VP], tab[f, _FREE], gap, dv, tab[f, _A],
                               tab[f, _TWO_SQRT_AB], tab[f, _T], tab[f, _S_BASE], tab[f, _B_MAX],
                               tab[f, _OFF])


@_helper
def _side(road, lane, side):
    """The lane left (side 0) or right (side 1) of ``lane``, -1 if none."""
    return int(road[LEFT if side == 0 else RIGHT, lane])


@_helper
def _table_lane(road, lanes, j, side):
    """Vehicle j's candidate lane on one side as a request table lane (0 where none)."""
    return max(_side(road, lanes[max(j, 0), 0], side), 0)


@_helper
def _reach(r, i, c, d, road):
    """Whether vehicle i of world r is within lane-change reach of lane c's centre."""
    return abs(d[r, i, c]) < LANE_CHANGE_REACH * road[WIDTH, c]


@_helper
def _extra_rules(r, i, a_cur, d, leader, s, tab, lanes, road, any_ends):
    """Accel [m/s^2] of vehicle i given its own-lane IDM ``a_cur``: the min over that, its
    target lane while changing, the merge lane beside an ending lane, and the merging vehicles
    a polite driver yields to. ``lanes`` (N, 2): each vehicle's nearest and target lane."""
    li, ti = lanes[i, 0], lanes[i, 1]
    if ti != li:
        lead = leader[r, i, ti]
        return minimum_jit(a_cur, _pair(i, ti, lead, lanes[max(lead, 0), 1], True, r, s, tab,
                                       road))
    acc = a_cur
    if not any_ends:
        return acc
    c = _side(road, li, 0)
    if road[ENDS, li] != 0.0 and c >= 0 and _reach(r, i, c, d, road):
        lead = leader[r, i, c]
        acc = minimum_jit(acc, _pair(i, c, lead, _table_lane(road, lanes, lead, 0), False, r, s,
                                    tab, road))
    if tab[i, _POL] >= 0.5:
        for k in range(road.shape[1]):
            if not (road[ENDS, k] != 0.0 and road[LEFT, k] == li):
                continue
            lead = leader[r, i, k]
            if lead >= 0 and _reach(r, lead, li, d, road):
                acc = minimum_jit(acc, _pair(i, k, lead, k, False, r, s, tab, road))
    return acc


@_helper
def _aborts(r, i, s, follower, tab, lanes, road):
    """At its decision clock a changing driver aborts when its new follower would brake harder
    than 1.5 b_safe behind it."""
    ti = lanes[i, 1]
    f = follower[r, i, ti]
    a = _pair(f, lanes[max(f, 0), 1], i, ti, False, r, s, tab, road)
    return a < -_MERGE_DECEL * tab[i, _B_SAFE]


@_helper
def _mobil(r, i, a_cur, s, d, on, leader, follower, tab, lanes, road):
    """MOBIL (Kesting, Treiber & Helbing 2007) target lane of vehicle i: the adjacent lane with
    the best safe incentive above the threshold, else its current lane."""
    li = lanes[i, 0]
    foll, lead = follower[r, i, li], leader[r, i, li]
    lf = lanes[max(foll, 0), 0]
    # old follower: behind me now, behind my leader once I leave
    d_old = (_pair(foll, lf, lead, lanes[max(lead, 0), 0], False, r, s, tab, road)
             - _pair(foll, lf, i, li, False, r, s, tab, road))
    best, best_gain = lanes[i, 1], -np.inf
    b_safe, pol = tab[i, _B_SAFE], tab[i, _POL]
    for side in range(2):
        c = _side(road, li, side)
        if c < 0 or not (on[r, i, c] and _reach(r, i, c, d, road)):
            continue
        lead, foll = leader[r, i, c], follower[r, i, c]
        ll, lf = _table_lane(road, lanes, lead, side), _table_lane(road, lanes, foll, side)
        a_self = _pair(i, c, lead, ll, True, r, s, tab, road)
        a_after = _pair(foll, lf, i, c, False, r, s, tab, road)
        d_new = a_after - _pair(foll, lf, lead, ll, False, r, s, tab, road)
        safe = (a_after >= -b_safe) & (a_self >= -b_safe)
        gain = a_self - a_cur + pol * (d_new + d_old)
        if safe and gain > tab[i, _THR] and gain > best_gain:
            best, best_gain = c, gain
    return best


@_helper
def _decide(r, i, a_cur, s, d, on, leader, follower, tab, lanes, road, active, crashed, due):
    """Target lane of vehicle i at its decision clock: a changing driver may abort, a driver
    keeping its lane takes a MOBIL decision (marked in ``due``) when active, not crashed and
    moving (or on an ending lane)."""
    li, ti = lanes[i, 0], lanes[i, 1]
    if ti != li:
        return li if _aborts(r, i, s, follower, tab, lanes, road) else ti
    if (_at(active, r, i) and not _at(crashed, r, i)
            and (tab[i, _SPEED] > 1.0 or road[ENDS, li] != 0.0)):
        due[r, i] = True
        return _mobil(r, i, a_cur, s, d, on, leader, follower, tab, lanes, road)
    return ti


@_helper
def _rules(r, accel, out, fire, due, s, d, on, leader, follower, mobil, crashed, active, tab,
           lanes, road, any_ends):
    """The rules beyond own-lane car following in world r (``accel`` holds the own-lane IDM):
    target lane, merge and yield accelerations, aborts and MOBIL decisions."""
    for i in range(tab.shape[0]):
        a_cur = accel[r, i]
        if lanes[i, 1] != lanes[i, 0] or any_ends:
            accel[r, i] = _extra_rules(r, i, a_cur, d, leader, s, tab, lanes, road, any_ends)
        if fire[r, i] and _at(mobil, r, i):
            out[r, i] = _decide(r, i, a_cur, s, d, on, leader, follower, tab, lanes, road,
                                active, crashed, due)


@_helper
def _resolve_conflicts(r, out, movers, s, tab, lanes, mobil):
    """Two MOBIL drivers of world r changing into the same lane side by side: the rear one
    stays (clearance: half lengths + its s0 + half its speed in metres). ``out`` (N,): target
    lanes, changed in place; ``movers`` (N, 2): scratch."""
    m = 0
    for i in range(out.size):
        if out[i] != lanes[i, 0] and _at(mobil, r, i):
            movers[m, 0] = i
            m += 1
    for a in range(m):
        i = movers[a, 0]
        t = out[i]
        movers[a, 1] = 0
        for b in range(m):
            j = movers[b, 0]
            if j == i or out[j] != t:
                continue
            ds = s[r, j, t] - s[r, i, t]
            clearance = (0.5 * (tab[i, _LENGTH] + tab[j, _LENGTH]) + tab[i, _S0]
                         + 0.5 * tab[i, _SPEED])
            if ds >= 0 and ds < clearance:
                movers[a, 1] = 1
                break
    for a in range(m):
        if movers[a, 1]:
            i = movers[a, 0]
            out[i] = lanes[i, 0]


@_helper
def _fill(r, tab, lanes, dpsi, nearest, parallel, speed, heading, target_lane,
          length, v0, a, b, T, s0, delta, b_max, off, politeness, threshold, b_safe):
    """World r's vehicle table ``tab`` (N, 17) and lanes (N, 2): nearest, target lane."""
    for i in range(tab.shape[0]):
        k = nearest[r, i]
        lanes[i, 0], lanes[i, 1] = k, _at(target_lane, r, i)
        sp = _at(speed, r, i)
        dp = -_at(heading, r, i) if parallel else dpsi[r, i, k]
        v = sp * math.cos(dp)  # [m/s] speed along the nearest lane
        vp = maximum_jit(v, 0.0)
        ai, bi, s0i, oi = _at(a, r, i), _at(b, r, i), _at(s0, r, i), _at(off, r, i)
        li = _at(length, r, i)
        q = tab[i]
        q[_V], q[_VP], q[_HALF], q[_LENGTH], q[_SPEED] = v, vp, 0.5 * li, li, sp
        q[_FREE] = idm_free_term_jit(vp, _at(v0, r, i), _at(delta, r, i))
        q[_TWO_SQRT_AB], q[_S_BASE] = 2.0 * math.sqrt(ai * bi), s0i + oi
        q[_A], q[_T], q[_B_MAX], q[_OFF] = ai, _at(T, r, i), _at(b_max, r, i), oi
        q[_B], q[_S0] = bi, s0i
        q[_POL], q[_THR], q[_B_SAFE] = (_at(politeness, r, i), _at(threshold, r, i),
                                        _at(b_safe, r, i))


@njit(_SIGNATURE, cache=True, error_model="numpy")
def _kernel(s, d, dpsi, on, leader, follower, nearest, parallel,
            speed, heading, target_lane, lc_timer, mobil, crashed, active,
            length, v0, a, b, T, s0, delta, b_max, gap_offset, politeness, lc_threshold, b_safe,
            road, accel, out, flags):
    """Writes accel, target lane and (fire, due) (rows, N) of every vehicle."""
    rows, n, _ = s.shape
    fire, due = flags[0], flags[1]
    any_fire = False  # conflicts are resolved in every world once any decision clock fired
    for r in range(rows):
        for i in range(n):
            any_fire |= _at(lc_timer, r, i) <= 1e-9 and _at(mobil, r, i)
    any_ends = False
    for k in range(road.shape[1]):
        any_ends |= road[ENDS, k] != 0.0
    tab = np.empty((n, 17))
    lanes = np.empty((n, 2), dtype=np.int64)
    movers = np.empty((n, 2), dtype=np.int64)
    for r in range(rows):
        _fill(r, tab, lanes, dpsi, nearest, parallel, speed, heading, target_lane,
              length, v0, a, b, T, s0, delta, b_max, gap_offset, politeness, lc_threshold, b_safe)
        rules = any_ends  # whether a vehicle of this world needs more than its own-lane IDM
        for i in range(n):  # own-lane IDM of everyone: the one pair most vehicles need
            li, ti = lanes[i, 0], lanes[i, 1]
            lead = leader[r, i, li]
            accel[r, i] = _pair(i, li, lead, lanes[max(lead, 0), 0], True, r, s, tab, road)
            out[r, i] = ti
            f = _at(lc_timer, r, i) <= 1e-9
            fire[r, i], due[r, i] = f, False
            rules |= ti != li or (f and _at(mobil, r, i))
        if rules:
            _rules(r, accel, out, fire, due, s, d, on, leader, follower, mobil, crashed, active,
                   tab, lanes, road, any_ends)
        if any_fire:
            _resolve_conflicts(r, out[r], movers, s, tab, lanes, mobil)


def _road_block(road: RoadGeometry) -> np.ndarray:
    """The road's lanes as one read-only (5, L) block (rows LEN .. ENDS), kept on the road."""
    block = road.__dict__.get("_driver_lanes")
    if block is None:
        block = np.stack([road._lengths, road._w, road._left_ids, road._right_ids,
                          road._ends]).astype(np.float64)
        block.flags.writeable = False
        object.__setattr__(road, "_driver_lanes", block)  # cache on the frozen road
    return block


def _rows(a, shape: tuple[int, ...], dtype) -> np.ndarray:
    """``a`` (shape ``shape``, (N,) shared by the batch, or broadcastable) as (rows, N) or
    (1, N) of dtype."""
    a = np.asarray(a, dtype=dtype)
    n = shape[-1]
    if a.shape == shape:
        return a.reshape(-1, n)
    if a.shape == (n,):
        return a.reshape(1, n)
    return np.broadcast_to(a, shape).reshape(-1, n)


def driver_accelerations_jit(road: RoadGeometry, tr: Traffic, frame: LaneFrame) -> DriverDecision:
    """``sim.driver_accelerations`` by the compiled kernel: the same decision for any
    LaneFrame, shapes ``batch + (N,)`` (driver parameters may be (N,), shared by the batch)."""
    shape = tr.x.shape
    n, lanes = shape[-1], frame.s.shape[-1]
    full = (-1, n, lanes)
    f64, i64, b8 = np.float64, np.int64, np.bool_
    accel = np.empty(shape)
    tgt = np.empty(shape, dtype=np.int64)
    flags = np.empty((2,) + shape, dtype=np.bool_)
    rows = accel.size // n
    _kernel(
        np.asarray(frame.s, dtype=f64).reshape(full), np.asarray(frame.d, dtype=f64).reshape(full),
        np.asarray(frame.dpsi, dtype=f64).reshape(full),
        np.asarray(frame.on, dtype=b8).reshape(full),
        np.asarray(frame.leader, dtype=i64).reshape(full),
        np.asarray(frame.follower, dtype=i64).reshape(full),
        _rows(frame.nearest, shape, i64), bool(frame.parallel),
        _rows(tr.speed, shape, f64), _rows(tr.heading, shape, f64),
        _rows(tr.target_lane, shape, i64), _rows(tr.lc_timer, shape, f64),
        _rows(tr.mobil, shape, b8), _rows(tr.crashed, shape, b8), _rows(tr.active, shape, b8),
        *(_rows(getattr(tr, k), shape, f64) for k in _IDM + _MOBIL),
        _road_block(road), accel.reshape(rows, n), tgt.reshape(rows, n),
        flags.reshape(2, rows, n))
    return DriverDecision(accel=accel, target_lane=tgt, fire=flags[0], due=flags[1])
